"""The mock ASV's side of the MAVLink mission protocol, as ArduPilot's ``MissionItemProtocol`` answers it.

Mixed into :class:`groundstation.sim.asv.MockASV` (it uses the boat's mission, send path and faults):
seq 0 is home (a write to it is accepted and ignored; downloads show the vehicle's home there);
items are asked with the legacy ``MISSION_REQUEST`` (ArduRover 4.5.7) unless ``legacy_requests``
is off; the vehicle re-requests an item after ``request_resend_s`` and cancels a silent upload after
``upload_timeout_s``; an out-of-order item gets ``INVALID_SEQUENCE``, a stray item ``ERROR``, a
download during an upload ``DENIED``; NaN in params 1-4 ``INVALID_PARAMn`` (a NAV item's param4 may be
NaN); a DO item downloads in frame 0. Unlike ArduPilot the previous mission is kept until a whole
upload succeeded, as the MAVLink spec asks.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field
from enum import Enum
from typing import Any

from groundstation.model import MavCmd
from groundstation.sim.transport import DIALECT as mavlink

log = logging.getLogger(__name__)

Message = Any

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


class MissionServer:
    """Mission upload, download, clear and set-current handlers of the mock boat (see the module)."""

    # provided by MockASV
    mission: list[Message]
    _rx: _Receive | None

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
