"""A mock PX4 multirotor (STORK I) that speaks MAVLink 2 on UDP closely enough that MAVSDK never knows.

What it does, the way PX4 v1.16 does it:

* HEARTBEAT from sysid 1 / compid 1, MAV_TYPE_QUADROTOR, MAV_AUTOPILOT_PX4, ``base_mode`` with
  the custom-mode flag, PX4's main/sub ``custom_mode``; one at 1 Hz and one at once on every
  mode or arm change.
* AUTOPILOT_VERSION (MISSION_INT, COMMAND_INT, MAVLINK2, PARAM_ENCODE_BYTEWISE ...),
  HOME_POSITION, PING, TIMESYNC, REQUEST_MESSAGE (512), SET_MESSAGE_INTERVAL (511), the
  parameter protocol for the few parameters MAVSDK touches (MIS_TAKEOFF_ALT ...).
* The mission protocol of :mod:`groundstation.sim.px4_mission` (validation included).
* COMMAND_LONG / COMMAND_INT with COMMAND_ACK: arm/disarm, takeoff, DO_SET_MODE, MISSION_START,
  RTL, land, DO_SET_ACTUATOR / DO_SET_SERVO (sprayer), DO_CHANGE_SPEED, DO_REPOSITION,
  DO_SET_MISSION_CURRENT; anything else gets ``MAV_RESULT_UNSUPPORTED`` so a client never stalls.
* Telemetry: GLOBAL_POSITION_INT, LOCAL_POSITION_NED, ATTITUDE, ATTITUDE_QUATERNION, SYS_STATUS,
  BATTERY_STATUS, EXTENDED_SYS_STATE, GPS_RAW_INT, VFR_HUD, MISSION_CURRENT,
  MISSION_ITEM_REACHED, STATUSTEXT.

It flies the mission in simulated time (:class:`~groundstation.sim.world.SimClock`), switches
its sprayer from DO_SET_ACTUATOR (param1 > 0.5 = on, on actuator ``sprayer_actuator``) or
DO_SET_SERVO (PWM >= 1500 on ``sprayer_servo_channel``) and drops product into the world's
spray log and dose map. Faults on demand: see :class:`Px4Faults`.
"""

from __future__ import annotations

import asyncio
import enum
import logging
import math
import struct
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from groundstation.geo import LEIXOES_LAT, LEIXOES_LON, LocalFrame
from groundstation.model import STORK_I, GeoPoint, VehicleProfile
from groundstation.sim.px4_flight import Multicopter, Px4Mode, Target
from groundstation.sim.px4_mission import MissionFaults, Px4MissionManager, StoredItem
from groundstation.sim.px4_telemetry import Px4Telemetry
from groundstation.sim.transport import DIALECT as mav
from groundstation.sim.transport import Address, LinkFaults, MavlinkEndpoint
from groundstation.sim.world import World

log = logging.getLogger(__name__)

FORCE_MAGIC = 21196
ALT_ACCEPT_M = 0.8         # NAV_MC_ALT_RAD
LANDED_DISARM_S = 2.0      # COM_DISARM_LAND

HEARTBEAT_S = 1.0


@dataclass
class Px4Faults:
    """Faults on demand; every field can change while the mock runs.

    ``command_results``: MAV_CMD -> MAV_RESULT answered instead of executing (e.g. deny arming:
    ``{400: MAV_RESULT_DENIED}``); ``ignore_commands``: MAV_CMDs never answered; ``gps_lost``:
    no fix, no global position (PX4 lands when flying in an auto mode, refuses to arm);
    ``link`` and ``mission``: see :class:`LinkFaults` and :class:`MissionFaults`.
    """

    command_results: dict[int, int] = field(default_factory=dict)
    ignore_commands: set[int] = field(default_factory=set)
    gps_lost: bool = False
    link: LinkFaults = field(default_factory=LinkFaults)
    mission: MissionFaults = field(default_factory=MissionFaults)


@dataclass(frozen=True)
class Px4Config:
    """Identity, addresses and vehicle of one mock PX4. ``bind`` port 0 = any free port (PX4 SITL: 14580)."""

    vehicle_id: str = "uav1"
    system_id: int = 1
    component_id: int = 1
    target: Address = ("127.0.0.1", 14540)
    bind: Address = ("127.0.0.1", 0)
    home: GeoPoint = GeoPoint(LEIXOES_LAT, LEIXOES_LON, 0.0)
    profile: VehicleProfile = STORK_I
    signing_key: bytes | None = None
    battery_pct: float = 100.0
    low_battery_rtl_pct: float = 15.0
    critical_battery_land_pct: float = 5.0
    flow_kg_per_s: float = 0.05
    nozzle_half_angle_deg: float = 30.0
    sprayer_actuator: int = 1
    sprayer_servo_channel: int = 9
    physics_dt_s: float = 0.1


