"""Mission items between the project's :class:`~groundstation.model.MissionItem` and MAVSDK's MissionRaw items.

Pure functions: the conversion (MISSION_ITEM_INT, lat/lon * 1e7 in global frames: the shared
:mod:`groundstation.protocol.mission_items`, as the ASV link and the mock ASV use it), the read-back
comparison, the inferred sprayer state along a mission (:func:`sprayer_table`) and what PX4 v1.16 refuses
as a mission item (:func:`unsupported_items`), so a refusal names its real cause.
"""

from __future__ import annotations

import math
from typing import Any

from mavsdk.asyncio.plugins.mission_raw import MissionItem as RawItem

from groundstation.model import MavCmd, Mission, MissionItem
from groundstation.protocol.mission_items import GLOBAL_FRAMES, frame_class, item_from_fields, wire_xy

__all__ = ["GLOBAL_FRAMES", "PX4_UNSUPPORTED_COMMANDS", "from_raw_item", "items_differ", "sprayer_table",
           "to_raw_items", "unsupported_items"]

#: Position commands: the only ones PX4 takes in a global frame.
_NAV_COMMANDS = frozenset({16, 17, 18, 19, 20, 21, 22, 31, 84, 85, 93})
#: Commands PX4 v1.16 answers UNSUPPORTED as mission items (checked on PX4 v1.16 SITL).
PX4_UNSUPPORTED_COMMANDS = {int(MavCmd.DO_SET_SERVO): "DO_SET_SERVO (183)",
                            int(MavCmd.COMPONENT_ARM_DISARM): "COMPONENT_ARM_DISARM (400)"}


def to_raw_items(mission: Mission) -> list[RawItem]:
    """Mission items as MAVSDK MissionRaw items (MISSION_ITEM_INT: lat/lon * 1e7), item 0 current."""
    raw = []
    for seq, item in enumerate(mission.items):
        x, y = wire_xy(item)
        raw.append(RawItem(seq, int(item.frame), int(item.command), int(seq == 0), int(item.autocontinue),
                           item.param1, item.param2, item.param3, item.param4, x, y, item.param7, 0))
    return raw


def from_raw_item(raw: Any) -> MissionItem:
    """A downloaded MissionRaw item (MISSION_ITEM_INT fields) as a :class:`MissionItem`."""
    return item_from_fields(raw, degrees_e7=True)


def _same_float(a: float, b: float) -> bool:
    if math.isnan(a) or math.isnan(b):
        return math.isnan(a) and math.isnan(b)
    return math.isclose(a, b, rel_tol=1e-6, abs_tol=1e-4)


def items_differ(sent: list[RawItem], got: list[RawItem]) -> str | None:
    """Why the downloaded items are not the uploaded ones, or None when they are the same."""
    if len(sent) != len(got):
        return f"the vehicle holds {len(got)} items, {len(sent)} were sent"
    for a, b in zip(sent, got):
        same = (a.command == b.command and frame_class(a.frame) == frame_class(b.frame) and a.x == b.x and a.y == b.y
                and all(_same_float(p, q) for p, q in zip(
                    (a.param1, a.param2, a.param3, a.param4, a.z), (b.param1, b.param2, b.param3, b.param4, b.z))))
        if not same:
            return f"item {a.seq} differs (sent command {a.command} frame {a.frame}, got {b.command} frame {b.frame})"
    return None


def unsupported_items(items: list[RawItem]) -> str:
    """Why PX4 v1.16 would answer UNSUPPORTED to these items, as advice ('' when nothing known is wrong)."""
    reasons = []
    commands = sorted({int(i.command) for i in items if int(i.command) in PX4_UNSUPPORTED_COMMANDS})
    for command in commands:
        first = next(i.seq for i in items if int(i.command) == command)
        reasons.append(f"PX4 does not execute {PX4_UNSUPPORTED_COMMANDS[command]} as a mission item (first at "
                       f"item {first})" + ("; switch the sprayer with DO_SET_ACTUATOR (187): plan with "
                                           "--sprayer-command actuator" if command == MavCmd.DO_SET_SERVO else ""))
    global_do = [i.seq for i in items if int(i.frame) in GLOBAL_FRAMES and int(i.command) not in _NAV_COMMANDS]
    if global_do:
        reasons.append(f"a DO command must have frame 2 MISSION, not a global frame (item {global_do[0]})")
    return "; ".join(reasons)


def _sprayer_after(item: RawItem, on: bool, actuator: int, servo_channel: int) -> bool:
    """The sprayer state once ``item`` has run (``on`` before it), as PX4 / the mock switch it."""
    if item.command == 187:  # MAV_CMD_DO_SET_ACTUATOR: param1..6 = actuators 1..6 of set param7
        index = actuator - 1
        group = item.z if math.isfinite(item.z) else 0.0
        if int(group) != index // 6:
            return on
        value = (item.param1, item.param2, item.param3, item.param4, float(item.x), float(item.y))[index % 6]
        return value > 0.5 if math.isfinite(value) else on  # NaN: leave the actuator as it is
    if item.command == 183:  # MAV_CMD_DO_SET_SERVO: param1 channel, param2 PWM
        if math.isfinite(item.param1) and int(item.param1) == servo_channel and math.isfinite(item.param2):
            return item.param2 >= 1500
    return on


def sprayer_table(items: list[RawItem], actuator: int = 1, servo_channel: int = 9) -> tuple[bool, ...]:
    """``table[k]``: whether the sprayer is on while item ``k`` is current (``len(items) + 1`` entries).

    PX4 runs DO items as the mission passes them, so the sprayer is what the last sprayer item
    before ``k`` set (off before the first); ``table[len(items)]`` is the state after the last item. A DO
    item is current only where the mission ended on it (PX4 skips them): its entry is the state after it.
    DO_JUMP is not followed: the items count in sequence order.
    """
    on = False
    table = [on]
    for item in items:
        on = _sprayer_after(item, on, actuator, servo_channel)
        table.append(on)
    # PX4's current item skips DO items while it flies: it rests on one only when the mission ends there,
    # after running it. A DO item's entry is therefore the state after its run of DO items.
    for k in range(len(items) - 1, -1, -1):
        if int(items[k].command) not in _NAV_COMMANDS:
            table[k] = table[k + 1]
    return tuple(table)
