"""A mock PX4 multirotor (STORK I) that speaks MAVLink 2 on UDP closely enough that MAVSDK never knows.

It answers as PX4 v1.16 SITL does; tests/conformance runs the same probes against both and
docs/vehicles.md lists every behaviour, real and mock side by side.

* HEARTBEAT from sysid 1 / compid 1, MAV_TYPE_QUADROTOR, MAV_AUTOPILOT_PX4, ``base_mode`` with
  the custom-mode flag, PX4's main/sub ``custom_mode``; once a simulated second (as PX4 SITL in
  lockstep, at least once a wall second) and at once on every mode or arm change.
* AUTOPILOT_VERSION (MISSION_INT, COMMAND_INT, MAVLINK2, PARAM_ENCODE_BYTEWISE ...),
  HOME_POSITION, PING, TIMESYNC, REQUEST_MESSAGE (512), SET_MESSAGE_INTERVAL (511), the
  parameter protocol for the few parameters MAVSDK touches (MIS_TAKEOFF_ALT ...).
* The mission protocol of :mod:`~groundstation.sim.px4_mission` (validation, 10,000 items), flown
  as :mod:`~groundstation.sim.px4_run` says (MISSION_CURRENT skips DO items, the current item
  stays at the RTL item, the mode goes back to Mission after landing).
* Commands as :mod:`~groundstation.sim.px4_commands` says: DO_SET_ACTUATOR switches the sprayer;
  DO_SET_SERVO is UNSUPPORTED, as in PX4 v1.16. STATUSTEXT ends in a tab and follows the ACK.
* Telemetry at PX4's rates (:mod:`~groundstation.sim.px4_telemetry`).

It flies in simulated time (:class:`~groundstation.sim.world.SimClock`), switches its sprayer
from DO_SET_ACTUATOR (param1 > 0.5 = on, on actuator ``sprayer_actuator``) and drops product
into the world's spray log and dose map. Faults on demand: see :class:`Px4Faults`.

This module holds the vehicle's own state (arming, modes, the sprayer) and composes its parts, which
know it only through :class:`~groundstation.sim.px4_vehicle.Px4Vehicle`: configuration and faults
(:mod:`~groundstation.sim.px4_config`), parameters (:mod:`~groundstation.sim.px4_params`), STATUSTEXT
(:mod:`~groundstation.sim.px4_statustext`), commands, the mission run, the physics step
(:mod:`~groundstation.sim.px4_navigator`) and telemetry.
"""

from __future__ import annotations

import asyncio
import math
import time
from collections.abc import Callable
from typing import Any

from groundstation.geo import LocalFrame
from groundstation.model import GeoPoint
from groundstation.sim.px4_commands import Px4Commands
from groundstation.sim.px4_config import Px4Config, Px4Faults
from groundstation.sim.px4_flight import Multicopter, Px4Mode, Target
from groundstation.sim.px4_items import StoredItem
from groundstation.sim.px4_mission import Px4MissionManager
from groundstation.sim.px4_navigator import Px4Navigator, RtlPhase
from groundstation.sim.px4_params import PARAM_MESSAGES, Px4ParamServer, Px4Params
from groundstation.sim.px4_run import MissionRun, MissionState
from groundstation.sim.px4_statustext import Px4StatusTexts
from groundstation.sim.px4_telemetry import Px4Telemetry
from groundstation.sim.transport import DIALECT as mav
from groundstation.sim.transport import MavlinkEndpoint
from groundstation.sim.world import World

__all__ = ["MockPX4", "Px4Config", "Px4Faults"]

HEARTBEAT_S = 1.0