class MissionState(enum.IntEnum):
    """MISSION_CURRENT.mission_state (MAVLink MISSION_STATE)."""

    NO_MISSION = 1
    NOT_STARTED = 2
    ACTIVE = 3
    PAUSED = 4
    COMPLETE = 5


class RtlPhase(enum.Enum):
    CLIMB = "climb"
    RETURN = "return"
    LAND = "land"


class Px4Params:
    """The parameters MAVSDK and ground stations read or set (PX4 names and defaults)."""

    def __init__(self, profile: VehicleProfile) -> None:
        real, int32 = mav.MAV_PARAM_TYPE_REAL32, mav.MAV_PARAM_TYPE_INT32
        self.values: dict[str, tuple[float, int]] = {
            "MIS_TAKEOFF_ALT": (2.5, real), "MPC_XY_CRUISE": (profile.cruise_speed_mps, real),
            "MPC_XY_VEL_MAX": (profile.max_speed_mps, real), "MPC_Z_VEL_MAX_UP": (profile.climb_rate_mps, real),
            "NAV_ACC_RAD": (max(profile.acceptance_radius_m, 0.1), real), "RTL_RETURN_ALT": (60.0, real),
            "RTL_DESCEND_ALT": (30.0, real), "COM_RC_IN_MODE": (1, int32), "NAV_DLL_ACT": (0, int32),
            "MAV_SYS_ID": (1, int32), "SYS_AUTOSTART": (4001, int32),
        }

    def get(self, name: str) -> float:
        return float(self.values[name][0])

    def names(self) -> list[str]:
        return list(self.values)

    @staticmethod
    def encode(value: float, ptype: int) -> float:
        """PX4 sends integers bytewise inside the float field (PARAM_ENCODE_BYTEWISE)."""
        if ptype == mav.MAV_PARAM_TYPE_REAL32:
            return float(value)
        return struct.unpack("<f", struct.pack("<i", int(value)))[0]

    @staticmethod
    def decode(raw: float, ptype: int) -> float:
        if ptype == mav.MAV_PARAM_TYPE_REAL32:
            return float(raw)
        return float(struct.unpack("<i", struct.pack("<f", raw))[0])


@dataclass
class _MissionRun:
    state: MissionState = MissionState.NO_MISSION
    climb_first: bool = False
    hold_until_s: float = 0.0
    target: Target | None = None
    jumps_done: dict[int, int] = field(default_factory=dict)


