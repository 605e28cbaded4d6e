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
from enum import Enum
from typing import Any

from groundstation.geo import LocalFrame
from groundstation.model import ROAZ_II, GeoPoint, MavCmd, VehicleProfile
from groundstation.sim.asv_ardupilot import ArduPilotExtras
from groundstation.sim.transport import DIALECT as mavlink
from groundstation.sim.transport import LinkFaults, MavlinkEndpoint
from groundstation.sim.world import SimClock, World

log = logging.getLogger(__name__)

Message = Any

#: ArduPilot Rover custom_mode numbers.
MODES = {"MANUAL": 0, "ACRO": 1, "STEERING": 3, "HOLD": 4, "LOITER": 5, "AUTO": 10, "RTL": 11,
         "SMART_RTL": 12, "GUIDED": 15, "INITIALISING": 16}
MODE_NAMES = {v: k for k, v in MODES.items()}
_DRIVING_MODES = {"AUTO", "RTL", "GUIDED", "SMART_RTL"}

#: Mission commands the mock stores (Rover's list, abridged); others get UNSUPPORTED.
SUPPORTED_MISSION_COMMANDS = frozenset({
    16, 17, 19, 20, 31, 82, 93,          # NAV: WAYPOINT, LOITER_UNLIM, LOITER_TIME, RTL, LOITER_TO_ALT, SPLINE, DELAY
    112, 114, 115,                       # CONDITION: DELAY, DISTANCE, YAW
    177, 178, 179, 181, 182, 183, 184,   # DO: JUMP, CHANGE_SPEED, SET_HOME, SET_RELAY, REPEAT_RELAY, SET_SERVO, REPEAT_SERVO
    189, 205, 206, 211, 223,             # DO: LAND_START, MOUNT_CONTROL, SET_CAM_TRIGG_DIST, GRIPPER, ENGINE_CONTROL
})
_NAV_LAST = 95
_NAN_PARAM4 = frozenset({16, 21, 22, 84, 85})  # NAV_WAYPOINT, LAND, TAKEOFF, VTOL_*: yaw may be NaN
_GLOBAL_FRAMES = {0, 3, 5, 6, 10, 11}
_DOWNLOAD_FRAME = {5: 0, 6: 3, 11: 10}  # ArduPilot reports non-INT frame numbers
_MISSION = mavlink.MAV_MISSION_TYPE_MISSION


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


@dataclass
class BoatState:
    """Where the boat is (ENU metres from home) and how it moves."""

    east_m: float = 0.0
    north_m: float = 0.0
    heading_rad: float = 0.0      # compass: 0 north, clockwise
    surge_mps: float = 0.0        # through the water, along the heading
    yaw_rate_rps: float = 0.0
    ground_e_mps: float = 0.0
    ground_n_mps: float = 0.0


class UploadState(Enum):
    IDLE = "idle"
    RECEIVING = "receiving"


@dataclass
class _Receive:
    """An upload in progress: who sends it, what arrived, when."""

    sysid: int
    compid: int
    count: int
    items: list[Message] = field(default_factory=list)
    last_receive: float = 0.0
    last_request: float = 0.0

    @property
    def next_seq(self) -> int:
        return len(self.items)


# --------------------------------------------------------------------------- kinematics (pure)


def wrap_pi(angle: float) -> float:
    return (angle + math.pi) % (2 * math.pi) - math.pi


