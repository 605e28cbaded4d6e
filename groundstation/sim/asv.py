"""Mock ASV: an ArduPilot Rover boat (ROAZ II) speaking MAVLink 2 on UDP.

It behaves like ArduPilot Rover as far as a ground station can see:

* HEARTBEAT as ``MAV_TYPE_SURFACE_BOAT`` / ``MAV_AUTOPILOT_ARDUPILOTMEGA`` from its own sysid,
  component 1, Rover ``custom_mode`` numbers (MANUAL 0, HOLD 4, AUTO 10, RTL 11, GUIDED 15);
  a heartbeat goes out at once on every mode or arm change.
* Mission protocol (ArduPilot ``MissionItemProtocol``): seq 0 is home (a write to it is
  accepted and ignored; downloads show the vehicle's home there, frame GLOBAL);
  the vehicle re-requests an item after ``request_resend_s`` (ArduPilot: 1 s) and cancels an
  upload after ``upload_timeout_s`` (8 s) of silence; an out-of-order item gets
  ``MISSION_ACK INVALID_SEQUENCE``; a stray item after a finished upload gets ``ERROR``;
  downloads during an upload get ``DENIED``. Unlike ArduPilot (which writes items as they
  arrive) the mock keeps its previous mission until a whole upload succeeded, as the
  MAVLink spec asks.
* COMMAND_LONG / COMMAND_INT with COMMAND_ACK: arm/disarm, DO_SET_MODE, MISSION_START,
  NAV_RETURN_TO_LAUNCH, DO_SET_SERVO (sprinkler pump and aim), DO_SET_MISSION_CURRENT;
  SET_MODE and MISSION_SET_CURRENT messages too.
* Twin-thruster kinematics: surge speed with acceleration limit (cruise 2, max 5 m/s), yaw
  rate limited to ``cruise / turn_radius``; drift by the world's current and a share of its
  wind; waypoint reached inside WP_RADIUS (10 m).
* Sprinkler: pump on a servo channel (on above 1500 us), aim on another (1500 us = along the
  heading, +-500 us = +-180 deg, as :class:`groundstation.planning.missions.SprinklerServo`);
  while the pump runs, product lands ``reach_m`` off the boat in the aim direction and goes
  into the world's spray log and dose map.
* ``legacy_requests=True`` asks items with the legacy ``MISSION_REQUEST`` (as ArduPilot's
  queued requests and PX4 on a fresh link do); the answer should still be ``MISSION_ITEM_INT``.
* Faults on demand (:class:`AsvFaults`, the endpoint's :class:`LinkFaults`, :meth:`MockASV.drop_link`).
"""

from __future__ import annotations

import asyncio
import collections
import logging
import math
import time
from dataclasses import dataclass, field
from typing import Any

from groundstation.geo import LocalFrame
from groundstation.model import ROAZ_II, GeoPoint, MavCmd, VehicleProfile
from groundstation.sim.asv_ardupilot import ArduPilotExtras
from groundstation.sim.asv_motion import BoatState, step_boat, wrap_pi  # noqa: F401
from groundstation.sim.asv_mission import (_MISSION, _NAV_LAST, SUPPORTED_MISSION_COMMANDS, MissionServer,  # noqa: F401
                                         UploadState, _Receive)
from groundstation.sim.asv_telemetry import MODE_NAMES, MODES, TelemetrySender
from groundstation.sim.transport import DIALECT as mavlink
from groundstation.sim.transport import LinkFaults, MavlinkEndpoint
from groundstation.sim.world import SimClock, World

log = logging.getLogger(__name__)

Message = Any

_DRIVING_MODES = {"AUTO", "RTL", "GUIDED", "SMART_RTL"}

_GLOBAL_FRAMES = {0, 3, 5, 6, 10, 11}


@dataclass
class AsvFaults:
    """Vehicle-side faults; change the fields at any time.

    ``mission_reject``: answer every MISSION_COUNT with this MAV_MISSION_RESULT name (``NO_SPACE``, ``DENIED`` ...).
    ``reject_item_seq``: answer this item with ``MAV_MISSION_ERROR`` (storage failure mid-upload).
    ``deny_commands``: MAV_CMD -> MAV_RESULT name to answer (``DENIED``, ``FAILED`` ...), with ``deny_reason``
    as a STATUSTEXT. ``ignore_commands``: MAV_CMDs never answered. ``gps_lost``: no fix (EKF failsafe -> HOLD).
    ``battery_pct``: force the battery level (low battery -> failsafe RTL below ``BATT_LOW_PCT``).
    """

    mission_reject: str | None = None
    reject_item_seq: int | None = None
    deny_commands: dict[int, str] = field(default_factory=dict)
    deny_reason: str = "PreArm: denied by fault injection"
    ignore_commands: set[int] = field(default_factory=set)
    gps_lost: bool = False
    battery_pct: float | None = None


