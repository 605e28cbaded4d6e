"""Mission items on the wire (``MISSION_ITEM_INT`` and the legacy ``MISSION_ITEM``), for both ends.

Used by the ASV link (:mod:`groundstation.links.asv_wire`), the PX4 link's item conversion
(:mod:`groundstation.links.px4_items`) and the mock ASV (:mod:`groundstation.sim.asv_mission`).

* **Positions.** In a global frame x / y are latitude / longitude: degE7 integers in MISSION_ITEM_INT,
  float degrees in MISSION_ITEM. In other frames they are local values (rounded in MISSION_ITEM_INT).
* **Frames.** An ``_INT`` frame and its plain twin mean the same (:func:`frame_class`). ArduPilot
  answers downloads with the plain numbers, and a DO item (it stores no frame for one) in frame 0
  (:func:`download_frame`).
* **Item rules** (MAVLink's mission spec and ArduPilot's ``AP_Mission::sanity_check_params``): NaN
  means "unset" and is refused in params 1-4, except param4 (yaw) of :data:`NAN_PARAM4_COMMANDS`
  (:func:`nan_allowed`); a command with a position (:func:`has_position`) needs a global frame and a
  valid latitude / longitude (:func:`valid_position`). :func:`sanity_check` applies them to a received
  item, as the vehicle does; :func:`item_to_wire` sends only items that pass them.
"""

from __future__ import annotations

import math
from collections.abc import Collection
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from groundstation.model import GeoPoint, MavCmd, MavFrame, MissionItem

Message = Any  # a pymavlink MAVLink_message (or anything with the same fields, e.g. a MAVSDK MissionRaw item)

MISSION_TYPE = mavlink.MAV_MISSION_TYPE_MISSION
NAV_LAST = 95  # MAV_CMD_NAV_LAST: commands below it are navigation commands
#: Frames whose x / y are latitude / longitude: GLOBAL, GLOBAL_RELATIVE_ALT, their _INT twins, TERRAIN_ALT(_INT).
GLOBAL_FRAMES = frozenset({0, 3, 5, 6, 10, 11})
#: An _INT frame -> the plain frame that means the same.
INT_FRAME_TWIN = {int(MavFrame.GLOBAL_INT): int(MavFrame.GLOBAL),
                  int(MavFrame.GLOBAL_RELATIVE_ALT_INT): int(MavFrame.GLOBAL_RELATIVE_ALT), 11: 10}
#: Commands whose param4 (yaw) may be NaN: NAV_WAYPOINT, NAV_LAND, NAV_TAKEOFF, NAV_VTOL_TAKEOFF / LAND.
NAN_PARAM4_COMMANDS = frozenset({int(MavCmd.NAV_WAYPOINT), int(MavCmd.NAV_LAND), int(MavCmd.NAV_TAKEOFF), 84, 85})
#: Navigation commands without a position: NAV_RETURN_TO_LAUNCH, NAV_DELAY.
NAV_WITHOUT_POSITION = frozenset({int(MavCmd.NAV_RETURN_TO_LAUNCH), 93})


# --------------------------------------------------------------------------- rules


def frame_class(frame: int) -> int:
    """The plain frame an ``_INT`` frame means (others unchanged): 5 -> 0, 6 -> 3, 11 -> 10."""
    return INT_FRAME_TWIN.get(int(frame), int(frame))


def download_frame(command: int, frame: int) -> int:
    """The frame ArduPilot reports on download: the plain number, and 0 for a DO item."""
    return 0 if command >= NAV_LAST else frame_class(frame)


def has_position(command: int) -> bool:
    """Whether x / y / z of the command are a position (a navigation command other than RTL and DELAY)."""
    return command < NAV_LAST and command not in NAV_WITHOUT_POSITION


def valid_position(lat_deg: float, lon_deg: float) -> bool:
    return math.isfinite(lat_deg) and math.isfinite(lon_deg) and -90 <= lat_deg <= 90 and -180 <= lon_deg <= 180


def nan_allowed(command: int, number: int) -> bool:
    """Whether param ``number`` (1-4) of ``command`` may be NaN ("unset") in a stored item."""
    return number == 4 and command in NAN_PARAM4_COMMANDS


def sanity_check(msg: Message, supported: Collection[int]) -> int:
    """The ``MAV_MISSION_RESULT`` a vehicle answers a received item with (ACCEPTED when it may be stored)."""
    if msg.command not in supported:
        return int(mavlink.MAV_MISSION_UNSUPPORTED)
    for number, value in enumerate((msg.param1, msg.param2, msg.param3, msg.param4), start=1):
        if math.isnan(value) and not nan_allowed(msg.command, number):
            return result_invalid_param(number)
    if has_position(msg.command):
        if msg.frame not in GLOBAL_FRAMES:
            return int(mavlink.MAV_MISSION_UNSUPPORTED_FRAME)
        lat_e7, lon_e7 = latlon_e7(msg)
        if not -90e7 <= lat_e7 <= 90e7:
            return int(mavlink.MAV_MISSION_INVALID_PARAM5_X)
        if not -180e7 <= lon_e7 <= 180e7:
            return int(mavlink.MAV_MISSION_INVALID_PARAM6_Y)
    return int(mavlink.MAV_MISSION_ACCEPTED)


