"""MAVLink wire helpers of the ASV link: Rover modes, result names, item comparison and the pre-upload checks.

Pure functions of pymavlink messages and :mod:`groundstation.model` values; no I/O. The mission
protocol and the items on the wire are :mod:`groundstation.protocol.mission` and
:mod:`~groundstation.protocol.mission_items`, shared with the mock ASV (their names are re-exported
here). ArduPilot's quirks on this side: it answers downloads with the non-INT frame numbers, and a DO
item uploaded in frame 2 (MISSION) downloads in frame 0 (GLOBAL) - the frame of a DO item carries no
meaning, so :func:`same_item` ignores it.
"""

from __future__ import annotations

import math
import struct
from typing import Any

from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from groundstation.errors import CommandDenied, GeometryError, LinkError, SpacingError
from groundstation.geo import geodesic_distance_m
from groundstation.model import MavCmd, Mission, MissionItem
from groundstation.protocol.mission_items import (GLOBAL_FRAMES, MISSION_TYPE, NAV_LAST, frame_class, has_position,
                                                   valid_position, wire_xy)

__all__ = ["GLOBAL_FRAMES", "MISSION_TYPE", "MODE_NAMES", "NAV_LAST", "ROVER_MODES", "check_mission", "command_name",
           "command_result_name", "denied", "first_difference", "same_item", "servo_channels", "servo_conflicts",
           "short_legs"]

Message = Any  # a pymavlink MAVLink_message
Address = tuple[str, int]

#: ArduPilot Rover custom_mode numbers (pymavlink's table), by name.
ROVER_MODES: dict[str, int] = {name: num for num, name in mavutil.mode_mapping_rover.items()}
MODE_NAMES: dict[int, str] = dict(mavutil.mode_mapping_rover)

_COMMAND_ADVICE = {
    "DENIED": "the vehicle refuses it in its present state: check its pre-arm checks, mode and GPS",
    "TEMPORARILY_REJECTED": "the vehicle is busy: retry in a moment",
    "UNSUPPORTED": "the vehicle does not know this command",
    "FAILED": "the vehicle tried and failed: check its status messages",
}


def command_result_name(code: int) -> str:
    """``MAV_RESULT`` number -> short name, e.g. 2 -> ``DENIED``."""
    entry = mavlink.enums["MAV_RESULT"].get(code)
    return entry.name.removeprefix("MAV_RESULT_") if entry else f"RESULT_{code}"


# --------------------------------------------------------------------------- comparison and checks


def _positional(item: MissionItem) -> bool:
    return (has_position(item.command) and item.frame in GLOBAL_FRAMES and math.isfinite(item.param5)
            and math.isfinite(item.param6))


def _f32(value: float) -> float:
    return float(struct.unpack("<f", struct.pack("<f", value))[0]) if math.isfinite(value) else value


def _same_param(a: float, b: float) -> bool:
    """Equal after a float32 round trip; NaN and 0 both mean 'unset' (ArduPilot returns 0)."""
    a0 = 0.0 if math.isnan(a) else _f32(a)
    b0 = 0.0 if math.isnan(b) else _f32(b)
    return a0 == b0 or math.isclose(a0, b0, rel_tol=1e-6, abs_tol=1e-6)


def same_item(a: MissionItem, b: MissionItem) -> bool:
    """Whether two items mean the same on the vehicle (wire precision, frame aliases).

    A DO / CONDITION item's frame means nothing (ArduPilot 4.5.7 stores none and downloads a DO_SET_SERVO
    sent in frame 2 as frame 0), so for those only the parameters are compared.
    """
    if a.command != b.command:
        return False
    (ax, ay), (bx, by) = wire_xy(a), wire_xy(b)
    if a.command >= NAV_LAST:
        if (ax, ay) != (bx, by):
            return False
    elif frame_class(a.frame) != frame_class(b.frame):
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
        if item.frame in GLOBAL_FRAMES and has_position(item.command):
            if not valid_position(item.lat_deg, item.lon_deg):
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