def step_boat(s: BoatState, target: tuple[float, float] | None, speed_mps: float, profile: VehicleProfile,
              drift: tuple[float, float], dt: float) -> None:
    """Advance the boat ``dt`` simulated seconds toward ``target`` (None: thrusters idle)."""
    yaw_limit = profile.cruise_speed_mps / max(profile.turn_radius_m, 1e-3)
    if target is None:
        want_speed, want_rate = 0.0, 0.0
    else:
        bearing = math.atan2(target[0] - s.east_m, target[1] - s.north_m)
        error = wrap_pi(bearing - s.heading_rad)
        want_rate = max(-yaw_limit, min(yaw_limit, 1.5 * error))
        # full speed up to 60 deg off, slower beyond (a twin-thruster boat slows to turn round)
        want_speed = min(speed_mps, profile.max_speed_mps) * max(0.25, min(1.0, math.cos(error) + 0.5))
    dv = max(-profile.accel_mps2 * dt, min(profile.accel_mps2 * dt, want_speed - s.surge_mps))
    s.surge_mps += dv
    s.yaw_rate_rps = want_rate
    s.heading_rad = (s.heading_rad + want_rate * dt) % (2 * math.pi)
    s.ground_e_mps = s.surge_mps * math.sin(s.heading_rad) + drift[0]
    s.ground_n_mps = s.surge_mps * math.cos(s.heading_rad) + drift[1]
    s.east_m += s.ground_e_mps * dt
    s.north_m += s.ground_n_mps * dt


# --------------------------------------------------------------------------- the mock


