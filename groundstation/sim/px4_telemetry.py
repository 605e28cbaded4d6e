"""What the mock PX4 streams: the telemetry messages, their rates, and on-request messages.

Rates are PX4 v1.16's on its API link (MAVLink mode ``onboard``, what MAVSDK uses), in *simulated*
seconds, as PX4 SITL runs them in lockstep: measured on real PX4 SITL at ``--speed 4`` (see
docs/vehicles.md) - ATTITUDE 100 Hz, ATTITUDE_QUATERNION / GLOBAL_POSITION_INT / HIGHRES_IMU 50 Hz,
LOCAL_POSITION_NED / ODOMETRY 30 Hz, VFR_HUD / ALTITUDE 10 Hz, GPS_RAW_INT 8 Hz, SYS_STATUS /
EXTENDED_SYS_STATE 5 Hz, MISSION_CURRENT 1 Hz, BATTERY_STATUS / HOME_POSITION 0.5 Hz. At clock
speed 4 that is about 1,400 messages per wall second, as dense as PX4's ~1,500. Each stream is capped
at ``max_stream_hz`` wall messages per second (:class:`~groundstation.sim.px4_config.Px4Config`), so a mock
run at speed 20 or 50 does not spend its CPU on telemetry. A client changes a rate with
``MAV_CMD_SET_MESSAGE_INTERVAL`` (511, simulated microseconds, as PX4 in lockstep) and asks one
message with ``MAV_CMD_REQUEST_MESSAGE`` (512). Positions come from the vehicle's flight model in the
world's ENU frame; times (``time_boot_ms``, ``time_usec``) are simulated time, so they match the
camera stream's poses.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

from groundstation.sim.px4_vehicle import Px4Vehicle
from groundstation.sim.transport import DIALECT as mav

PX4_VERSION = (1, 16, 0)
CAPABILITIES = (mav.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT | mav.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
                | mav.MAV_PROTOCOL_CAPABILITY_MISSION_INT | mav.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
                | mav.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
                | mav.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
                | mav.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
                | mav.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
                | mav.MAV_PROTOCOL_CAPABILITY_MAVLINK2 | mav.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE
                | mav.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY)
SENSORS = (mav.MAV_SYS_STATUS_SENSOR_3D_GYRO | mav.MAV_SYS_STATUS_SENSOR_3D_ACCEL
           | mav.MAV_SYS_STATUS_SENSOR_3D_MAG | mav.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
           | mav.MAV_SYS_STATUS_SENSOR_GPS | mav.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
           | mav.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION | mav.MAV_SYS_STATUS_SENSOR_YAW_POSITION
           | mav.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL | mav.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
           | mav.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS | mav.MAV_SYS_STATUS_AHRS
           | mav.MAV_SYS_STATUS_SENSOR_BATTERY | mav.MAV_SYS_STATUS_PREARM_CHECK)
CELLS = 6                  # STORK I: 6S LiPo
CAPACITY_MAH = 16000.0

#: PX4 v1.16's default streams on its API link, simulated seconds between messages; <= 0 = off.
DEFAULT_INTERVALS_S = {
    mav.MAVLINK_MSG_ID_ATTITUDE: 0.01, mav.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: 0.02,
    mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 0.02, mav.MAVLINK_MSG_ID_HIGHRES_IMU: 0.02,
    mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 1 / 30, mav.MAVLINK_MSG_ID_ODOMETRY: 1 / 30,
    mav.MAVLINK_MSG_ID_VFR_HUD: 0.1, mav.MAVLINK_MSG_ID_ALTITUDE: 0.1, mav.MAVLINK_MSG_ID_GPS_RAW_INT: 0.125,
    mav.MAVLINK_MSG_ID_SYS_STATUS: 0.2, mav.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 0.2,
    mav.MAVLINK_MSG_ID_MISSION_CURRENT: 1.0, mav.MAVLINK_MSG_ID_MISSION_ITEM_REACHED: 1.0,
    mav.MAVLINK_MSG_ID_BATTERY_STATUS: 2.0, mav.MAVLINK_MSG_ID_HOME_POSITION: 2.0,
}
#: Each stream's wall-clock cap (messages per wall second), unless the vehicle's config says otherwise.
MAX_STREAM_HZ = 200.0
#: A stream late by more than this starts afresh; a late one sends at most BURST messages per loop.
CATCH_UP_S = 0.25
BURST = 4


def euler_to_quaternion(roll: float, pitch: float, yaw: float) -> tuple[float, float, float, float]:
    """(w, x, y, z) of a ZYX (yaw, pitch, roll) rotation, as MAVLink's ATTITUDE_QUATERNION wants."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy)


