"""The mock ASV's telemetry, as ArduRover sends it: HEARTBEAT (status ACTIVE even disarmed), position,
attitude, VFR_HUD, SERVO_OUTPUT_RAW at ``telemetry_hz``; SYS_STATUS, BATTERY_STATUS, GPS_RAW_INT,
MISSION_CURRENT (``total`` = items after home, 0 when none) and SYSTEM_TIME at 1 Hz.

Mixed into :class:`groundstation.sim.asv.MockASV` (it reads the boat's state and sends through it).
"""

from __future__ import annotations

import asyncio
import math
import time
from typing import Any

from groundstation.sim.asv_motion import wrap_pi
from groundstation.sim.transport import DIALECT as mavlink

Message = Any
#: ArduPilot Rover custom_mode numbers.
MODES = {"MANUAL": 0, "ACRO": 1, "STEERING": 3, "HOLD": 4, "LOITER": 5, "AUTO": 10, "RTL": 11,
         "SMART_RTL": 12, "GUIDED": 15, "INITIALISING": 16}
MODE_NAMES = {v: k for k, v in MODES.items()}


class TelemetrySender:
    """Telemetry loops and senders of the mock boat (see the module)."""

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