class MockASV:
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

    # ---------------------------------------------------------------- mission upload

    def _on_mission_count(self, msg: Message) -> None:
        if getattr(msg, "mission_type", _MISSION) != _MISSION:
            self._mission_ack(msg, mavlink.MAV_MISSION_UNSUPPORTED)
            return
        if self._rx is not None and (self._rx.sysid, self._rx.compid) != (msg.get_srcSystem(), msg.get_srcComponent()):
            self._mission_ack(msg, mavlink.MAV_MISSION_DENIED)
            return
        reject = self._count_rejection(msg.count)
        if reject is not None:
            self._rx, self.upload_state = None, UploadState.IDLE
            self._mission_ack(msg, reject)
            return
        self._rx = _Receive(msg.get_srcSystem(), msg.get_srcComponent(), msg.count, last_receive=time.monotonic())
        self.upload_state = UploadState.RECEIVING
        if msg.count == 0:
            self._finish_upload(msg)
        else:
            self._request_next()

    def _count_rejection(self, count: int) -> int | None:
        if self.faults.mission_reject:
            return int(getattr(mavlink, f"MAV_MISSION_{self.faults.mission_reject}"))
        if count - 1 > self.max_items:
            self._statustext(f"Only {self.max_items} items are supported", mavlink.MAV_SEVERITY_WARNING)
            return mavlink.MAV_MISSION_NO_SPACE
        return None

    def _request_next(self) -> None:
        rx = self._rx
        assert rx is not None
        rx.last_request = time.monotonic()
        request = mavlink.MAVLink_mission_request_message if self.legacy_requests else \
            mavlink.MAVLink_mission_request_int_message
        self._send(request(rx.sysid, rx.compid, rx.next_seq, _MISSION))

    def _on_mission_item(self, msg: Message) -> None:
        rx = self._rx
        if rx is None:
            self._mission_ack(msg, mavlink.MAV_MISSION_ERROR)   # ArduPilot: item outside an upload
            return
        if msg.seq != rx.next_seq:
            self._mission_ack(msg, mavlink.MAV_MISSION_INVALID_SEQUENCE)
            return
        if (msg.get_srcSystem(), msg.get_srcComponent()) != (rx.sysid, rx.compid):
            self._mission_ack(msg, mavlink.MAV_MISSION_DENIED)
            return
        result = self._check_item(msg)
        if result != mavlink.MAV_MISSION_ACCEPTED:
            self._rx, self.upload_state = None, UploadState.IDLE
            self._mission_ack(msg, result)
            return
        self.received_item_types[msg.get_type()] += 1
        rx.items.append(_as_item_int(msg))
        rx.last_receive = time.monotonic()
        if rx.next_seq == rx.count:
            self._finish_upload(msg)
        else:
            self._request_next()

    def _check_item(self, msg: Message) -> int:
        if msg.seq == self.faults.reject_item_seq:
            return mavlink.MAV_MISSION_ERROR
        if msg.seq == 0:
            return mavlink.MAV_MISSION_ACCEPTED     # home: accepted and ignored
        if msg.command not in SUPPORTED_MISSION_COMMANDS:
            return mavlink.MAV_MISSION_UNSUPPORTED
        for number, value in enumerate((msg.param1, msg.param2, msg.param3, msg.param4), start=1):
            if math.isnan(value) and not (number == 4 and msg.command in _NAN_PARAM4):  # AP_Mission::sanity_check_params
                return int(getattr(mavlink, f"MAV_MISSION_INVALID_PARAM{number}"))
        positional = msg.command < _NAV_LAST and msg.command not in (20, 93)
        if positional and msg.frame not in _GLOBAL_FRAMES:
            return mavlink.MAV_MISSION_UNSUPPORTED_FRAME
        if positional and not -90e7 <= _latlon_e7(msg)[0] <= 90e7:
            return mavlink.MAV_MISSION_INVALID_PARAM5_X
        if positional and not -180e7 <= _latlon_e7(msg)[1] <= 180e7:
            return mavlink.MAV_MISSION_INVALID_PARAM6_Y
        return mavlink.MAV_MISSION_ACCEPTED

    def _finish_upload(self, msg: Message) -> None:
        assert self._rx is not None
        self.mission = self._rx.items[1:]
        self._rx, self.upload_state = None, UploadState.IDLE
        self.current_seq = 1 if self.mission else 0
        self.mission_complete = False
        self._mission_ack(msg, mavlink.MAV_MISSION_ACCEPTED)
        self._send_mission_current()
        log.info("mock ASV %d: mission of %d items stored", self.sysid, len(self.mission))

    def _upload_tick(self) -> None:
        rx = self._rx
        if rx is None:
            return
        now = time.monotonic()
        if now - rx.last_receive > self.upload_timeout_s:
            self._rx, self.upload_state = None, UploadState.IDLE
            self._send(mavlink.MAVLink_mission_ack_message(rx.sysid, rx.compid,
                                                           mavlink.MAV_MISSION_OPERATION_CANCELLED, _MISSION))
            self._statustext("Mission upload timeout", mavlink.MAV_SEVERITY_WARNING)
        elif now - rx.last_request > self.request_resend_s:
            self._request_next()

    # ---------------------------------------------------------------- mission download / clear / current

    def _on_request_list(self, msg: Message) -> None:
        if self._rx is not None:
            self._mission_ack(msg, mavlink.MAV_MISSION_DENIED)
            return
        self._send(mavlink.MAVLink_mission_count_message(msg.get_srcSystem(), msg.get_srcComponent(),
                                                         len(self.mission) + 1, _MISSION))

    def _on_item_request(self, msg: Message) -> None:
        if self._rx is not None:
            self._mission_ack(msg, mavlink.MAV_MISSION_DENIED)
            return
        if not 0 <= msg.seq <= len(self.mission):
            self._send(mavlink.MAVLink_mission_count_message(msg.get_srcSystem(), msg.get_srcComponent(),
                                                             len(self.mission) + 1, _MISSION))
            self._mission_ack(msg, mavlink.MAV_MISSION_INVALID_SEQUENCE)
            return
        item = self._home_item() if msg.seq == 0 else self.mission[msg.seq - 1]
        if msg.get_type() == "MISSION_REQUEST":
            self._send(_as_legacy_item(item, msg, int(msg.seq == self.current_seq)))
            return
        self._send(mavlink.MAVLink_mission_item_int_message(
            msg.get_srcSystem(), msg.get_srcComponent(), msg.seq, _download_frame(item),
            item.command, int(msg.seq == self.current_seq), item.autocontinue, item.param1, item.param2,
            item.param3, item.param4, item.x, item.y, item.z, _MISSION))

    def _home_item(self) -> Message:
        return mavlink.MAVLink_mission_item_int_message(
            0, 0, 0, 0, MavCmd.NAV_WAYPOINT, 0, 1, 0, 0, 0, 0, round(self.home.lat_deg * 1e7),
            round(self.home.lon_deg * 1e7), self.home.alt_m, _MISSION)

    def _on_clear_all(self, msg: Message) -> None:
        if self._rx is not None and (self._rx.sysid, self._rx.compid) != (msg.get_srcSystem(), msg.get_srcComponent()):
            self._mission_ack(msg, mavlink.MAV_MISSION_DENIED)
            return
        self._rx, self.upload_state = None, UploadState.IDLE
        self.mission, self.current_seq, self.mission_complete = [], 0, False
        self._mission_ack(msg, mavlink.MAV_MISSION_ACCEPTED)

    def _set_current(self, seq: int) -> bool:
        if not 1 <= seq <= len(self.mission):
            self._statustext(f"Mission item {seq} does not exist", mavlink.MAV_SEVERITY_WARNING)
            return False
        self.current_seq, self.mission_complete, self._hold_until = seq, False, None
        self._send_mission_current()
        return True

    def _on_set_current_msg(self, msg: Message) -> None:
        self._set_current(msg.seq)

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

    # ---------------------------------------------------------------- telemetry

    async def _telemetry_loop(self) -> None:
        while True:
            await asyncio.sleep(1.0 / self.telemetry_hz)
            self._send_position()

    async def _slow_loop(self) -> None:
        while True:
            await asyncio.sleep(1.0)
            self._send_heartbeat()
            self._send_status()
            self._send_mission_current()
            self.ardupilot.send_system_time()

    def _boot_ms(self) -> int:
        return int((time.monotonic() - self._boot) * 1000) & 0xFFFFFFFF

    def _send_heartbeat(self) -> None:
        base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if self.armed:
            base |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        if self.mode in ("AUTO", "GUIDED", "RTL"):
            base |= mavlink.MAV_MODE_FLAG_GUIDED_ENABLED | mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED
        status = mavlink.MAV_STATE_ACTIVE           # ArduRover: ACTIVE even disarmed (armed: base_mode & 128)
        self._send(mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_SURFACE_BOAT, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA,
                                                     base, MODES[self.mode], status, 3))

    def _send_position(self) -> None:
        b, pos, t = self.boat, self.position, self._boot_ms()
        heading_cdeg = int(math.degrees(b.heading_rad) * 100) % 36000
        lat, lon = (0, 0) if self.faults.gps_lost else (round(pos.lat_deg * 1e7), round(pos.lon_deg * 1e7))
        self._send(mavlink.MAVLink_global_position_int_message(t, lat, lon, 0, 0, round(b.ground_n_mps * 100),
                                                               round(b.ground_e_mps * 100), 0, heading_cdeg))
        yaw = wrap_pi(b.heading_rad)
        self._send(mavlink.MAVLink_attitude_message(t, 0.0, 0.0, yaw, 0.0, 0.0, b.yaw_rate_rps))
        speed = math.hypot(b.ground_e_mps, b.ground_n_mps)
        throttle = int(100 * abs(b.surge_mps) / self.profile.max_speed_mps)
        self._send(mavlink.MAVLink_vfr_hud_message(abs(b.surge_mps), speed, heading_cdeg // 100, throttle, 0.0, 0.0))
        self._send(self._servo_output(t))

    def _servo_output(self, t_ms: int) -> Message:
        pwm = [self.servos.get(ch, 0) for ch in range(1, 17)]
        left, right = self._thruster_pwm()
        pwm[0], pwm[2] = left, right
        return mavlink.MAVLink_servo_output_raw_message(t_ms * 1000 & 0xFFFFFFFF, 0, *pwm)

    def _thruster_pwm(self) -> tuple[int, int]:
        if not self.armed:
            return 1500, 1500
        surge = self.boat.surge_mps / self.profile.max_speed_mps
        turn = self.boat.yaw_rate_rps * self.profile.turn_radius_m / self.profile.max_speed_mps
        return (int(1500 + 500 * max(-1, min(1, surge + turn))), int(1500 + 500 * max(-1, min(1, surge - turn))))

    def _send_status(self) -> None:
        pct = int(self._battery())
        volts = int((11.1 + 1.5 * pct / 100) * 1000)
        sensors = mavlink.MAV_SYS_STATUS_SENSOR_GPS | mavlink.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
        health = sensors & ~mavlink.MAV_SYS_STATUS_SENSOR_GPS if self.faults.gps_lost else sensors
        self._send(mavlink.MAVLink_sys_status_message(sensors, sensors, health, 100, volts, 500, pct,
                                                      0, 0, 0, 0, 0, 0))
        self._send(mavlink.MAVLink_battery_status_message(0, 0, 0, 2500, [volts] + [65535] * 9, 500, -1, -1, pct))
        pos = self.position
        fix, sats = (1, 0) if self.faults.gps_lost else (3, 12)
        self._send(mavlink.MAVLink_gps_raw_int_message(self._boot_ms() * 1000, fix, round(pos.lat_deg * 1e7),
                                                       round(pos.lon_deg * 1e7), 0, 90, 150, 0, 0, sats))

    def _send_mission_current(self) -> None:
        state = (mavlink.MISSION_STATE_NO_MISSION if not self.mission else
                 mavlink.MISSION_STATE_COMPLETE if self.mission_complete else
                 mavlink.MISSION_STATE_ACTIVE if self.mode == "AUTO" else mavlink.MISSION_STATE_NOT_STARTED)
        total = len(self.mission)           # home excluded; ArduRover 4.5.7 says 0 (not UINT16_MAX) for none
        self._send(mavlink.MAVLink_mission_current_message(self.current_seq, total, state))

    def _send_home(self) -> None:
        self._send(mavlink.MAVLink_home_position_message(
            round(self.home.lat_deg * 1e7), round(self.home.lon_deg * 1e7), round(self.home.alt_m * 1000),
            0.0, 0.0, 0.0, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0))


# --------------------------------------------------------------------------- helpers


def _latlon_e7(msg: Message) -> tuple[float, float]:
    if msg.get_type() == "MISSION_ITEM":
        return msg.x * 1e7, msg.y * 1e7
    return float(msg.x), float(msg.y)


def _as_item_int(msg: Message) -> Message:
    """Store every item as MISSION_ITEM_INT (a legacy MISSION_ITEM is converted)."""
    if msg.get_type() == "MISSION_ITEM_INT":
        return msg
    global_frame = msg.frame in _GLOBAL_FRAMES
    x = round(msg.x * 1e7) if global_frame else round(msg.x)
    y = round(msg.y * 1e7) if global_frame else round(msg.y)
    return mavlink.MAVLink_mission_item_int_message(msg.target_system, msg.target_component, msg.seq, msg.frame,
                                                    msg.command, 0, msg.autocontinue, msg.param1, msg.param2,
                                                    msg.param3, msg.param4, x, y, msg.z, _MISSION)


def _as_legacy_item(item: Message, request: Message, current: int) -> Message:
    """ArduPilot answers a legacy MISSION_REQUEST with a legacy MISSION_ITEM (float degrees)."""
    scale = 1e-7 if item.frame in _GLOBAL_FRAMES else 1.0
    return mavlink.MAVLink_mission_item_message(
        request.get_srcSystem(), request.get_srcComponent(), item.seq, _download_frame(item),
        item.command, current, item.autocontinue, item.param1, item.param2, item.param3, item.param4,
        item.x * scale, item.y * scale, item.z, _MISSION)


def _download_frame(item: Message) -> int:
    """ArduPilot's frame numbers on download: non-INT, and 0 for a DO item (it stores no frame for those)."""
    return 0 if item.command >= _NAV_LAST else _DOWNLOAD_FRAME.get(item.frame, item.frame)


def _result(ok: bool, failure: int) -> int:
    return mavlink.MAV_RESULT_ACCEPTED if ok else failure