class Px4Telemetry:
    """The telemetry streams of one mock PX4."""

    def __init__(self, vehicle: Px4Vehicle, max_stream_hz: float = MAX_STREAM_HZ) -> None:
        self.v = vehicle
        self.max_stream_hz = max_stream_hz
        self.intervals: dict[int, float] = dict(DEFAULT_INTERVALS_S)
        self._asked: set[int] = set()  # streams whose rate a client set: not capped
        self._next_due: dict[int, float] = {}
        self._builders: dict[int, Callable[[], Any]] = {
            mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: self._global_position_int,
            mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED: self._local_position_ned,
            mav.MAVLINK_MSG_ID_ATTITUDE: self._attitude,
            mav.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: self._attitude_quaternion,
            mav.MAVLINK_MSG_ID_SYS_STATUS: self._sys_status,
            mav.MAVLINK_MSG_ID_BATTERY_STATUS: self._battery_status,
            mav.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: self._extended_sys_state,
            mav.MAVLINK_MSG_ID_GPS_RAW_INT: self._gps_raw_int,
            mav.MAVLINK_MSG_ID_VFR_HUD: self._vfr_hud,
            mav.MAVLINK_MSG_ID_MISSION_CURRENT: self._mission_current,
            mav.MAVLINK_MSG_ID_HOME_POSITION: self._home_position,
            mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION: self._autopilot_version,
            mav.MAVLINK_MSG_ID_HIGHRES_IMU: self._highres_imu,
            mav.MAVLINK_MSG_ID_ODOMETRY: self._odometry,
            mav.MAVLINK_MSG_ID_ALTITUDE: self._altitude,
            mav.MAVLINK_MSG_ID_MISSION_ITEM_REACHED: self._mission_item_reached,
        }

    # -- scheduling -----------------------------------------------------------------------
    def knows(self, msg_id: int) -> bool:
        return msg_id in self._builders

    def set_interval(self, msg_id: int, interval_us: float) -> None:
        """SET_MESSAGE_INTERVAL semantics: 0 = default rate, < 0 = off, else simulated microseconds."""
        if interval_us == 0:
            self.intervals[msg_id] = DEFAULT_INTERVALS_S.get(msg_id, 0.0)
            self._asked.discard(msg_id)
        else:
            self.intervals[msg_id] = -1.0 if interval_us < 0 else max(interval_us / 1e6, 0.001)
            self._asked.add(msg_id)
        self._next_due.pop(msg_id, None)

    def next_due(self) -> float:
        """The wall time (``time.monotonic``) the next message is due."""
        return min(self._next_due.values(), default=math.inf)

    def wall_interval_s(self, msg_id: int) -> float:
        """Wall seconds between two messages of a stream: its simulated interval at the clock's speed, a
        default stream capped at ``max_stream_hz`` (a rate a client asked for is kept, up to 1 kHz)."""
        interval = self.intervals.get(msg_id, 0.0)
        if interval <= 0:
            return -1.0
        cap_hz = 1000.0 if msg_id in self._asked else self.max_stream_hz
        return max(interval / self.v.world.clock.speed, 1.0 / cap_hz)

    def send_due(self, now: float) -> None:
        """Send every stream message due at wall time ``now``."""
        for msg_id in self.intervals:
            interval = self.wall_interval_s(msg_id)
            if interval <= 0:
                continue
            due = self._next_due.get(msg_id, 0.0)
            if now < due:
                continue
            if now - due > CATCH_UP_S:  # far behind (a busy machine): start afresh
                due = now
            for _ in range(BURST):  # a late loop catches up with a few messages at once, as a busy PX4 does
                self.send(msg_id)
                due += interval
                if due > now:
                    break
            self._next_due[msg_id] = max(due, now - CATCH_UP_S)

    def send(self, msg_id: int) -> None:
        """Send one message of this id now (nothing when there is none to send, e.g. no GPS)."""
        msg = self._builders[msg_id]()
        if msg is not None:
            self.v.endpoint.send(msg)

    # -- messages -------------------------------------------------------------------------
    @property
    def _mav(self) -> Any:
        return self.v.endpoint.mav

    def _time_boot_ms(self) -> int:
        return int(self.v.world.clock.now() * 1000) & 0xFFFFFFFF

    def _yaw_rad(self) -> float:
        return math.radians((self.v.model.state.heading_deg + 180.0) % 360.0 - 180.0)

    def _global_position_int(self) -> Any:
        if self.v.faults.gps_lost:
            return None  # PX4 publishes no global position without a valid estimate
        s, p = self.v.model.state, self.v.position_wgs84()
        return self._mav.global_position_int_encode(
            self._time_boot_ms(), int(round(p.lat_deg * 1e7)), int(round(p.lon_deg * 1e7)),
            int((self.v.home_amsl_m + s.up) * 1000), int(s.up * 1000), int(s.vn * 100), int(s.ve * 100),
            int(-s.vu * 100), int(s.heading_deg * 100) % 36000)

    def _local_position_ned(self) -> Any:
        s = self.v.model.state
        he, hn = self.v.home_enu
        return self._mav.local_position_ned_encode(
            self._time_boot_ms(), s.north - hn, s.east - he, -s.up, s.vn, s.ve, -s.vu)

    def _attitude(self) -> Any:
        s = self.v.model.state
        return self._mav.attitude_encode(self._time_boot_ms(), s.roll_rad, s.pitch_rad, self._yaw_rad(),
                                         0.0, 0.0, 0.0)

    def _attitude_quaternion(self) -> Any:
        s = self.v.model.state
        q = euler_to_quaternion(s.roll_rad, s.pitch_rad, self._yaw_rad())
        return self._mav.attitude_quaternion_encode(self._time_boot_ms(), *q, 0.0, 0.0, 0.0, [0.0, 0.0, 0.0, 0.0])

    def _voltage_v(self) -> float:
        return CELLS * (3.5 + 0.7 * self.v.battery_pct / 100.0)

    def _current_a(self) -> float:
        return 0.5 if self.v.landed else 35.0 * self.v.model.power_factor(self.v.world.wind)

    def _sys_status(self) -> Any:
        health = SENSORS
        if self.v.faults.gps_lost:
            health &= ~mav.MAV_SYS_STATUS_SENSOR_GPS
        if self.v.arm_refusal() is not None and not self.v.armed:
            health &= ~mav.MAV_SYS_STATUS_PREARM_CHECK
        return self._mav.sys_status_encode(
            SENSORS, SENSORS, health, 250, int(self._voltage_v() * 1000), int(self._current_a() * 100),
            int(self.v.battery_pct), 0, 0, 0, 0, 0, 0, 0, 0, 0)

    def _battery_status(self) -> Any:
        pct = self.v.battery_pct
        cell_mv = int(self._voltage_v() / CELLS * 1000)
        voltages = [cell_mv] * CELLS + [65535] * (10 - CELLS)
        remaining_s = int(self.v.config.profile.endurance_s * pct / 100.0)
        return self._mav.battery_status_encode(
            0, mav.MAV_BATTERY_FUNCTION_ALL, mav.MAV_BATTERY_TYPE_LIPO, 32767, voltages,
            int(self._current_a() * 100), int(CAPACITY_MAH * (1 - pct / 100.0)), -1,
            int(pct), remaining_s, self._charge_state(), [0, 0, 0, 0], 0, 0)

    def _charge_state(self) -> int:
        if self.v.battery_pct <= self.v.config.critical_battery_land_pct:
            return mav.MAV_BATTERY_CHARGE_STATE_CRITICAL
        if self.v.battery_pct <= self.v.config.low_battery_rtl_pct:
            return mav.MAV_BATTERY_CHARGE_STATE_LOW
        return mav.MAV_BATTERY_CHARGE_STATE_OK

    def _extended_sys_state(self) -> Any:
        return self._mav.extended_sys_state_encode(mav.MAV_VTOL_STATE_UNDEFINED, self.v.landed_state())

    def _gps_raw_int(self) -> Any:
        s, p = self.v.model.state, self.v.position_wgs84()
        fix, sats = (0, 0) if self.v.faults.gps_lost else (3, 12)
        return self._mav.gps_raw_int_encode(
            int(self.v.world.clock.now() * 1e6), fix, int(round(p.lat_deg * 1e7)), int(round(p.lon_deg * 1e7)),
            int((self.v.home_amsl_m + s.up) * 1000), 80, 120, int(s.ground_speed * 100),
            int(s.heading_deg * 100) % 36000, sats, 0, 500, 800, 200, 0, 0)

    def _vfr_hud(self) -> Any:
        s = self.v.model.state
        throttle = 0 if self.v.landed else 55
        return self._mav.vfr_hud_encode(self.v.model.airspeed(self.v.world.wind), s.ground_speed,
                                        int(s.heading_deg) % 360, throttle, self.v.home_amsl_m + s.up, s.vu)

    def _mission_current(self) -> Any:
        """As PX4 v1.16 sends it: seq and total (0 without a mission); mission_state and mission_mode 0."""
        return self._mav.mission_current_encode(self.v.mission.current_seq, len(self.v.mission.mission), 0, 0)

    def _mission_item_reached(self) -> Any:
        """PX4 repeats the last reached item while it flies (a DO item's seq when DO items followed the waypoint)."""
        seq = self.v.run.last_reached
        if seq is None or not self.v.armed:
            return None
        return self._mav.mission_item_reached_encode(seq)

    def _highres_imu(self) -> Any:
        s = self.v.model.state
        return self._mav.highres_imu_encode(
            int(self.v.world.clock.now() * 1e6), s.pitch_rad * 9.81, -s.roll_rad * 9.81, -9.81, 0.0, 0.0, 0.0,
            0.2, 0.0, 0.4, 1013.25 - (self.v.home_amsl_m + s.up) / 8.3, 0.0, self.v.home_amsl_m + s.up, 25.0,
            0x1FFF, 0)

    def _odometry(self) -> Any:
        s = self.v.model.state
        he, hn = self.v.home_enu
        q = euler_to_quaternion(s.roll_rad, s.pitch_rad, self._yaw_rad())
        return self._mav.odometry_encode(
            int(self.v.world.clock.now() * 1e6), mav.MAV_FRAME_LOCAL_NED, mav.MAV_FRAME_BODY_FRD,
            s.north - hn, s.east - he, -s.up, list(q), s.vn, s.ve, -s.vu, 0.0, 0.0, 0.0,
            [math.nan] * 21, [math.nan] * 21, 0, mav.MAV_ESTIMATOR_TYPE_NAIVE, 0)

    def _altitude(self) -> Any:
        s = self.v.model.state
        amsl = self.v.home_amsl_m + s.up
        return self._mav.altitude_encode(int(self.v.world.clock.now() * 1e6), amsl, amsl, -s.up, s.up, s.up,
                                         math.nan)

    def _home_position(self) -> Any:
        h = self.v.config.home
        return self._mav.home_position_encode(
            int(round(h.lat_deg * 1e7)), int(round(h.lon_deg * 1e7)), int(h.alt_m * 1000), 0.0, 0.0, 0.0,
            [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, int(self.v.world.clock.now() * 1e6))

    def _autopilot_version(self) -> Any:
        major, minor, patch = PX4_VERSION
        sw = (major << 24) | (minor << 16) | (patch << 8) | mav.FIRMWARE_VERSION_TYPE_OFFICIAL
        uid = 0x4D4F434B00000000 | self.v.config.system_id  # "MOCK"
        return self._mav.autopilot_version_encode(
            CAPABILITIES, sw, sw, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0x26AC, 0x0011, uid, [0] * 18)
