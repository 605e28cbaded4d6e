"""COMMAND_LONG / COMMAND_INT of the mock PX4, answered as PX4 v1.16 SITL answers them (measured: docs/vehicles.md).

Every command gets one COMMAND_ACK; the STATUSTEXT with the reason of a refusal goes out *after* the
ACK, as PX4 sends it. What PX4 v1.16 does, and so the mock:

* ARM_DISARM (400): accepted; refused with PX4's reason (mission mode without a valid mission:
  "Arming denied: Resolve system health failures first"); force with param2 = 21196.
* NAV_TAKEOFF (22): accepted even disarmed (the mode becomes Takeoff; arming then takes off).
* DO_SET_MODE (176): every mode on the ground, disarmed (PX4 checks the mode when arming); armed,
  Mission without a valid mission is "currently not available" (TEMPORARILY_REJECTED).
* MISSION_START (300): DENIED "Mission start denied! No valid mission"; with a mission and
  disarmed on the ground it arms ("Armed by mission start") and flies it.
* RTL (20), LAND (21), DO_SET_ACTUATOR (187, the sprayer), DO_CHANGE_SPEED (178),
  DO_REPOSITION (192), SET_MESSAGE_INTERVAL (511), REQUEST_MESSAGE (512),
  REQUEST_AUTOPILOT_CAPABILITIES (520).
* Anything else is UNSUPPORTED - DO_SET_SERVO (183) and DO_SET_MISSION_CURRENT (224) among them,
  as in PX4 v1.16 - so a client never stalls.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from groundstation.sim.px4_flight import Px4Mode, Target
from groundstation.sim.px4_vehicle import Px4Vehicle
from groundstation.sim.transport import DIALECT as mav

FORCE_MAGIC = 21196


@dataclass(frozen=True)
class CommandArgs:
    """COMMAND_LONG and COMMAND_INT seen the same way: seven params (x/y as degrees for INT)."""

    p: tuple[float, float, float, float, float, float, float]
    is_int: bool

    @classmethod
    def of(cls, msg: Any) -> CommandArgs:
        if msg.get_type() == "COMMAND_INT":
            return cls((msg.param1, msg.param2, msg.param3, msg.param4, float(msg.x), float(msg.y), msg.z), True)
        return cls((msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7), False)

    def lat_lon(self) -> tuple[float, float]:
        scale = 1e-7 if self.is_int else 1.0
        return self.p[4] * scale, self.p[5] * scale


def as_int(value: float, default: int = 0) -> int:
    """A float command parameter as an int; NaN (unused) gives ``default``."""
    return int(value) if math.isfinite(value) else default


class Px4Commands:
    """The command handlers of one mock PX4."""

    def __init__(self, vehicle: Px4Vehicle) -> None:
        self.v = vehicle

    def handle(self, msg: Any) -> None:
        v = self.v
        cmd = msg.command
        v.commands_received.append(cmd)
        if cmd in v.faults.ignore_commands:
            return
        args = CommandArgs.of(msg)
        v.hold_texts()
        try:
            result = v.faults.command_results.get(cmd)
            if result is None:
                handler = self._COMMANDS.get(cmd)
                result = handler(self, args) if handler else mav.MAV_RESULT_UNSUPPORTED
            v.endpoint.send(v.endpoint.mav.command_ack_encode(
                cmd, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent()))
        finally:
            v.release_texts()
        self._after(cmd, args, result)

    def _after(self, cmd: int, args: CommandArgs, result: int) -> None:
        """Messages a command asks for go out after its ACK, as PX4 does."""
        if result != mav.MAV_RESULT_ACCEPTED:
            return
        if cmd == mav.MAV_CMD_REQUEST_MESSAGE:
            self.v.telemetry.send(as_int(args.p[0]))
        elif cmd == mav.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            self.v.telemetry.send(mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION)

    # ------------------------------------------------------------------ handlers
    def _arm_disarm(self, args: CommandArgs) -> int:
        force = as_int(args.p[1]) == FORCE_MAGIC
        return self.v.arm(force) if args.p[0] >= 0.5 else self.v.disarm(force)

    def _takeoff(self, args: CommandArgs) -> int:
        if math.isfinite(args.p[6]):  # PX4: NAV_TAKEOFF param7 is AMSL; NaN = MIS_TAKEOFF_ALT
            self.v.takeoff_alt_m = args.p[6] - self.v.home_amsl_m
        return self.v.request_mode(Px4Mode.AUTO_TAKEOFF)

    def _set_mode(self, args: CommandArgs) -> int:
        if not as_int(args.p[0]) & mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return mav.MAV_RESULT_UNSUPPORTED
        mode = Px4Mode.from_main_sub(as_int(args.p[1]), as_int(args.p[2]))
        if mode is None:
            return mav.MAV_RESULT_UNSUPPORTED
        return self.v.request_mode(mode)

    def _mission_start(self, args: CommandArgs) -> int:
        v = self.v
        if not v.mission_valid():
            v.statustext(mav.MAV_SEVERITY_WARNING, "Mission start denied! No valid mission")
            return mav.MAV_RESULT_DENIED
        first = as_int(args.p[0]) if math.isfinite(args.p[0]) else 0
        if 0 < first < len(v.mission.mission):
            v.mission.set_current(first)
        if not v.armed:
            result = v.arm(announce="Armed by mission start")
            if result != mav.MAV_RESULT_ACCEPTED:
                return result
        return v.request_mode(Px4Mode.AUTO_MISSION)

    def _rtl(self, args: CommandArgs) -> int:
        return self.v.request_mode(Px4Mode.AUTO_RTL)

    def _land(self, args: CommandArgs) -> int:
        return self.v.request_mode(Px4Mode.AUTO_LAND)

    def _set_actuator(self, args: CommandArgs) -> int:
        self.v.apply_actuators(args.p)
        return mav.MAV_RESULT_ACCEPTED

    def _change_speed(self, args: CommandArgs) -> int:
        v = self.v
        if args.p[1] > 0:
            v.speed_mps = min(args.p[1], v.config.profile.max_speed_mps)
        return mav.MAV_RESULT_ACCEPTED

    def _reposition(self, args: CommandArgs) -> int:
        v = self.v
        if not v.armed or v.landed:
            return mav.MAV_RESULT_TEMPORARILY_REJECTED
        lat, lon = args.lat_lon()
        s = v.model.state
        east, north = v.to_enu(lat, lon) if math.isfinite(lat) else (s.east, s.north)
        up = args.p[6] - v.home_amsl_m if math.isfinite(args.p[6]) else s.up
        v.set_mode(Px4Mode.AUTO_LOITER)
        v.hold = Target(east, north, up, v.speed_mps)
        return mav.MAV_RESULT_ACCEPTED

    def _set_message_interval(self, args: CommandArgs) -> int:
        msg_id = as_int(args.p[0])
        if not self.v.telemetry.knows(msg_id) or not math.isfinite(args.p[1]):
            return mav.MAV_RESULT_UNSUPPORTED
        self.v.telemetry.set_interval(msg_id, args.p[1])
        return mav.MAV_RESULT_ACCEPTED

    def _request_message(self, args: CommandArgs) -> int:
        return mav.MAV_RESULT_ACCEPTED if self.v.telemetry.knows(as_int(args.p[0])) else mav.MAV_RESULT_UNSUPPORTED

    def _accept(self, args: CommandArgs) -> int:
        return mav.MAV_RESULT_ACCEPTED

    _COMMANDS: dict[int, Callable[[Px4Commands, CommandArgs], int]] = {
        mav.MAV_CMD_COMPONENT_ARM_DISARM: _arm_disarm,
        mav.MAV_CMD_NAV_TAKEOFF: _takeoff,
        mav.MAV_CMD_DO_SET_MODE: _set_mode,
        mav.MAV_CMD_MISSION_START: _mission_start,
        mav.MAV_CMD_NAV_RETURN_TO_LAUNCH: _rtl,
        mav.MAV_CMD_NAV_LAND: _land,
        mav.MAV_CMD_DO_SET_ACTUATOR: _set_actuator,
        mav.MAV_CMD_DO_CHANGE_SPEED: _change_speed,
        mav.MAV_CMD_DO_REPOSITION: _reposition,
        mav.MAV_CMD_SET_MESSAGE_INTERVAL: _set_message_interval,
        mav.MAV_CMD_REQUEST_MESSAGE: _request_message,
        mav.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: _accept,
    }
