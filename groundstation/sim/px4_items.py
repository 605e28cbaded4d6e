"""Mission items as PX4 v1.16 validates and stores them (``mavlink_mission.cpp``), for the mock PX4.

Which commands PX4 takes in which frame (a DO command in a global frame, DO_SET_SERVO or
COMPONENT_ARM_DISARM anywhere: ``MAV_MISSION_UNSUPPORTED``, measured on PX4 SITL), which params it
keeps, and how a stored item goes back out on download (int frames in int mode; x / y as PX4's C
cast gives them: NaN -> INT32_MIN).
"""

from __future__ import annotations

import math
import struct
import zlib
from dataclasses import dataclass
from typing import Any

from groundstation.sim.transport import DIALECT as mav

INT32_MIN, INT32_MAX = -(2**31), 2**31 - 1

GLOBAL_ABS = (mav.MAV_FRAME_GLOBAL, mav.MAV_FRAME_GLOBAL_INT)
GLOBAL_REL = (mav.MAV_FRAME_GLOBAL_RELATIVE_ALT, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT)
FLOAT_GLOBAL = (mav.MAV_FRAME_GLOBAL, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT)

#: Commands PX4 accepts with a global frame (anything else there: MAV_MISSION_UNSUPPORTED).
GLOBAL_COMMANDS = frozenset({
    mav.MAV_CMD_NAV_WAYPOINT, mav.MAV_CMD_NAV_LOITER_UNLIM, mav.MAV_CMD_NAV_LOITER_TIME,
    mav.MAV_CMD_NAV_LAND, mav.MAV_CMD_NAV_TAKEOFF, mav.MAV_CMD_NAV_LOITER_TO_ALT,
    mav.MAV_CMD_NAV_ROI, mav.MAV_CMD_DO_SET_ROI, mav.MAV_CMD_DO_SET_ROI_LOCATION,
    mav.MAV_CMD_NAV_VTOL_TAKEOFF, mav.MAV_CMD_NAV_VTOL_LAND, mav.MAV_CMD_CONDITION_GATE,
    mav.MAV_CMD_NAV_FENCE_RETURN_POINT, mav.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
    mav.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION, mav.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION,
    mav.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION, mav.MAV_CMD_NAV_RALLY_POINT,
    mav.MAV_CMD_DO_AUTOTUNE_ENABLE,
})

#: Commands PX4 accepts in frame MISSION (2). DO_SET_SERVO and COMPONENT_ARM_DISARM are not among
#: them in PX4 v1.16 (measured: MAV_MISSION_UNSUPPORTED).
MISSION_FRAME_COMMANDS = frozenset({
    mav.MAV_CMD_DO_JUMP, mav.MAV_CMD_NAV_ROI, mav.MAV_CMD_DO_SET_ROI, mav.MAV_CMD_DO_WINCH,
    mav.MAV_CMD_DO_GRIPPER, mav.MAV_CMD_DO_CHANGE_SPEED, mav.MAV_CMD_DO_SET_HOME,
    mav.MAV_CMD_DO_LAND_START, mav.MAV_CMD_DO_TRIGGER_CONTROL, mav.MAV_CMD_DO_DIGICAM_CONTROL,
    mav.MAV_CMD_DO_MOUNT_CONFIGURE, mav.MAV_CMD_DO_MOUNT_CONTROL,
    mav.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW, mav.MAV_CMD_SET_CAMERA_FOCUS,
    mav.MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE, mav.MAV_CMD_IMAGE_START_CAPTURE,
    mav.MAV_CMD_IMAGE_STOP_CAPTURE, mav.MAV_CMD_VIDEO_START_CAPTURE, mav.MAV_CMD_VIDEO_STOP_CAPTURE,
    mav.MAV_CMD_DO_CONTROL_VIDEO, mav.MAV_CMD_DO_SET_CAM_TRIGG_DIST, mav.MAV_CMD_OBLIQUE_SURVEY,
    mav.MAV_CMD_DO_SET_CAM_TRIGG_INTERVAL, mav.MAV_CMD_SET_CAMERA_MODE,
    mav.MAV_CMD_SET_CAMERA_SOURCE, mav.MAV_CMD_DO_VTOL_TRANSITION, mav.MAV_CMD_NAV_DELAY,
    mav.MAV_CMD_NAV_RETURN_TO_LAUNCH, mav.MAV_CMD_DO_SET_ROI_WPNEXT_OFFSET,
    mav.MAV_CMD_DO_SET_ROI_NONE, mav.MAV_CMD_CONDITION_DELAY, mav.MAV_CMD_CONDITION_DISTANCE,
    mav.MAV_CMD_DO_SET_ACTUATOR, mav.MAV_CMD_DO_AUTOTUNE_ENABLE,
})

#: Geofence / rally commands refused inside a MISSION-type upload (MAV_MISSION_ERROR).
NOT_IN_MISSION = frozenset({
    mav.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, mav.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION,
    mav.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, mav.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION,
    mav.MAV_CMD_NAV_RALLY_POINT,
})

ROI_COMMANDS = (mav.MAV_CMD_NAV_ROI, mav.MAV_CMD_DO_SET_ROI)




