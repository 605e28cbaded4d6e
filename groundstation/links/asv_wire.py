"""MAVLink wire helpers of the ASV link: Rover modes, result names, mission items and the pre-upload checks.

Pure functions of pymavlink messages and :mod:`groundstation.model` values; no I/O. ArduPilot's
quirks are written here once: it answers downloads with the non-INT frame numbers, and a DO item
uploaded in frame 2 (MISSION) downloads in frame 0 (GLOBAL) - the frame of a DO item carries no
meaning, so :func:`same_item` ignores it.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable
from typing import Any

from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from groundstation.errors import CommandDenied, GeometryError, LinkError, SpacingError
from groundstation.geo import geodesic_distance_m
from groundstation.model import GeoPoint, MavCmd, MavFrame, Mission, MissionItem

Message = Any  # a pymavlink MAVLink_message
Address = tuple[str, int]

#: ArduPilot Rover custom_mode numbers (pymavlink's table), by name.
ROVER_MODES: dict[str, int] = {name: num for num, name in mavutil.mode_mapping_rover.items()}
MODE_NAMES: dict[int, str] = dict(mavutil.mode_mapping_rover)

MISSION_TYPE = mavlink.MAV_MISSION_TYPE_MISSION
REQUESTS = frozenset({"MISSION_REQUEST", "MISSION_REQUEST_INT"})
NAV_LAST = 95  # MAV_CMD_NAV_LAST: commands below it are navigation commands
GLOBAL_FRAMES = {int(MavFrame.GLOBAL), int(MavFrame.GLOBAL_RELATIVE_ALT), int(MavFrame.GLOBAL_INT),
                  int(MavFrame.GLOBAL_RELATIVE_ALT_INT), 10, 11}  # 10/11: terrain-alt frames
# ArduPilot answers downloads with the non-INT frame numbers; they mean the same here.
_FRAME_CLASS = {int(MavFrame.GLOBAL_INT): int(MavFrame.GLOBAL),
                int(MavFrame.GLOBAL_RELATIVE_ALT_INT): int(MavFrame.GLOBAL_RELATIVE_ALT), 11: 10}

_MISSION_ADVICE = {
    "NO_SPACE": "the vehicle cannot store that many items: split the mission or raise its mission storage",
    "DENIED": "the vehicle refuses uploads now (another transfer in progress, or armed and busy): "
              "wait, or hold the vehicle, and retry",
    "OPERATION_CANCELLED": "the vehicle cancelled the transfer (it waited too long for an item): retry",
    "UNSUPPORTED": "the vehicle does not support one of the items: check commands and frames",
    "UNSUPPORTED_FRAME": "an item uses a frame the vehicle does not support: use GLOBAL(_RELATIVE_ALT)_INT",
    "INVALID_SEQUENCE": "the items arrived out of order: retry",
}
_COMMAND_ADVICE = {
    "DENIED": "the vehicle refuses it in its present state: check its pre-arm checks, mode and GPS",
    "TEMPORARILY_REJECTED": "the vehicle is busy: retry in a moment",
    "UNSUPPORTED": "the vehicle does not know this command",
    "FAILED": "the vehicle tried and failed: check its status messages",
}


def mission_result_name(code: int) -> str:
    """``MAV_MISSION_RESULT`` number -> short name, e.g. 4 -> ``NO_SPACE``."""
    entry = mavlink.enums["MAV_MISSION_RESULT"].get(code)
    return entry.name.removeprefix("MAV_MISSION_") if entry else f"RESULT_{code}"


def command_result_name(code: int) -> str:
    """``MAV_RESULT`` number -> short name, e.g. 2 -> ``DENIED``."""
    entry = mavlink.enums["MAV_RESULT"].get(code)
    return entry.name.removeprefix("MAV_RESULT_") if entry else f"RESULT_{code}"



# --------------------------------------------------------------------------- wire helpers


def _positional(item: MissionItem) -> bool:
    return (item.command < NAV_LAST and item.command != MavCmd.NAV_RETURN_TO_LAUNCH
            and item.frame in GLOBAL_FRAMES and math.isfinite(item.param5) and math.isfinite(item.param6))


def _int_param(value: float) -> int:
    return int(round(value)) if math.isfinite(value) else 0


#: Commands whose param4 (yaw) may be NaN: ArduPilot's AP_Mission::sanity_check_params refuses NaN in
#: params 1-4 of every other item (MISSION_ACK INVALID_PARAMn), e.g. a DO_SET_SERVO with param3 NaN.
NAN_PARAM4_COMMANDS = frozenset({int(MavCmd.NAV_WAYPOINT), int(MavCmd.NAV_LAND), int(MavCmd.NAV_TAKEOFF), 84, 85})


def wire_params(item: MissionItem) -> tuple[float, float, float, float, float]:
    """param1-4 and z as ArduPilot takes them: NaN ("unset") becomes 0 except where it is allowed."""
    p4 = item.param4 if item.command in NAN_PARAM4_COMMANDS else _finite(item.param4)
    return _finite(item.param1), _finite(item.param2), _finite(item.param3), p4, _finite(item.param7)


def _finite(value: float) -> float:
    return value if math.isfinite(value) else 0.0


def item_to_wire(item: MissionItem, seq: int, target: tuple[int, int]) -> Message:
    """A :class:`MissionItem` as a ``MISSION_ITEM_INT`` (lat/lon as degE7 in global frames, NaN params as 0)."""
    x, y = _wire_xy(item)
    p1, p2, p3, p4, z = wire_params(item)
    return mavlink.MAVLink_mission_item_int_message(
        target[0], target[1], seq, item.frame, item.command, 0, int(item.autocontinue), p1, p2, p3, p4, x, y, z,
        MISSION_TYPE)


def item_from_wire(msg: Message) -> MissionItem:
    """A ``MISSION_ITEM_INT`` (or legacy ``MISSION_ITEM``) as a :class:`MissionItem`."""
    x, y = float(msg.x), float(msg.y)
    if msg.get_type() == "MISSION_ITEM_INT" and msg.frame in GLOBAL_FRAMES:
        x, y = msg.x / 1e7, msg.y / 1e7
    return MissionItem(command=msg.command, frame=msg.frame, param1=msg.param1, param2=msg.param2,
                       param3=msg.param3, param4=msg.param4, param5=x, param6=y, param7=msg.z,
                       autocontinue=bool(msg.autocontinue))


def home_item(home: GeoPoint) -> MissionItem:
    """Seq 0 as ArduPilot writes it: a NAV_WAYPOINT at home."""
    return MissionItem(int(MavCmd.NAV_WAYPOINT), int(MavFrame.GLOBAL_INT), 0.0, 0.0, 0.0, 0.0,
                       home.lat_deg, home.lon_deg, home.alt_m)


def _f32(value: float) -> float:
    return float(struct.unpack("<f", struct.pack("<f", value))[0]) if math.isfinite(value) else value


def _same_param(a: float, b: float) -> bool:
    """Equal after a float32 round trip; NaN and 0 both mean 'unset' (ArduPilot returns 0)."""
    a0 = 0.0 if math.isnan(a) else _f32(a)
    b0 = 0.0 if math.isnan(b) else _f32(b)
    return a0 == b0 or math.isclose(a0, b0, rel_tol=1e-6, abs_tol=1e-6)


def _wire_xy(item: MissionItem) -> tuple[int, int]:
    """x, y as they go on the wire in MISSION_ITEM_INT (degE7 in global frames)."""
    scale = 1e7 if item.frame in GLOBAL_FRAMES else 1.0
    return _int_param(item.param5 * scale), _int_param(item.param6 * scale)


def same_item(a: MissionItem, b: MissionItem) -> bool:
    """Whether two items mean the same on the vehicle (wire precision, frame aliases).

    A DO / CONDITION item's frame means nothing (ArduPilot 4.5.7 stores none and downloads a DO_SET_SERVO
    sent in frame 2 as frame 0), so for those only the parameters are compared.
    """
    if a.command != b.command:
        return False
    (ax, ay), (bx, by) = _wire_xy(a), _wire_xy(b)
    if a.command >= NAV_LAST:
        if (ax, ay) != (bx, by):
            return False
    elif _FRAME_CLASS.get(a.frame, a.frame) != _FRAME_CLASS.get(b.frame, b.frame):
        return False
    elif abs(ax - bx) > (1 if a.frame in GLOBAL_FRAMES else 0) or abs(ay - by) > (1 if a.frame in GLOBAL_FRAMES else 0):
        return False
    pa, pb = a.params(), b.params()
    return all(_same_param(pa[i], pb[i]) for i in (0, 1, 2, 3, 6)) and a.autocontinue == b.autocontinue


def first_difference(sent: tuple[MissionItem, ...], held: tuple[MissionItem, ...]) -> int | None:
    """Index (0-based, home excluded) of the first differing item, or None when equal."""
    for i, (a, b) in enumerate(zip(sent, held)):
        if not same_item(a, b):
            return i
    return None if len(sent) == len(held) else min(len(sent), len(held))


def short_legs(items: tuple[MissionItem, ...], min_spacing_m: float) -> list[tuple[int, int, float]]:
    """Legs between consecutive positional items shorter than ``min_spacing_m``.

    Returns (from, to, metres) with 1-based item numbers as the vehicle sees them (0 = home).
    """
    legs = []
    previous: tuple[int, MissionItem] | None = None
    for number, item in enumerate(items, start=1):
        if not _positional(item):
            continue
        if previous is not None:
            dist = geodesic_distance_m(previous[1].lon_deg, previous[1].lat_deg, item.lon_deg, item.lat_deg)
            if dist < min_spacing_m:
                legs.append((previous[0], number, dist))
        previous = (number, item)
    return legs


def check_mission(mission: Mission, min_spacing_m: float) -> None:
    """Refuse a mission the boat must not get: wrong kind, bad positions, legs too short."""
    if mission.kind != "asv":
        raise LinkError(f"mission for {mission.vehicle_id} is a {mission.kind} mission; the ASV link "
                        "only uploads ASV missions")
    for number, item in enumerate(mission.items, start=1):
        if item.frame in GLOBAL_FRAMES and item.command < NAV_LAST and item.command != MavCmd.NAV_RETURN_TO_LAUNCH:
            if not (math.isfinite(item.lat_deg) and math.isfinite(item.lon_deg)
                    and -90 <= item.lat_deg <= 90 and -180 <= item.lon_deg <= 180):
                raise GeometryError(f"mission item {number} has no valid position "
                                    f"(lat={item.lat_deg}, lon={item.lon_deg}); fix the plan")
    legs = short_legs(mission.items, min_spacing_m)
    if legs:
        listed = ", ".join(f"{a}->{b} is {d:.1f} m" for a, b, d in legs)
        err = SpacingError(f"{len(legs)} leg(s) of the mission for {mission.vehicle_id} are shorter than the "
                           f"{min_spacing_m:g} m the boat needs to turn: {listed} (item numbers, 1 = first "
                           "after home); nothing was sent. Re-plan with a larger waypoint spacing.",
                           result="SPACING")
        err.legs = legs  # type: ignore[attr-defined]
        raise err



def item_with_seq(seq: int) -> Callable[[Message], bool]:
    return lambda m: m.get_type() in ("MISSION_ITEM_INT", "MISSION_ITEM") and m.seq == seq


def command_name(command: int) -> str:
    entry = mavlink.enums["MAV_CMD"].get(int(command))
    return entry.name.removeprefix("MAV_CMD_") if entry else f"command {command}"


def denied(vehicle_id: str, name: str, result: int, texts: list[str]) -> CommandDenied:
    short = command_result_name(result)
    advice = _COMMAND_ADVICE.get(short, "check the vehicle's status messages")
    said = f" (vehicle says: {'; '.join(texts)})" if texts else ""
    return CommandDenied(f"{vehicle_id} refused {name}: {short}{said}; {advice}", result=short)


# --------------------------------------------------------------------------- servo channels

#: SERVOn_FUNCTION values on which DO_SET_SERVO may drive a channel: 0 Disabled, 1 RCPassThru (ArduPilot's
#: ServoRelayEvents also lets the sprayer and RCINn pass-through functions through; we keep to the plain two).
FREE_SERVO_FUNCTIONS = frozenset({0, 1})
SERVO_FUNCTION_NAMES = {0: "Disabled", 1: "RCPassThru", 26: "GroundSteering", 33: "Motor1", 34: "Motor2",
                        70: "Throttle", 73: "ThrottleLeft", 74: "ThrottleRight", 22: "SprayerPump",
                        23: "SprayerSpinner"}


def servo_channels(mission: Mission) -> dict[int, list[int]]:
    """Channel -> 1-based item numbers of the mission's DO_SET_SERVO items."""
    channels: dict[int, list[int]] = {}
    for number, item in enumerate(mission.items, start=1):
        if item.command == MavCmd.DO_SET_SERVO and math.isfinite(item.param1):
            channels.setdefault(int(round(item.param1)), []).append(number)
    return channels


def servo_conflicts(channels: dict[int, list[int]], functions: dict[int, int]) -> list[str]:
    """One phrase per channel the boat uses for something else (its SERVOn_FUNCTION is not free)."""
    phrases = []
    for channel in sorted(channels):
        function = functions.get(channel)
        if function is None:
            phrases.append(f"channel {channel} does not exist on the boat (no SERVO{channel}_FUNCTION)")
        elif function not in FREE_SERVO_FUNCTIONS:
            name = SERVO_FUNCTION_NAMES.get(function, f"function {function}")
            phrases.append(f"channel {channel} is in use (SERVO{channel}_FUNCTION = {function}, {name})")
    return phrases