class MockPX4:
    """One mock PX4 multirotor on a UDP port. ``await start()`` / ``await stop()`` or ``async with``."""

    def __init__(self, world: World | None = None, config: Px4Config | None = None,
                 faults: Px4Faults | None = None) -> None:
        self.config = config or Px4Config()
        self.faults = faults or Px4Faults()
        self.world = world or World()
        home = self.config.home
        self.frame: LocalFrame = self.world.frame  # spray log and slick share the world's ENU frame
        self.home_enu = self._to_enu(home.lat_deg, home.lon_deg)
        self.endpoint = MavlinkEndpoint(system_id=self.config.system_id, component_id=self.config.component_id,
                                        target=self.config.target, bind=self.config.bind,
                                        faults=self.faults.link, signing_key=self.config.signing_key,
                                        on_message=self._on_message)
        self.mission = Px4MissionManager(self.endpoint, self.statustext, self.faults.mission,
                                         on_replaced=self._on_mission_replaced,
                                         on_set_current=self._on_set_current)
        self.model = Multicopter(self.config.profile)
        self.model.state.east, self.model.state.north = self.home_enu
        self.params = Px4Params(self.config.profile)
        self.mode = Px4Mode.AUTO_LOITER
        self.armed = False
        self.landed = True
        self.sprayer_on = False
        self.battery_pct = float(self.config.battery_pct)
        self.payload_kg = float(self.config.profile.payload_kg)
        self.speed_mps = self.config.profile.cruise_speed_mps
        self.reached_log: list[int] = []
        self.statustexts: list[str] = []
        self.commands_received: list[int] = []
        self._run = _MissionRun()
        self._hold: Target | None = None
        self._rtl_phase = RtlPhase.CLIMB
        self._takeoff_alt_m: float | None = None
        self._landed_since_s: float | None = None
        self._low_battery_acted = False
        self._task: asyncio.Task[None] | None = None
        self._sim_last = 0.0
        self.telemetry = Px4Telemetry(self)

    # ------------------------------------------------------------------ life cycle
    async def start(self) -> MockPX4:
        await self.endpoint.open()
        self._sim_last = self.world.clock.now()
        self._task = asyncio.create_task(self._run_loop(), name=f"mock-px4-{self.config.vehicle_id}")
        self.send_heartbeat()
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
        next_heartbeat = time.monotonic() + HEARTBEAT_S
        while True:
            self._advance_physics()
            self.mission.tick()
            now = time.monotonic()
            if now >= next_heartbeat:
                self.send_heartbeat()
                next_heartbeat = now + HEARTBEAT_S
            self.telemetry.send_due(now)
            await asyncio.sleep(self._sleep_s(now, next_heartbeat))

    def _sleep_s(self, now: float, next_heartbeat: float) -> float:
        due = min(next_heartbeat, self.telemetry.next_due())
        return min(0.02, max(0.001, due - now))

    # ------------------------------------------------------------------ geometry
    def _to_enu(self, lat: float, lon: float) -> tuple[float, float]:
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
    def statustext(self, severity: int, text: str) -> None:
        self.statustexts.append(text)
        log.debug("%s: %s", self.config.vehicle_id, text)
        self.endpoint.send(self.endpoint.mav.statustext_encode(severity, text[:50].encode(), 0, 0))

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
        return mav.MAV_STATE_CRITICAL if self._low_battery_acted else mav.MAV_STATE_ACTIVE

    def landed_state(self) -> int:
        """EXTENDED_SYS_STATE.landed_state (MAV_LANDED_STATE)."""
        if self.landed:
            return mav.MAV_LANDED_STATE_ON_GROUND
        if self.mode == Px4Mode.AUTO_TAKEOFF:
            return mav.MAV_LANDED_STATE_TAKEOFF
        if self.mode == Px4Mode.AUTO_LAND or (self.mode == Px4Mode.AUTO_RTL and self._rtl_phase == RtlPhase.LAND):
            return mav.MAV_LANDED_STATE_LANDING
        return mav.MAV_LANDED_STATE_IN_AIR

    def mission_state(self) -> MissionState:
        """MISSION_CURRENT.mission_state; ACTIVE shows as PAUSED outside mission mode."""
        if not self.mission.mission:
            return MissionState.NO_MISSION
        if self._run.state == MissionState.ACTIVE and self.mode != Px4Mode.AUTO_MISSION:
            return MissionState.PAUSED
        return self._run.state

    # ------------------------------------------------------------------ messages in
    def _on_message(self, msg: Any) -> None:
        if self.mission.handle(msg):
            return
        handler = self._MESSAGE_HANDLERS.get(msg.get_type())
        if handler is not None:
            handler(self, msg)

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

    def _on_param_request_list(self, msg: Any) -> None:
        if self._for_me(msg):
            for index, name in enumerate(self.params.names()):
                self._send_param(name, index)

    def _on_param_request_read(self, msg: Any) -> None:
        if not self._for_me(msg):
            return
        names = self.params.names()
        name = _param_name(msg.param_id) if msg.param_index < 0 else (
            names[msg.param_index] if msg.param_index < len(names) else "")
        if name in self.params.values:
            self._send_param(name, names.index(name))

    def _on_param_set(self, msg: Any) -> None:
        name = _param_name(msg.param_id)
        if not self._for_me(msg) or name not in self.params.values:
            return
        ptype = self.params.values[name][1]
        self.params.values[name] = (self.params.decode(msg.param_value, ptype), ptype)
        self._send_param(name, self.params.names().index(name))

    def _send_param(self, name: str, index: int) -> None:
        value, ptype = self.params.values[name]
        self.endpoint.send(self.endpoint.mav.param_value_encode(
            name.encode(), self.params.encode(value, ptype), ptype, len(self.params.values), index))

    # ------------------------------------------------------------------ commands
    def _on_command(self, msg: Any) -> None:
        if not self._for_me(msg):
            return
        cmd = msg.command
        self.commands_received.append(cmd)
        if cmd in self.faults.ignore_commands:
            return
        result = self.faults.command_results.get(cmd)
        if result is None:
            handler = self._COMMANDS.get(cmd)
            result = handler(self, _CommandArgs.of(msg)) if handler else mav.MAV_RESULT_UNSUPPORTED
        self.endpoint.send(self.endpoint.mav.command_ack_encode(
            cmd, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent()))
        self._after_command(cmd, _CommandArgs.of(msg), result)

    def _after_command(self, cmd: int, args: _CommandArgs, result: int) -> None:
        """Messages a command asks for go out after its ACK, as PX4 does."""
        if result != mav.MAV_RESULT_ACCEPTED:
            return
        if cmd == mav.MAV_CMD_REQUEST_MESSAGE:
            self.telemetry.send(_as_int(args.p[0]))
        elif cmd == mav.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            self.telemetry.send(mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION)

    def _cmd_arm_disarm(self, args: _CommandArgs) -> int:
        force = _as_int(args.p[1]) == FORCE_MAGIC
        if args.p[0] >= 0.5:
            return self.arm(force)
        return self.disarm(force)

    def arm_refusal(self) -> str | None:
        """Why PX4 would refuse to arm now, or None."""
        if self.faults.gps_lost:
            return "Arming denied: no global position"
        if self.battery_pct <= self.config.low_battery_rtl_pct:
            return "Arming denied: low battery"
        return None

    def arm(self, force: bool = False) -> int:
        if self.armed:
            return mav.MAV_RESULT_ACCEPTED
        refusal = None if force else self.arm_refusal()
        if refusal is not None:
            self.statustext(mav.MAV_SEVERITY_CRITICAL, refusal)
            return mav.MAV_RESULT_TEMPORARILY_REJECTED
        self.armed, self._landed_since_s = True, None
        self._low_battery_acted = False
        self._enter_mode_hold_point()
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

    def _cmd_takeoff(self, args: _CommandArgs) -> int:
        if not self.armed:
            self.statustext(mav.MAV_SEVERITY_CRITICAL, "Takeoff denied: disarmed")
            return mav.MAV_RESULT_TEMPORARILY_REJECTED
        if math.isfinite(args.p[6]):  # PX4: NAV_TAKEOFF param7 is AMSL; NaN = MIS_TAKEOFF_ALT
            self._takeoff_alt_m = args.p[6] - self.home_amsl_m
        return self.request_mode(Px4Mode.AUTO_TAKEOFF)

    def _cmd_set_mode(self, args: _CommandArgs) -> int:
        if not _as_int(args.p[0]) & mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return mav.MAV_RESULT_UNSUPPORTED
        mode = Px4Mode.from_main_sub(_as_int(args.p[1]), _as_int(args.p[2]))
        if mode is None:
            return mav.MAV_RESULT_UNSUPPORTED
        return self.request_mode(mode)

    def _cmd_mission_start(self, args: _CommandArgs) -> int:
        first = _as_int(args.p[0]) if math.isfinite(args.p[0]) else 0
        if 0 < first < len(self.mission.mission):
            self.mission.set_current(first)
        return self.request_mode(Px4Mode.AUTO_MISSION)

    def _cmd_rtl(self, args: _CommandArgs) -> int:
        return self.request_mode(Px4Mode.AUTO_RTL)

    def _cmd_land(self, args: _CommandArgs) -> int:
        return self.request_mode(Px4Mode.AUTO_LAND)

    def _cmd_set_actuator(self, args: _CommandArgs) -> int:
        self._apply_actuators(args.p)
        return mav.MAV_RESULT_ACCEPTED

    def _cmd_set_servo(self, args: _CommandArgs) -> int:
        self._apply_servo(args.p[0], args.p[1])
        return mav.MAV_RESULT_ACCEPTED

    def _cmd_change_speed(self, args: _CommandArgs) -> int:
        if args.p[1] > 0:
            self.speed_mps = min(args.p[1], self.config.profile.max_speed_mps)
        return mav.MAV_RESULT_ACCEPTED

    def _cmd_reposition(self, args: _CommandArgs) -> int:
        if not self.armed or self.landed:
            return mav.MAV_RESULT_TEMPORARILY_REJECTED
        lat, lon = args.lat_lon()
        s = self.model.state
        east, north = self._to_enu(lat, lon) if math.isfinite(lat) else (s.east, s.north)
        up = args.p[6] - self.home_amsl_m if math.isfinite(args.p[6]) else s.up
        self._set_mode(Px4Mode.AUTO_LOITER)
        self._hold = Target(east, north, up, self.speed_mps)
        return mav.MAV_RESULT_ACCEPTED

    def _cmd_set_mission_current(self, args: _CommandArgs) -> int:
        seq = _as_int(args.p[0])
        if not 0 <= seq < len(self.mission.mission):
            return mav.MAV_RESULT_DENIED
        self.mission.set_current(seq)
        self._on_set_current(seq)
        return mav.MAV_RESULT_ACCEPTED

    def _cmd_set_message_interval(self, args: _CommandArgs) -> int:
        msg_id = _as_int(args.p[0])
        if not self.telemetry.knows(msg_id) or not math.isfinite(args.p[1]):
            return mav.MAV_RESULT_UNSUPPORTED
        self.telemetry.set_interval(msg_id, args.p[1])
        return mav.MAV_RESULT_ACCEPTED

    def _cmd_request_message(self, args: _CommandArgs) -> int:
        return mav.MAV_RESULT_ACCEPTED if self.telemetry.knows(_as_int(args.p[0])) else mav.MAV_RESULT_UNSUPPORTED

    def _cmd_accept(self, args: _CommandArgs) -> int:
        return mav.MAV_RESULT_ACCEPTED

    # ------------------------------------------------------------------ modes
    def request_mode(self, mode: Px4Mode) -> int:
        """Switch mode as PX4's commander would; returns the MAV_RESULT."""
        refusal = self._mode_refusal(mode)
        if refusal is not None:
            self.statustext(mav.MAV_SEVERITY_CRITICAL, refusal)
            return mav.MAV_RESULT_TEMPORARILY_REJECTED
        if mode == Px4Mode.AUTO_MISSION:
            self._start_mission_mode()
        elif mode == Px4Mode.AUTO_RTL:
            self._start_rtl()
        elif mode == Px4Mode.AUTO_TAKEOFF:
            self._start_takeoff()
        elif mode in (Px4Mode.AUTO_LOITER, Px4Mode.POSCTL, Px4Mode.ALTCTL):
            self._enter_mode_hold_point()
        self._set_mode(mode)
        return mav.MAV_RESULT_ACCEPTED

    def _mode_refusal(self, mode: Px4Mode) -> str | None:
        if mode in (Px4Mode.MANUAL, Px4Mode.STABILIZED, Px4Mode.ACRO):
            return "Switching to manual mode denied: no RC"
        if mode == Px4Mode.OFFBOARD:
            return "Switching to Offboard denied: no offboard signal"
        if mode == Px4Mode.AUTO_MISSION and not self.mission.mission:
            return "Switching to Mission denied: no valid mission"
        if mode.is_auto and mode != Px4Mode.AUTO_LOITER and self.faults.gps_lost and mode != Px4Mode.AUTO_LAND:
            return "Switching mode denied: no global position"
        if mode == Px4Mode.AUTO_TAKEOFF and not self.armed:
            return "Takeoff denied: disarmed"
        return None

    def _set_mode(self, mode: Px4Mode) -> None:
        changed = mode != self.mode
        self.mode = mode
        if changed:
            self.send_heartbeat()

    def _enter_mode_hold_point(self) -> None:
        s = self.model.state
        self._hold = Target(s.east, s.north, s.up, self.speed_mps)

    def _start_takeoff(self) -> None:
        s = self.model.state
        alt = self._takeoff_alt_m if self._takeoff_alt_m is not None else self.params.get("MIS_TAKEOFF_ALT")
        self._takeoff_alt_m = None
        self._hold = Target(s.east, s.north, max(alt, s.up), self.speed_mps)

    def _start_rtl(self) -> None:
        rtl_alt = self.params.get("RTL_RETURN_ALT")
        if self.landed:
            self._rtl_phase = RtlPhase.LAND
        elif self.model.state.up < rtl_alt - ALT_ACCEPT_M:
            self._rtl_phase = RtlPhase.CLIMB
        else:
            self._rtl_phase = RtlPhase.RETURN

    # ------------------------------------------------------------------ mission execution
    def _on_mission_replaced(self, current: int) -> None:
        self._run = _MissionRun(state=MissionState.NOT_STARTED if self.mission.mission else MissionState.NO_MISSION)
        self.reached_log.clear()
        self.telemetry.send(mav.MAVLINK_MSG_ID_MISSION_CURRENT)

    def _on_set_current(self, seq: int) -> None:
        self._run.target = None
        if self._run.state == MissionState.COMPLETE:
            self._run.state = MissionState.NOT_STARTED
        self.telemetry.send(mav.MAVLINK_MSG_ID_MISSION_CURRENT)

    def _start_mission_mode(self) -> None:
        if self._run.state in (MissionState.COMPLETE, MissionState.NO_MISSION):
            self.mission.set_current(0)
            self.reached_log.clear()
        self._run.state = MissionState.ACTIVE
        self._run.target = None
        self._run.climb_first = self.landed

    def _current_item(self) -> StoredItem | None:
        items, seq = self.mission.mission, self.mission.current_seq
        return items[seq] if 0 <= seq < len(items) else None

    def _item_enu_up(self, item: StoredItem) -> tuple[float, float, float]:
        s = self.model.state
        east, north = self._to_enu(item.x, item.y) if math.isfinite(item.x) and math.isfinite(item.y) else (
            s.east, s.north)
        up = item.z if item.relative_alt else item.z - self.home_amsl_m
        return east, north, (up if math.isfinite(up) else s.up)

    def _mission_target(self) -> Target | None:
        """The setpoint in AUTO_MISSION; runs DO items and reached checks."""
        if self._run.state != MissionState.ACTIVE:
            return self._hold
        for _ in range(len(self.mission.mission) + 1):
            item = self._current_item()
            if item is None:
                self._finish_mission()
                return self._hold
            target = self._item_target(item)
            if target is not None:
                return target
            if self._run.state != MissionState.ACTIVE or self.mode != Px4Mode.AUTO_MISSION:
                return self._hold
        return self._hold

    def _item_target(self, item: StoredItem) -> Target | None:
        """A setpoint while ``item`` is being flown, or None once it is done (and the next is current)."""
        if not item.is_global:
            self._do_item(item)
            return None
        if self._run.target is None:
            self._run.target = self._nav_target(item)
        target = self._run.target
        if self._run.climb_first:  # started on the ground: climb straight up to the item's altitude first
            s = self.model.state
            if abs(s.up - target.up) > ALT_ACCEPT_M and item.command != mav.MAV_CMD_NAV_LAND:
                return Target(s.east, s.north, target.up, self.speed_mps)
            self._run.climb_first = False
        if not self._nav_reached(item, target):
            return target
        if self._run.hold_until_s == 0.0 and item.param1 > 0 and item.command == mav.MAV_CMD_NAV_WAYPOINT:
            self._run.hold_until_s = self.world.clock.now() + item.param1
        if self.world.clock.now() < self._run.hold_until_s:
            return target
        self._item_reached()
        return None

    def _nav_target(self, item: StoredItem) -> Target:
        east, north, up = self._item_enu_up(item)
        s = self.model.state
        if item.command in (mav.MAV_CMD_NAV_TAKEOFF, mav.MAV_CMD_NAV_VTOL_TAKEOFF):
            return Target(s.east, s.north, up, self.speed_mps)
        if item.command == mav.MAV_CMD_NAV_LAND:
            return Target(east, north, 0.0, self.speed_mps, descent_profile=True)
        return Target(east, north, up, self.speed_mps)

    def _acceptance_radius(self, item: StoredItem) -> float:
        if item.command == mav.MAV_CMD_NAV_WAYPOINT and item.param2 > 0:
            return item.param2
        return self.params.get("NAV_ACC_RAD")

    def _nav_reached(self, item: StoredItem, target: Target) -> bool:
        s = self.model.state
        if item.command == mav.MAV_CMD_NAV_LAND:
            return self.landed
        if item.command == mav.MAV_CMD_NAV_LOITER_UNLIM:
            return False
        close = s.distance_to(target.east, target.north) <= self._acceptance_radius(item)
        return close and abs(s.up - target.up) <= ALT_ACCEPT_M

    def _do_item(self, item: StoredItem) -> None:
        cmd = item.command
        if cmd == mav.MAV_CMD_DO_SET_ACTUATOR:
            self._apply_actuators((item.param1, item.param2, item.param3, item.param4, item.x, item.y, item.z))
        elif cmd == mav.MAV_CMD_DO_CHANGE_SPEED and item.param2 > 0:
            self.speed_mps = min(item.param2, self.config.profile.max_speed_mps)
        elif cmd == mav.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            self._item_reached()
            self._start_rtl()
            self._set_mode(Px4Mode.AUTO_RTL)
            self._run.state = MissionState.COMPLETE
            return
        elif cmd == mav.MAV_CMD_DO_JUMP and self._jump(item):
            return
        self._item_reached()

    def _jump(self, item: StoredItem) -> bool:
        seq = self.mission.current_seq
        done = self._run.jumps_done.get(seq, 0)
        if done >= _as_int(item.param2) or not 0 <= _as_int(item.param1) < len(self.mission.mission):
            return False
        self._run.jumps_done[seq] = done + 1
        self.mission.set_current(_as_int(item.param1))
        self._run.target = None
        return True

    def _item_reached(self) -> None:
        seq = self.mission.current_seq
        self.reached_log.append(seq)
        self.endpoint.send(self.endpoint.mav.mission_item_reached_encode(seq))
        self._run.target, self._run.hold_until_s = None, 0.0
        if seq + 1 < len(self.mission.mission):
            self.mission.set_current(seq + 1)
            self.telemetry.send(mav.MAVLINK_MSG_ID_MISSION_CURRENT)
        else:
            self._finish_mission()

    def _finish_mission(self) -> None:
        if self._run.state != MissionState.COMPLETE:
            self._run.state = MissionState.COMPLETE
            self._enter_mode_hold_point()
            self.telemetry.send(mav.MAVLINK_MSG_ID_MISSION_CURRENT)

    # ------------------------------------------------------------------ sprayer
    def _apply_actuators(self, params: tuple[float, ...]) -> None:
        index = self.config.sprayer_actuator - 1
        group = params[6] if math.isfinite(params[6]) else 0.0
        if int(group) != index // 6:
            return
        value = params[index % 6]
        if math.isfinite(value):
            self.set_sprayer(value > 0.5)

    def _apply_servo(self, channel: float, pwm: float) -> None:
        if _as_int(channel) == self.config.sprayer_servo_channel and math.isfinite(pwm):
            self.set_sprayer(pwm >= 1500)

    def set_sprayer(self, on: bool) -> None:
        if on == self.sprayer_on:
            return
        self.sprayer_on = on
        s = self.model.state
        self.world.log_switch(self.config.vehicle_id, on, s.east, s.north, s.up)

    def swath_width_m(self) -> float:
        """L = sqrt(2) * H * tan(theta) (thesis eq. 4.1-4.2) at the current height."""
        return math.sqrt(2.0) * max(self.model.state.up, 0.0) * math.tan(math.radians(self.config.nozzle_half_angle_deg))

    def _spray(self, dt: float) -> None:
        if not (self.sprayer_on and self.armed and not self.landed and self.payload_kg > 0):
            return
        kg = min(self.config.flow_kg_per_s * dt, self.payload_kg)
        self.payload_kg -= kg
        s = self.model.state
        self.world.drop(self.config.vehicle_id, s.east, s.north, s.up, self.swath_width_m(), kg)

    # ------------------------------------------------------------------ physics
    def _advance_physics(self) -> None:
        now = self.world.clock.now()
        elapsed, self._sim_last = now - self._sim_last, now
        steps = max(1, math.ceil(elapsed / self.config.physics_dt_s))
        for _ in range(steps):
            self._step(elapsed / steps)

    def _step(self, dt: float) -> None:
        if dt <= 0:
            return
        target = self._mode_target() if self.armed else None
        if self.armed:
            self.model.step(dt, target, self.world.wind)
        self._update_landed(target)
        self._spray(dt)
        self._drain_battery(dt)
        self._failsafes()

    def _mode_target(self) -> Target | None:
        s = self.model.state
        if self.mode == Px4Mode.AUTO_MISSION:
            return self._mission_target()
        if self.mode == Px4Mode.AUTO_TAKEOFF:
            return self._takeoff_target()
        if self.mode == Px4Mode.AUTO_RTL:
            return self._rtl_target()
        if self.mode == Px4Mode.AUTO_LAND:
            return Target(s.east, s.north, 0.0, self.speed_mps, descent_profile=True)
        return self._hold

    def _takeoff_target(self) -> Target | None:
        target = self._hold
        if target is not None and abs(self.model.state.up - target.up) <= 0.3:
            self._enter_mode_hold_point()
            self._set_mode(Px4Mode.AUTO_LOITER)
        return target

    def _rtl_target(self) -> Target:
        s, (he, hn) = self.model.state, self.home_enu
        rtl_alt = max(self.params.get("RTL_RETURN_ALT"), 0.0)
        if self._rtl_phase == RtlPhase.CLIMB:
            if s.up >= rtl_alt - ALT_ACCEPT_M:
                self._rtl_phase = RtlPhase.RETURN
            return Target(s.east, s.north, rtl_alt, self.speed_mps)
        if self._rtl_phase == RtlPhase.RETURN:
            if s.distance_to(he, hn) <= self.params.get("NAV_ACC_RAD"):
                self._rtl_phase = RtlPhase.LAND
            return Target(he, hn, s.up, self.speed_mps)
        return Target(he, hn, 0.0, self.speed_mps, descent_profile=True)

    def _update_landed(self, target: Target | None) -> None:
        s = self.model.state
        climbing = target is not None and target.up > 0.05
        was_landed = self.landed
        self.landed = s.up <= 0.05 and not climbing
        if self.landed and not was_landed:
            self._landed_since_s = self.world.clock.now()
        if self.landed and self.armed and self._landed_since_s is not None and not climbing:
            if self.world.clock.now() - self._landed_since_s >= LANDED_DISARM_S:
                s.up, s.vu = 0.0, 0.0  # on the ground (the descent's last step may leave 1e-19 m)
                self.disarm()
        if not self.landed:
            self._landed_since_s = None

    def _drain_battery(self, dt: float) -> None:
        if not self.armed:
            return
        load = 0.02 if self.landed else self.model.power_factor(self.world.wind)
        self.battery_pct = max(0.0, self.battery_pct - 100.0 * load * dt / self.config.profile.endurance_s)

    def _failsafes(self) -> None:
        if not self.armed or self.landed:
            return
        if self.faults.gps_lost and self.mode.is_auto and self.mode != Px4Mode.AUTO_LAND:
            self.statustext(mav.MAV_SEVERITY_CRITICAL, "Failsafe activated: no global position, landing")
            self._set_mode(Px4Mode.AUTO_LAND)
        elif self.battery_pct <= self.config.critical_battery_land_pct and self.mode != Px4Mode.AUTO_LAND:
            self.statustext(mav.MAV_SEVERITY_EMERGENCY, "Critical battery level! Landing")
            self._set_mode(Px4Mode.AUTO_LAND)
        elif (self.battery_pct <= self.config.low_battery_rtl_pct and not self._low_battery_acted
              and self.mode not in (Px4Mode.AUTO_RTL, Px4Mode.AUTO_LAND)):
            self._low_battery_acted = True
            self.statustext(mav.MAV_SEVERITY_CRITICAL, "Low battery level! Returning to launch")
            self._start_rtl()
            self._set_mode(Px4Mode.AUTO_RTL)

    _MESSAGE_HANDLERS: dict[str, Callable[[MockPX4, Any], None]] = {
        "COMMAND_LONG": _on_command,
        "COMMAND_INT": _on_command,
        "PING": _on_ping,
        "TIMESYNC": _on_timesync,
        "SET_MODE": _on_set_mode,
        "PARAM_REQUEST_LIST": _on_param_request_list,
        "PARAM_REQUEST_READ": _on_param_request_read,
        "PARAM_SET": _on_param_set,
    }

    _COMMANDS: dict[int, Callable[[MockPX4, _CommandArgs], int]] = {
        mav.MAV_CMD_COMPONENT_ARM_DISARM: _cmd_arm_disarm,
        mav.MAV_CMD_NAV_TAKEOFF: _cmd_takeoff,
        mav.MAV_CMD_DO_SET_MODE: _cmd_set_mode,
        mav.MAV_CMD_MISSION_START: _cmd_mission_start,
        mav.MAV_CMD_NAV_RETURN_TO_LAUNCH: _cmd_rtl,
        mav.MAV_CMD_NAV_LAND: _cmd_land,
        mav.MAV_CMD_DO_SET_ACTUATOR: _cmd_set_actuator,
        mav.MAV_CMD_DO_SET_SERVO: _cmd_set_servo,
        mav.MAV_CMD_DO_CHANGE_SPEED: _cmd_change_speed,
        mav.MAV_CMD_DO_REPOSITION: _cmd_reposition,
        mav.MAV_CMD_DO_SET_MISSION_CURRENT: _cmd_set_mission_current,
        mav.MAV_CMD_SET_MESSAGE_INTERVAL: _cmd_set_message_interval,
        mav.MAV_CMD_REQUEST_MESSAGE: _cmd_request_message,
        mav.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: _cmd_accept,
    }


@dataclass(frozen=True)
class _CommandArgs:
    """COMMAND_LONG and COMMAND_INT seen the same way: seven params (x/y as degrees for INT)."""

    p: tuple[float, float, float, float, float, float, float]
    is_int: bool

    @classmethod
    def of(cls, msg: Any) -> _CommandArgs:
        if msg.get_type() == "COMMAND_INT":
            return cls((msg.param1, msg.param2, msg.param3, msg.param4, float(msg.x), float(msg.y), msg.z), True)
        return cls((msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7), False)

    def lat_lon(self) -> tuple[float, float]:
        scale = 1e-7 if self.is_int else 1.0
        return self.p[4] * scale, self.p[5] * scale


def _as_int(value: float, default: int = 0) -> int:
    """A float command parameter as an int; NaN (unused) gives ``default``."""
    return int(value) if math.isfinite(value) else default


def _param_name(raw: Any) -> str:
    text = raw.decode(errors="replace") if isinstance(raw, bytes | bytearray) else str(raw)
    return text.split("\x00", 1)[0]