@dataclass(frozen=True)
class StoredItem:
    """One item as PX4 stores it: global items keep lat/lon in degrees, others raw params."""

    command: int
    relative_alt: bool | None  # None: frame MISSION (no coordinates)
    autocontinue: bool
    param1: float
    param2: float
    param3: float
    param4: float
    x: float  # latitude (deg) or param5
    y: float  # longitude (deg) or param6
    z: float  # altitude (m) or param7

    @property
    def is_global(self) -> bool:
        return self.relative_alt is not None

    def frame(self, int_mode: bool) -> int:
        """The frame PX4 reports on download (it depends on the link's int mode, as in PX4)."""
        if self.relative_alt is None:
            return mav.MAV_FRAME_MISSION
        if self.relative_alt:
            return mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT if int_mode else mav.MAV_FRAME_GLOBAL_RELATIVE_ALT
        return mav.MAV_FRAME_GLOBAL_INT if int_mode else mav.MAV_FRAME_GLOBAL


def _wrap_360(deg: float) -> float:
    return deg if math.isnan(deg) else deg % 360.0


def _global_params(msg: Any) -> tuple[float, float, float, float]:
    """The params PX4 keeps for a global item (the rest come back as 0 on download)."""
    cmd, p1, p2, p3, p4 = msg.command, msg.param1, msg.param2, msg.param3, msg.param4
    if cmd == mav.MAV_CMD_NAV_WAYPOINT:
        return p1, p2, 0.0, _wrap_360(p4)
    if cmd == mav.MAV_CMD_NAV_LOITER_UNLIM:
        return 0.0, 0.0, p3, _wrap_360(p4)
    if cmd == mav.MAV_CMD_NAV_LOITER_TIME:
        return p1, float(p2 > 0), p3, float(p4 > 0)
    if cmd == mav.MAV_CMD_NAV_LAND:
        return 0.0, p2, 0.0, _wrap_360(p4)
    if cmd in (mav.MAV_CMD_NAV_TAKEOFF, mav.MAV_CMD_NAV_VTOL_TAKEOFF, mav.MAV_CMD_NAV_VTOL_LAND):
        return 0.0, 0.0, 0.0, _wrap_360(p4)
    if cmd == mav.MAV_CMD_NAV_LOITER_TO_ALT:
        return float(p1 > 0), p2, 0.0, float(p4 > 0)
    if cmd in (mav.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, mav.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION,
               mav.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, mav.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION):
        return p1, 0.0, 0.0, 0.0
    return 0.0, 0.0, 0.0, 0.0


def parse_item(msg: Any, int_mode: bool) -> StoredItem | int:
    """A received MISSION_ITEM(_INT) as PX4 stores it, or the MAV_MISSION_RESULT that rejects it."""
    frame = msg.frame
    if frame in FLOAT_GLOBAL or (int_mode and frame in GLOBAL_ABS + GLOBAL_REL):
        return _parse_global(msg, int_mode)
    if frame == mav.MAV_FRAME_MISSION:
        return _parse_mission_frame(msg)
    return mav.MAV_MISSION_UNSUPPORTED_FRAME


def _parse_global(msg: Any, int_mode: bool) -> StoredItem | int:
    if msg.command not in GLOBAL_COMMANDS:
        return mav.MAV_MISSION_UNSUPPORTED
    if msg.command in ROI_COMMANDS and int(msg.param1) not in (mav.MAV_ROI_LOCATION, mav.MAV_ROI_NONE):
        return mav.MAV_MISSION_INVALID_PARAM1
    scale = 1e-7 if int_mode or msg.get_type() == "MISSION_ITEM_INT" else 1.0
    return StoredItem(msg.command, msg.frame in GLOBAL_REL, bool(msg.autocontinue),
                      *_global_params(msg), msg.x * scale, msg.y * scale, float(msg.z))


def _parse_mission_frame(msg: Any) -> StoredItem | int:
    if msg.command not in MISSION_FRAME_COMMANDS:
        return mav.MAV_MISSION_UNSUPPORTED
    if msg.command in ROI_COMMANDS and int(msg.param1) not in (
            mav.MAV_ROI_NONE, mav.MAV_ROI_WPNEXT, mav.MAV_ROI_WPINDEX):
        return mav.MAV_MISSION_INVALID_PARAM1
    return StoredItem(msg.command, None, bool(msg.autocontinue), msg.param1, msg.param2,
                      msg.param3, msg.param4, float(msg.x), float(msg.y), float(msg.z))


def int32(value: float) -> int:
    """A float as MISSION_ITEM_INT's int32 x / y, as PX4's C cast gives it on x86: NaN -> INT32_MIN."""
    if not (math.isfinite(value) and INT32_MIN <= round(value) <= INT32_MAX):
        return INT32_MIN
    return int(round(value))


def items_crc(items: list[StoredItem]) -> int:
    crc = 0
    for it in items:
        crc = zlib.crc32(struct.pack("<H?b7d", it.command, it.autocontinue,
                                     -1 if it.relative_alt is None else int(it.relative_alt),
                                     it.param1, it.param2, it.param3, it.param4, it.x, it.y, it.z), crc)
    return crc