#: Modes PX4 flies only with a manual control input (RC or joystick), which the mock never has.
_NEEDS_RC = frozenset({Px4Mode.MANUAL, Px4Mode.STABILIZED, Px4Mode.ACRO, Px4Mode.ALTCTL, Px4Mode.POSCTL})
#: PX4's names of modes in its "Switching to X is currently not available".
_MODE_NAMES = {Px4Mode.MANUAL: "Manual", Px4Mode.STABILIZED: "Stabilized", Px4Mode.ACRO: "Acro",
               Px4Mode.ALTCTL: "Altitude", Px4Mode.POSCTL: "Position", Px4Mode.OFFBOARD: "Offboard",
               Px4Mode.AUTO_MISSION: "Mission", Px4Mode.AUTO_TAKEOFF: "Takeoff"}


class MockPX4:
    """One mock PX4 multirotor on a UDP port. ``await start()`` / ``await stop()`` or ``async with``."""

    def __init__(self, world: World | None = None, config: Px4Config | None = None,
                 faults: Px4Faults | None = None) -> None:
        self.config = config or Px4Config()
        self.faults = faults or Px4Faults()
        self.world = world or World()
        home = self.config.home
        self.frame: LocalFrame = self.world.frame  # spray log and slick share the world's ENU frame
        self.home_enu = self.to_enu(home.lat_deg, home.lon_deg)
        self.endpoint = MavlinkEndpoint(system_id=self.config.system_id, component_id=self.config.component_id,
                                        target=self.config.target, bind=self.config.bind,
                                        faults=self.faults.link, signing_key=self.config.signing_key,
                                        on_message=self._on_message)
        self.texts = Px4StatusTexts(self.endpoint, self.config.vehicle_id)
        self.statustexts = self.texts.sent
        self.mission = Px4MissionManager(self.endpoint, self.statustext, self.faults.mission,
                                         on_replaced=self._on_mission_replaced,
                                         on_set_current=self._on_set_current)
        self.model = Multicopter(self.config.profile)
        self.model.state.east, self.model.state.north = self.home_enu
        self.params = Px4Params(self.config.profile)
        self.param_server = Px4ParamServer(self.endpoint, self.params, self._for_me)
        self.mode = Px4Mode.AUTO_LOITER
        self.armed = False
        self.landed = True
        self.sprayer_on = False
        self.battery_pct = float(self.config.battery_pct)
        self.payload_kg = float(self.config.profile.payload_kg)
        self.speed_mps = self.config.profile.cruise_speed_mps
        self.reached_log: list[int] = []
        self.commands_received: list[int] = []
        self.run = MissionRun(self)
        self.commands = Px4Commands(self)
        self.takeoff_alt_m: float | None = None
        self.hold: Target | None = None
        self.navigator = Px4Navigator(self)
        self._task: asyncio.Task[None] | None = None
        self.telemetry = Px4Telemetry(self, self.config.max_stream_hz)

    # ------------------------------------------------------------------ life cycle
    async def start(self) -> MockPX4:
        await self.endpoint.open()
        self.navigator.sim_last = self.world.clock.now()
        self._task = asyncio.create_task(self._run_loop(), name=f"mock-px4-{self.config.vehicle_id}")
        self.send_heartbeat()
        if self.config.startup_gps_drift_text:
            self.statustext(mav.MAV_SEVERITY_WARNING, "Preflight: GPS Vertical Pos Drift too high", tab=False)
        return self

    async def stop(self) -> None:
        if self._task is not None:
            self._task.cancel()
            try:
                await self._task
            except asyncio.CancelledError:
                pass
            self._task = None
        self.endpoint.close()

    async def __aenter__(self) -> MockPX4:
        return await self.start()

    async def __aexit__(self, *exc: object) -> None:
        await self.stop()

    @property
    def port(self) -> int:
        return self.endpoint.local_port

    async def _run_loop(self) -> None:
        next_heartbeat = time.monotonic() + self._heartbeat_wall_s()
        while True:
            self.navigator.advance()
            self.mission.tick()
            now = time.monotonic()
            if now >= next_heartbeat:
                self.send_heartbeat()
                next_heartbeat = now + self._heartbeat_wall_s()
            self.telemetry.send_due(now)
            await asyncio.sleep(self._sleep_s(now, next_heartbeat))

    def _heartbeat_wall_s(self) -> float:
        """PX4 SITL beats once a simulated second (lockstep); never less than once a wall second."""
        return HEARTBEAT_S / max(self.world.clock.speed, 1.0)

    def _sleep_s(self, now: float, next_heartbeat: float) -> float:
        due = min(next_heartbeat, self.telemetry.next_due())
        return min(0.02, max(0.001, due - now))

    # ------------------------------------------------------------------ geometry
    def to_enu(self, lat: float, lon: float) -> tuple[float, float]:
        east, north = self.frame.to_enu(lon, lat)
        return float(east), float(north)

    def position_wgs84(self) -> GeoPoint:
        s = self.model.state
        lon, lat = self.frame.to_wgs84(s.east, s.north)
        return GeoPoint(float(lat), float(lon), s.up)

    @property
    def home_amsl_m(self) -> float:
        return self.config.home.alt_m

    # ------------------------------------------------------------------ messages out
    def statustext(self, severity: int, text: str, tab: bool = True) -> None:
        """Send a STATUSTEXT as PX4 does (:mod:`~groundstation.sim.px4_statustext`; ``tab=False`` for PX4's
        preflight health reports); ``statustexts`` keeps the texts without the tab."""
        self.texts.send(severity, text, tab)

    def hold_texts(self) -> None:
        """Keep STATUSTEXTs back (a command is being answered; PX4 sends its reason after the ACK)."""
        self.texts.hold()

    def release_texts(self) -> None:
        self.texts.release()

    def send_heartbeat(self) -> None:
        self.endpoint.send(self.endpoint.mav.heartbeat_encode(
            mav.MAV_TYPE_QUADROTOR, mav.MAV_AUTOPILOT_PX4, self._base_mode(), self.mode.custom_mode,
            self._system_status(), 3))

    def _base_mode(self) -> int:
        flags = mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if self.armed:
            flags |= mav.MAV_MODE_FLAG_SAFETY_ARMED
        if self.mode.is_auto:
            flags |= (mav.MAV_MODE_FLAG_AUTO_ENABLED | mav.MAV_MODE_FLAG_GUIDED_ENABLED
                      | mav.MAV_MODE_FLAG_STABILIZE_ENABLED)
        elif self.mode in (Px4Mode.POSCTL, Px4Mode.ALTCTL):
            flags |= mav.MAV_MODE_FLAG_STABILIZE_ENABLED | mav.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
        return flags

    def _system_status(self) -> int:
        if not self.armed:
            return mav.MAV_STATE_STANDBY
        return mav.MAV_STATE_CRITICAL if self.navigator.low_battery_acted else mav.MAV_STATE_ACTIVE

    def landed_state(self) -> int:
        """EXTENDED_SYS_STATE.landed_state (MAV_LANDED_STATE)."""
        if self.landed:
            return mav.MAV_LANDED_STATE_ON_GROUND
        if self.mode == Px4Mode.AUTO_TAKEOFF:
            return mav.MAV_LANDED_STATE_TAKEOFF
        if self.mode == Px4Mode.AUTO_LAND or (
                self.mode == Px4Mode.AUTO_RTL and self.navigator.rtl_phase == RtlPhase.LAND):
            return mav.MAV_LANDED_STATE_LANDING
        return mav.MAV_LANDED_STATE_IN_AIR

    def mission_state(self) -> MissionState:
        """Where the mission is (the mock's view; PX4 v1.16 sends 0 in MISSION_CURRENT.mission_state)."""
        if not self.mission.mission:
            return MissionState.NO_MISSION
        if self.run.state == MissionState.ACTIVE and self.mode != Px4Mode.AUTO_MISSION:
            return MissionState.PAUSED
        return self.run.state

    # ------------------------------------------------------------------ messages in
    def _on_message(self, msg: Any) -> None:
        if self.mission.handle(msg):
            return
        kind = msg.get_type()
        handler = self._MESSAGE_HANDLERS.get(kind)
        if handler is not None:
            handler(self, msg)
        elif kind in PARAM_MESSAGES:
            self.param_server.handle(msg)

    def _for_me(self, msg: Any) -> bool:
        return msg.target_system in (0, self.config.system_id) and msg.target_component in (
            0, self.config.component_id)

    def _on_ping(self, msg: Any) -> None:
        if msg.target_system == 0:  # a ping request: answer it, addressed to the sender
            self.endpoint.send(self.endpoint.mav.ping_encode(msg.time_usec, msg.seq,
                                                             msg.get_srcSystem(), msg.get_srcComponent()))

    def _on_timesync(self, msg: Any) -> None:
        if msg.tc1 == 0:
            self.endpoint.send(self.endpoint.mav.timesync_encode(time.monotonic_ns(), msg.ts1))

    def _on_set_mode(self, msg: Any) -> None:
        if msg.target_system == self.config.system_id and msg.base_mode & mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            mode = Px4Mode.from_custom_mode(msg.custom_mode)
            if mode is not None:
                self.request_mode(mode)

    # ------------------------------------------------------------------ arming (commands: px4_commands)
    def _on_command(self, msg: Any) -> None:
        if self._for_me(msg):
            self.commands.handle(msg)

    def arm_refusal(self) -> str | None:
        """Why PX4 would refuse to arm now, or None."""
        if self.faults.gps_lost:
            return "Arming denied: no global position"
        if self.battery_pct <= self.config.low_battery_rtl_pct:
            return "Arming denied: low battery"
        if self.mode == Px4Mode.AUTO_MISSION and not self.mission_valid():
            return "Arming denied: Resolve system health failures first"
        return None

    def arm(self, force: bool = False, announce: str = "Armed by external command") -> int:
        if self.armed:
            return mav.MAV_RESULT_ACCEPTED
        refusal = None if force else self.arm_refusal()
        if refusal is not None:
            self.statustext(mav.MAV_SEVERITY_CRITICAL, refusal)
            return mav.MAV_RESULT_TEMPORARILY_REJECTED
        self.armed = True
        self.navigator.on_armed()
        if self.mode == Px4Mode.AUTO_TAKEOFF:  # takeoff asked while disarmed: armed, it takes off
            self._start_takeoff()
        else:
            self.enter_hold_point()
        self.statustext(mav.MAV_SEVERITY_INFO, announce)
        self.send_heartbeat()
        return mav.MAV_RESULT_ACCEPTED

    def disarm(self, force: bool = False) -> int:
        if not self.armed:
            return mav.MAV_RESULT_ACCEPTED
        if not self.landed and not force:
            self.statustext(mav.MAV_SEVERITY_CRITICAL, "Disarming denied: not landed")
            return mav.MAV_RESULT_TEMPORARILY_REJECTED
        self.armed = False
        self.set_sprayer(False)
        self.send_heartbeat()
        return mav.MAV_RESULT_ACCEPTED

    # ------------------------------------------------------------------ modes
    def request_mode(self, mode: Px4Mode) -> int:
        """Switch mode as PX4's commander would; returns the MAV_RESULT."""
        refusal = self._mode_refusal(mode)
        if refusal is not None:
            self.statustext(mav.MAV_SEVERITY_CRITICAL, refusal)
            return mav.MAV_RESULT_TEMPORARILY_REJECTED
        if mode == Px4Mode.AUTO_MISSION:
            self.run.start()
            if self.armed and self.mission.mission:
                self.statustext(mav.MAV_SEVERITY_INFO, "Executing Mission")
        elif mode == Px4Mode.AUTO_RTL:
            self.run.rtl_from_mission = False
            self.start_rtl()
            self.statustext(mav.MAV_SEVERITY_INFO, "Returning to launch")
        elif mode == Px4Mode.AUTO_TAKEOFF:
            self._start_takeoff()
        elif mode in (Px4Mode.AUTO_LOITER, Px4Mode.POSCTL, Px4Mode.ALTCTL):
            self.enter_hold_point()
        self.set_mode(mode)
        return mav.MAV_RESULT_ACCEPTED

    def mission_valid(self) -> bool:
        """A mission is stored and PX4's feasibility check of it is done (it takes a moment after a large upload)."""
        return bool(self.mission.mission) and self.mission.checked()

    def _mode_refusal(self, mode: Px4Mode) -> str | None:
        """PX4 v1.16 takes any mode on the ground, disarmed (it checks the mode when arming); armed, it needs one."""
        if mode.is_auto and mode not in (Px4Mode.AUTO_LOITER, Px4Mode.AUTO_LAND) and self.faults.gps_lost:
            return "Switching mode denied: no global position"
        if not self.armed:
            return None
        if mode in _NEEDS_RC or mode == Px4Mode.OFFBOARD or (mode == Px4Mode.AUTO_MISSION and not self.mission_valid()):
            return f"Switching to {_MODE_NAMES.get(mode, mode.name.title())} is currently not available"
        return None

    def set_mode(self, mode: Px4Mode) -> None:
        changed = mode != self.mode
        self.mode = mode
        if changed:
            self.send_heartbeat()

    def enter_hold_point(self) -> None:
        s = self.model.state
        self.hold = Target(s.east, s.north, s.up, self.speed_mps)

    def _start_takeoff(self) -> None:
        s = self.model.state
        alt = self.takeoff_alt_m if self.takeoff_alt_m is not None else self.params.get("MIS_TAKEOFF_ALT")
        self.takeoff_alt_m = None
        self.hold = Target(s.east, s.north, max(alt, s.up), self.speed_mps)

    def start_rtl(self) -> None:
        self.navigator.start_rtl()

    # ------------------------------------------------------------------ mission (see px4_run)
    def _on_mission_replaced(self, current: int, changed: bool) -> None:
        """A mission upload ended; the same mission again changes nothing of its run (PX4 goes on)."""
        if changed:
            self.run.replaced()
            self.reached_log.clear()
        self.telemetry.send(mav.MAVLINK_MSG_ID_MISSION_CURRENT)

    def _on_set_current(self, seq: int) -> None:
        self.run.current_set()
        self.telemetry.send(mav.MAVLINK_MSG_ID_MISSION_CURRENT)

    def do_item(self, item: StoredItem) -> None:
        """Run one DO item of the mission (the sprayer's DO_SET_ACTUATOR, DO_CHANGE_SPEED; others do nothing)."""
        if item.command == mav.MAV_CMD_DO_SET_ACTUATOR:
            self.apply_actuators((item.param1, item.param2, item.param3, item.param4, item.x, item.y, item.z))
        elif item.command == mav.MAV_CMD_DO_CHANGE_SPEED and item.param2 > 0:
            self.speed_mps = min(item.param2, self.config.profile.max_speed_mps)

    # ------------------------------------------------------------------ sprayer
    def apply_actuators(self, params: tuple[float, ...]) -> None:
        index = self.config.sprayer_actuator - 1
        group = params[6] if math.isfinite(params[6]) else 0.0
        if int(group) != index // 6:
            return
        value = params[index % 6]
        if math.isfinite(value):
            self.set_sprayer(value > 0.5)

    def set_sprayer(self, on: bool) -> None:
        if on == self.sprayer_on:
            return
        self.sprayer_on = on
        s = self.model.state
        self.world.log_switch(self.config.vehicle_id, on, s.east, s.north, s.up)

    def swath_width_m(self) -> float:
        """L = sqrt(2) * H * tan(theta) (thesis eq. 4.1-4.2) at the current height."""
        return math.sqrt(2.0) * max(self.model.state.up, 0.0) * math.tan(math.radians(self.config.nozzle_half_angle_deg))

    _MESSAGE_HANDLERS: dict[str, Callable[[MockPX4, Any], None]] = {
        "COMMAND_LONG": _on_command,
        "COMMAND_INT": _on_command,
        "PING": _on_ping,
        "TIMESYNC": _on_timesync,
        "SET_MODE": _on_set_mode,
    }