def result_invalid_param(number: int) -> int:
    """``MAV_MISSION_INVALID_PARAMn`` for param ``number`` (1-4)."""
    return int(getattr(mavlink, f"MAV_MISSION_INVALID_PARAM{number}"))


# --------------------------------------------------------------------------- conversion


def finite_or_zero(value: float) -> float:
    return value if math.isfinite(value) else 0.0


def _rounded(value: float) -> int:
    return int(round(value)) if math.isfinite(value) else 0


def wire_xy(item: MissionItem) -> tuple[int, int]:
    """x, y of a :class:`MissionItem` as MISSION_ITEM_INT carries them (degE7 in global frames, NaN as 0)."""
    scale = 1e7 if item.frame in GLOBAL_FRAMES else 1.0
    return _rounded(item.param5 * scale), _rounded(item.param6 * scale)


def wire_params(item: MissionItem) -> tuple[float, float, float, float, float]:
    """param1-4 and z as they may be stored: NaN ("unset") becomes 0 except where :func:`nan_allowed`."""
    p4 = item.param4 if nan_allowed(item.command, 4) else finite_or_zero(item.param4)
    return (finite_or_zero(item.param1), finite_or_zero(item.param2), finite_or_zero(item.param3), p4,
            finite_or_zero(item.param7))


def item_to_wire(item: MissionItem, seq: int, target: tuple[int, int], current: int = 0) -> Message:
    """A :class:`MissionItem` as a ``MISSION_ITEM_INT`` (see :func:`wire_xy`, :func:`wire_params`)."""
    x, y = wire_xy(item)
    p1, p2, p3, p4, z = wire_params(item)
    return mavlink.MAVLink_mission_item_int_message(
        target[0], target[1], seq, item.frame, item.command, current, int(item.autocontinue), p1, p2, p3, p4,
        x, y, z, MISSION_TYPE)


def item_from_fields(fields: Message, degrees_e7: bool) -> MissionItem:
    """A :class:`MissionItem` from an item's fields; ``degrees_e7``: x / y are degE7 in a global frame."""
    frame = int(fields.frame)
    x, y = float(fields.x), float(fields.y)
    if degrees_e7 and frame in GLOBAL_FRAMES:
        x, y = fields.x / 1e7, fields.y / 1e7
    return MissionItem(command=int(fields.command), frame=frame, param1=fields.param1, param2=fields.param2,
                       param3=fields.param3, param4=fields.param4, param5=x, param6=y, param7=fields.z,
                       autocontinue=bool(fields.autocontinue))


def item_from_wire(msg: Message) -> MissionItem:
    """A received ``MISSION_ITEM_INT`` (or legacy ``MISSION_ITEM``) as a :class:`MissionItem`."""
    return item_from_fields(msg, degrees_e7=msg.get_type() == "MISSION_ITEM_INT")


def home_item(home: GeoPoint) -> MissionItem:
    """Seq 0 as ArduPilot holds it: a NAV_WAYPOINT at home."""
    return MissionItem(int(MavCmd.NAV_WAYPOINT), int(MavFrame.GLOBAL_INT), 0.0, 0.0, 0.0, 0.0,
                       home.lat_deg, home.lon_deg, home.alt_m)


def latlon_e7(msg: Message) -> tuple[float, float]:
    """x / y of a received item in degE7 (a legacy MISSION_ITEM carries degrees)."""
    if msg.get_type() == "MISSION_ITEM":
        return msg.x * 1e7, msg.y * 1e7
    return float(msg.x), float(msg.y)


def as_item_int(msg: Message) -> Message:
    """A received item as ``MISSION_ITEM_INT`` (a legacy MISSION_ITEM is converted; current cleared)."""
    if msg.get_type() == "MISSION_ITEM_INT":
        return msg
    scale = 1e7 if msg.frame in GLOBAL_FRAMES else 1.0
    return mavlink.MAVLink_mission_item_int_message(
        msg.target_system, msg.target_component, msg.seq, msg.frame, msg.command, 0, msg.autocontinue,
        msg.param1, msg.param2, msg.param3, msg.param4, round(msg.x * scale), round(msg.y * scale), msg.z,
        MISSION_TYPE)


def as_legacy_item(item: Message, target: tuple[int, int], frame: int, current: int) -> Message:
    """A stored ``MISSION_ITEM_INT`` as a legacy ``MISSION_ITEM`` (float degrees) in ``frame``."""
    scale = 1e-7 if item.frame in GLOBAL_FRAMES else 1.0
    return mavlink.MAVLink_mission_item_message(
        target[0], target[1], item.seq, frame, item.command, current, item.autocontinue, item.param1, item.param2,
        item.param3, item.param4, item.x * scale, item.y * scale, item.z, MISSION_TYPE)


def readdressed(item: Message, target: tuple[int, int], frame: int, current: int) -> Message:
    """A stored ``MISSION_ITEM_INT`` addressed to ``target``, reported in ``frame`` with its ``current`` flag."""
    return mavlink.MAVLink_mission_item_int_message(
        target[0], target[1], item.seq, frame, item.command, current, item.autocontinue, item.param1,
        item.param2, item.param3, item.param4, item.x, item.y, item.z, MISSION_TYPE)