@dataclass(frozen=True)
class Sprinkler:
    """The pump and the aiming servo of the sprinkler."""

    pump_channel: int = 10
    aim_channel: int = 9
    centre_us: int = 1500
    half_range_us: int = 500
    span_deg: float = 180.0
    reach_m: float = 8.0
    width_m: float = 4.0
    rate_kg_s: float = 0.05

    def aim_deg(self, pwm_us: int) -> float:
        return (pwm_us - self.centre_us) / self.half_range_us * self.span_deg


# --------------------------------------------------------------------------- the mock


class MockASV(MissionServer, TelemetrySender):
    """A mock ArduPilot Rover boat on UDP: ``await start()``, ``await stop()``."""

    BATT_LOW_PCT = 20.0

    def __init__(self, target: tuple[str, int] | None = ("127.0.0.1", 14541), sysid: int = 2,
                 home: GeoPoint | None = None, profile: VehicleProfile = ROAZ_II, speed_factor: float = 1.0,
                 faults: AsvFaults | None = None, link_faults: LinkFaults | None = None,
                 signing_key: bytes | None = None, bind: tuple[str, int] = ("127.0.0.1", 0),
                 world: World | None = None, sprinkler: Sprinkler | None = None, telemetry_hz: float = 5.0,
                 wp_radius_m: float | None = None, max_items: int = 700, windage: float = 0.03,
                 request_resend_s: float = 1.0, upload_timeout_s: float = 8.0,
                 legacy_requests: bool = True, clock_ahead_s: float = 0.0) -> None:
        self.home = home or profile.home or GeoPoint(41.1790, -8.7150)
        self.profile = profile
        self.world = world or World(frame=LocalFrame(self.home.lat_deg, self.home.lon_deg),
                                    clock=SimClock(speed_factor))
        self.frame = self.world.frame
        self.faults = faults or AsvFaults()
        self.sprinkler = sprinkler or Sprinkler()
        self.telemetry_hz = telemetry_hz
        self.wp_radius_m = wp_radius_m if wp_radius_m is not None else profile.acceptance_radius_m or 10.0
        self.max_items = max_items
        self.windage = windage
        self.request_resend_s = request_resend_s
        self.upload_timeout_s = upload_timeout_s
        self.legacy_requests = legacy_requests
        self.endpoint = MavlinkEndpoint(system_id=sysid, component_id=1, target=target, bind=bind,
                                        faults=link_faults, on_message=self._on_message)
        self.sysid = sysid
        self.ardupilot = ArduPilotExtras(self, clock_ahead_s)
        self.ardupilot.install_codec(signing_key)
        east, north = self.frame.to_enu(self.home.lon_deg, self.home.lat_deg)
        self.boat = BoatState(east_m=float(east), north_m=float(north))
        self._home_enu = (float(east), float(north))
        self.mode = "MANUAL"                    # ArduRover: INITIALISING, then MANUAL
        self.armed = False
        self.mission: list[Message] = []        # items 1..N as MISSION_ITEM_INT (home excluded)
        self.current_seq = 0
        self.mission_complete = False
        self.reached: list[int] = []
        self.servos: dict[int, int] = {}
        self.guided_target: tuple[float, float] | None = None
        self.speed_mps = profile.cruise_speed_mps
        self.battery_pct = 100.0
        self.upload_state = UploadState.IDLE
        self.received_item_types: collections.Counter[str] = collections.Counter()
        self._rx: _Receive | None = None
        self._hold_until: float | None = None
        self._battery_failsafe = False
        self._tasks: list[asyncio.Task[None]] = []
        self._boot = time.monotonic()
        self._handlers = {
            "MISSION_COUNT": self._on_mission_count, "MISSION_ITEM_INT": self._on_mission_item,
            "MISSION_ITEM": self._on_mission_item, "MISSION_REQUEST_LIST": self._on_request_list,
            "MISSION_REQUEST_INT": self._on_item_request, "MISSION_REQUEST": self._on_item_request,
            "MISSION_CLEAR_ALL": self._on_clear_all, "MISSION_SET_CURRENT": self._on_set_current_msg,
            "MISSION_ACK": lambda m: None, "COMMAND_LONG": self._on_command, "COMMAND_INT": self._on_command,
            "SET_MODE": self._on_set_mode_msg, "SET_POSITION_TARGET_GLOBAL_INT": self._on_position_target,
            **self.ardupilot.handlers(),
        }

    # ---------------------------------------------------------------- lifecycle

    async def start(self) -> MockASV:
        await self.endpoint.open()
        self._tasks = [asyncio.create_task(self._physics_loop()), asyncio.create_task(self._telemetry_loop()),
                       asyncio.create_task(self._slow_loop())]
        self._send_heartbeat()
        return self

    async def stop(self) -> None:
        for task in self._tasks:
            task.cancel()
        await asyncio.gather(*self._tasks, return_exceptions=True)
        self._tasks = []
        self.endpoint.close()

    async def __aenter__(self) -> MockASV:
        return await self.start()

    async def __aexit__(self, *exc: object) -> None:
        await self.stop()

    @property
    def address(self) -> tuple[str, int]:
        return self.endpoint.local_address

    @property
    def link_faults(self) -> LinkFaults:
        return self.endpoint.faults

    def drop_link(self, seconds: float) -> None:
        """Nothing passes either way for ``seconds`` (wall clock)."""
        self.endpoint.drop_link(seconds)

    @property
    def position(self) -> GeoPoint:
        lon, lat = self.frame.to_wgs84(self.boat.east_m, self.boat.north_m)
        return GeoPoint(float(lat), float(lon), 0.0)

    @property
    def sprinkler_on(self) -> bool:
        return self.servos.get(self.sprinkler.pump_channel, 1000) > 1500

    @property
    def aim_deg(self) -> float:
        return self.sprinkler.aim_deg(self.servos.get(self.sprinkler.aim_channel, self.sprinkler.centre_us))

    def mission_positions(self) -> list[tuple[float, float]]:
        """(lat, lon) of the stored navigation items, for tests."""
        return [(m.x / 1e7, m.y / 1e7) for m in self.mission if m.command < _NAV_LAST and m.frame in _GLOBAL_FRAMES]

    # ---------------------------------------------------------------- dispatch

    def _send(self, msg: Message) -> None:
        self.endpoint.send(msg)

    def _for_me(self, msg: Message) -> bool:
        target = getattr(msg, "target_system", self.sysid)
        return target in (0, self.sysid)

    def _on_message(self, msg: Message) -> None:
        handler = self._handlers.get(msg.get_type())
        if handler is not None and self._for_me(msg):
            handler(msg)

    def _statustext(self, text: str, severity: int = mavlink.MAV_SEVERITY_INFO) -> None:
        self._send(mavlink.MAVLink_statustext_message(severity, text.encode()[:50]))

    def _mission_ack(self, msg: Message, result: int) -> None:
        self._send(mavlink.MAVLink_mission_ack_message(msg.get_srcSystem(), msg.get_srcComponent(), result, _MISSION))

    # ---------------------------------------------------------------- commands

    def _on_command(self, msg: Message) -> None:
        if msg.command in self.faults.ignore_commands:
            return
        denied = self.faults.deny_commands.get(msg.command)
        if denied is not None:
            self._statustext(self.faults.deny_reason, mavlink.MAV_SEVERITY_CRITICAL)
            self._command_ack(msg, int(getattr(mavlink, f"MAV_RESULT_{denied}")))
            return
        self._command_ack(msg, self._execute(msg))

    def _command_ack(self, msg: Message, result: int) -> None:
        self._send(mavlink.MAVLink_command_ack_message(msg.command, result, 0, 0, msg.get_srcSystem(),
                                                       msg.get_srcComponent()))

    def _execute(self, msg: Message) -> int:
        command, p1, p2 = msg.command, msg.param1, msg.param2
        if command == MavCmd.COMPONENT_ARM_DISARM:
            return self._arm(p1 >= 0.5)
        if command == MavCmd.DO_SET_MODE:
            return self._mode_from(int(p1), int(p2))
        if command == MavCmd.MISSION_START:
            return self._mission_start()
        if command == MavCmd.NAV_RETURN_TO_LAUNCH:
            return self._set_mode("RTL")
        if command == MavCmd.DO_SET_SERVO:
            return self._set_servo(int(p1), int(p2))
        if command == 224:  # DO_SET_MISSION_CURRENT
            return _result(self._set_current(int(p1)), mavlink.MAV_RESULT_DENIED)
        if command == MavCmd.REQUEST_MESSAGE:
            return self._request_message(int(p1))
        return mavlink.MAV_RESULT_UNSUPPORTED

    def _arm(self, arm: bool) -> int:
        if arm and self.faults.gps_lost:
            self._statustext("PreArm: GPS 1: Bad fix", mavlink.MAV_SEVERITY_CRITICAL)
            return mavlink.MAV_RESULT_FAILED
        if arm and self._battery() < self.BATT_LOW_PCT:
            self._statustext("PreArm: Battery 1 below minimum", mavlink.MAV_SEVERITY_CRITICAL)
            return mavlink.MAV_RESULT_FAILED
        if arm != self.armed:
            self.armed = arm
            self._statustext("Arming motors" if arm else "Disarming motors")
            self._send_heartbeat()
        return mavlink.MAV_RESULT_ACCEPTED

    def _mode_from(self, base_mode: int, custom_mode: int) -> int:
        if not base_mode & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED or custom_mode not in MODE_NAMES:
            return mavlink.MAV_RESULT_FAILED
        return self._set_mode(MODE_NAMES[custom_mode])

    def _set_mode(self, mode: str) -> int:
        if mode in _DRIVING_MODES and self.faults.gps_lost:
            self._statustext(f"Mode change to {mode} failed: requires position", mavlink.MAV_SEVERITY_WARNING)
            return mavlink.MAV_RESULT_FAILED
        if mode == "AUTO" and not self.mission:
            self._statustext("No Mission. Can't set AUTO.", mavlink.MAV_SEVERITY_WARNING)
            self._statustext("Flight mode change failed", mavlink.MAV_SEVERITY_WARNING)
            return mavlink.MAV_RESULT_FAILED
        if mode == "GUIDED":
            self.guided_target = (self.boat.east_m, self.boat.north_m)
        if mode != self.mode:
            self.mode = mode
            self._send_heartbeat()
        return mavlink.MAV_RESULT_ACCEPTED

    def _mission_start(self) -> int:
        result = self._set_mode("AUTO")
        if result == mavlink.MAV_RESULT_ACCEPTED and (self.mission_complete or self.current_seq == 0):
            self.current_seq, self.mission_complete = 1, False
            self._send_mission_current()
        return result

    def _set_servo(self, channel: int, pwm_us: int) -> int:
        refusal = self.ardupilot.servo_refusal(channel)
        if refusal is not None:
            self._statustext(refusal)
            return mavlink.MAV_RESULT_FAILED
        was_on = self.sprinkler_on
        self.servos[channel] = pwm_us
        if self.sprinkler_on != was_on:
            self.world.log_switch(self._vehicle_id, self.sprinkler_on,
                                  self.boat.east_m, self.boat.north_m, 0.0)
        return mavlink.MAV_RESULT_ACCEPTED

    @property
    def _vehicle_id(self) -> str:
        return self.profile.vehicle_id

    def _request_message(self, msg_id: int) -> int:
        senders = {mavlink.MAVLINK_MSG_ID_HEARTBEAT: self._send_heartbeat,
                   mavlink.MAVLINK_MSG_ID_HOME_POSITION: self._send_home}
        sender = senders.get(msg_id)
        if sender is None:
            return mavlink.MAV_RESULT_UNSUPPORTED
        sender()
        return mavlink.MAV_RESULT_ACCEPTED

    def _on_set_mode_msg(self, msg: Message) -> None:
        result = self._mode_from(msg.base_mode, msg.custom_mode)
        self._send(mavlink.MAVLink_command_ack_message(mavlink.MAVLINK_MSG_ID_SET_MODE, result))

    def _on_position_target(self, msg: Message) -> None:
        if self.mode == "GUIDED":
            east, north = self.frame.to_enu(msg.lon_int / 1e7, msg.lat_int / 1e7)
            self.guided_target = (float(east), float(north))

    # ---------------------------------------------------------------- simulation

    async def _physics_loop(self, wall_dt: float = 0.02) -> None:
        clock = self.world.clock
        last = clock.now()
        while True:
            await asyncio.sleep(wall_dt)
            now = clock.now()
            total, last = now - last, now
            steps = max(1, math.ceil(total / 0.2))
            for _ in range(steps):
                self._step(total / steps, now)
            self._upload_tick()

    def _step(self, dt: float, now: float) -> None:
        self._failsafes()
        self.ardupilot.tick()
        target = self._target(now) if self.armed else None
        wind, current = self.world.wind, self.world.current
        drift = (current.east + self.windage * wind.east, current.north + self.windage * wind.north)
        step_boat(self.boat, target, self.speed_mps, self.profile, drift, dt)
        self._drain(dt)
        self._spray(dt)

    def _target(self, now: float) -> tuple[float, float] | None:
        if self.mode == "AUTO":
            return self._auto_target(now)
        if self.mode in ("RTL", "SMART_RTL"):
            return None if self._near(self._home_enu) else self._home_enu
        if self.mode == "GUIDED" and self.guided_target is not None:
            return None if self._near(self.guided_target) else self.guided_target
        return None

    def _near(self, point: tuple[float, float]) -> bool:
        return math.hypot(point[0] - self.boat.east_m, point[1] - self.boat.north_m) < self.wp_radius_m

    def _auto_target(self, now: float) -> tuple[float, float] | None:
        """Run DO items, hold at LOITER_TIME, and return the point of the current NAV item."""
        for _ in range(len(self.mission) + 1):
            if self.mission_complete or not 1 <= self.current_seq <= len(self.mission):
                return None
            item = self.mission[self.current_seq - 1]
            if item.command >= _NAV_LAST:
                if not self._skipped_at_the_end(self.current_seq):
                    self._do_item(item)
                self._advance()
                continue
            if item.command == MavCmd.NAV_RETURN_TO_LAUNCH:
                self._set_mode("RTL")
                return self._home_enu
            point = self._item_enu(item)
            if not self._near(point):
                return point
            if not self._hold_done(item, now):
                return None
            self._reached(self.current_seq)
            self._advance()
        return None

    def _skipped_at_the_end(self, seq: int) -> bool:
        """ArduRover 4.5.7 runs only the first DO item after the last NAV item, then says "Mission Complete"."""
        after = self.mission[seq:]
        previous = self.mission[seq - 2] if seq >= 2 else None
        return not any(m.command < _NAV_LAST for m in after) and previous is not None and previous.command >= _NAV_LAST

    def _hold_done(self, item: Message, now: float) -> bool:
        hold_s = item.param1 if item.command in (16, 19) and math.isfinite(item.param1) else 0.0
        if hold_s <= 0:
            return True
        if self._hold_until is None:
            self._hold_until = now + hold_s
        return now >= self._hold_until

    def _item_enu(self, item: Message) -> tuple[float, float]:
        east, north = self.frame.to_enu(item.y / 1e7, item.x / 1e7)
        return float(east), float(north)

    def _do_item(self, item: Message) -> None:
        if item.command == MavCmd.DO_SET_SERVO:
            self._set_servo(int(item.param1), int(item.param2))
        elif item.command == MavCmd.DO_CHANGE_SPEED and item.param2 > 0:
            self.speed_mps = min(float(item.param2), self.profile.max_speed_mps)

    def _reached(self, seq: int) -> None:
        self.reached.append(seq)
        self._send(mavlink.MAVLink_mission_item_reached_message(seq))
        self._statustext(f"Reached waypoint #{seq}")

    def _advance(self) -> None:
        self._hold_until = None
        if self.current_seq >= len(self.mission):
            self.mission_complete = True
            self._statustext("Mission Complete")
        else:
            self.current_seq += 1
        if self.mission_complete or self.mission[self.current_seq - 1].command < _NAV_LAST:
            self._send_mission_current()      # ArduRover: a DO item runs at once and is never "current"

    def _failsafes(self) -> None:
        if self.faults.gps_lost and self.mode in _DRIVING_MODES:
            self.mode = "HOLD"
            self._statustext("EKF failsafe: lost position, HOLD", mavlink.MAV_SEVERITY_CRITICAL)
            self._send_heartbeat()
        low = self.armed and self._battery() < self.BATT_LOW_PCT
        if low and not self._battery_failsafe and self.mode not in ("RTL", "HOLD"):
            self._battery_failsafe = True   # once, as ArduPilot: the operator may take over again
            self._statustext("Battery 1 is low: RTL", mavlink.MAV_SEVERITY_CRITICAL)
            self._set_mode("RTL")

    def _battery(self) -> float:
        return self.faults.battery_pct if self.faults.battery_pct is not None else self.battery_pct

    def _drain(self, dt: float) -> None:
        if self.armed and math.isfinite(self.profile.endurance_s):
            load = 0.3 + 0.7 * abs(self.boat.surge_mps) / self.profile.max_speed_mps
            self.battery_pct = max(0.0, self.battery_pct - 100.0 * load * dt / self.profile.endurance_s)

    def _spray(self, dt: float) -> None:
        if not self.sprinkler_on:
            return
        bearing = self.boat.heading_rad + math.radians(self.aim_deg)
        reach = self.sprinkler.reach_m
        self.world.drop(self._vehicle_id, self.boat.east_m + reach * math.sin(bearing),
                        self.boat.north_m + reach * math.cos(bearing), 0.0, self.sprinkler.width_m,
                        self.sprinkler.rate_kg_s * dt)


# --------------------------------------------------------------------------- helpers


def _result(ok: bool, failure: int) -> int:
    return mavlink.MAV_RESULT_ACCEPTED if ok else failure
