"""The mock ASV's side of the MAVLink mission protocol, as ArduPilot's ``MissionItemProtocol`` answers it.

Mixed into :class:`groundstation.sim.asv.MockASV` (it uses the boat's mission, send path and faults):
seq 0 is home (a write to it is accepted and ignored; downloads show the vehicle's home there);
items are asked with the legacy ``MISSION_REQUEST`` (ArduRover 4.5.7) unless ``legacy_requests``
is off; the vehicle re-requests an item after ``request_resend_s`` and cancels a silent upload after
``upload_timeout_s``; an out-of-order item gets ``INVALID_SEQUENCE``, a stray item ``ERROR``, a
download during an upload ``DENIED``; NaN in params 1-4 ``INVALID_PARAMn`` (a NAV item's param4 may be
NaN); a DO item downloads in frame 0. Unlike ArduPilot the previous mission is kept until a whole
upload succeeded, as the MAVLink spec asks.

The protocol itself (messages, the sequencing of a transfer, the item rules and conversions) is
:mod:`groundstation.protocol.mission` / :mod:`~groundstation.protocol.mission_items`, shared with the
ASV link; this module adds what the boat decides (what it stores, when it re-requests or gives up).
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from enum import Enum
from typing import Any

from groundstation.protocol import mission as mp
from groundstation.protocol.mission_items import (MISSION_TYPE, NAV_LAST, as_item_int, as_legacy_item,
                                                   download_frame, home_item, item_to_wire, readdressed,
                                                   sanity_check)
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
_NAV_LAST = NAV_LAST
_MISSION = MISSION_TYPE


class UploadState(Enum):
    IDLE = "idle"
    RECEIVING = "receiving"


@dataclass
class _Receive:
    """An upload in progress: who sends it, what arrived (:class:`~groundstation.protocol.mission.Receipt`), when."""

    sysid: int
    compid: int
    count: int
    receipt: mp.Receipt = field(init=False)
    last_receive: float = 0.0
    last_request: float = 0.0

    def __post_init__(self) -> None:
        self.receipt = mp.Receipt(self.count)

    @property
    def sender(self) -> tuple[int, int]:
        return self.sysid, self.compid

    @property
    def next_seq(self) -> int:
        return self.receipt.next_seq

    @property
    def items(self) -> list[Message]:
        return self.receipt.items


class MissionServer:
    """Mission upload, download, clear and set-current handlers of the mock boat (see the module)."""

    # provided by MockASV
    mission: list[Message]
    _rx: _Receive | None

    # ---------------------------------------------------------------- mission upload

    def _on_mission_count(self, msg: Message) -> None:
        if not mp.is_mission_type(msg):
            self._mission_ack(msg, mavlink.MAV_MISSION_UNSUPPORTED)
            return
        if self._rx is not None and self._rx.sender != mp.sender(msg):
            self._mission_ack(msg, mavlink.MAV_MISSION_DENIED)
            return
        reject = self._count_rejection(msg.count)
        if reject is not None:
            self._rx, self.upload_state = None, UploadState.IDLE
            self._mission_ack(msg, reject)
            return
        self._rx = _Receive(*mp.sender(msg), msg.count, last_receive=time.monotonic())
        self.upload_state = UploadState.RECEIVING
        if msg.count == 0:
            self._finish_upload(msg)
        else:
            self._request_next()

    def _count_rejection(self, count: int) -> int | None:
        if self.faults.mission_reject:
            return mp.result_code(self.faults.mission_reject)
        if count - 1 > self.max_items:
            self._statustext(f"Only {self.max_items} items are supported", mavlink.MAV_SEVERITY_WARNING)
            return mavlink.MAV_MISSION_NO_SPACE
        return None

    def _request_next(self) -> None:
        rx = self._rx
        assert rx is not None
        rx.last_request = time.monotonic()
        self._send(mp.request_message(rx.sender, rx.next_seq, legacy=self.legacy_requests))

    def _on_mission_item(self, msg: Message) -> None:
        rx = self._rx
        if rx is None:
            self._mission_ack(msg, mavlink.MAV_MISSION_ERROR)   # ArduPilot: item outside an upload
            return
        if not rx.receipt.expects(msg):
            self._mission_ack(msg, mavlink.MAV_MISSION_INVALID_SEQUENCE)
            return
        if mp.sender(msg) != rx.sender:
            self._mission_ack(msg, mavlink.MAV_MISSION_DENIED)
            return
        result = self._check_item(msg)
        if result != mavlink.MAV_MISSION_ACCEPTED:
            self._rx, self.upload_state = None, UploadState.IDLE
            self._mission_ack(msg, result)
            return
        self.received_item_types[msg.get_type()] += 1
        rx.receipt.take(as_item_int(msg))
        rx.last_receive = time.monotonic()
        if rx.receipt.complete:
            self._finish_upload(msg)
        else:
            self._request_next()

    def _check_item(self, msg: Message) -> int:
        if msg.seq == self.faults.reject_item_seq:
            return mavlink.MAV_MISSION_ERROR
        if msg.seq == 0:
            return mavlink.MAV_MISSION_ACCEPTED     # home: accepted and ignored
        return sanity_check(msg, SUPPORTED_MISSION_COMMANDS)   # AP_Mission::sanity_check_params and the frame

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
            self._send(mp.ack_message(rx.sender, mavlink.MAV_MISSION_OPERATION_CANCELLED))
            self._statustext("Mission upload timeout", mavlink.MAV_SEVERITY_WARNING)
        elif now - rx.last_request > self.request_resend_s:
            self._request_next()

    # ---------------------------------------------------------------- mission download / clear / current

    def _on_request_list(self, msg: Message) -> None:
        if self._rx is not None:
            self._mission_ack(msg, mavlink.MAV_MISSION_DENIED)
            return
        self._send(mp.count_message(mp.sender(msg), len(self.mission) + 1))

    def _on_item_request(self, msg: Message) -> None:
        if self._rx is not None:
            self._mission_ack(msg, mavlink.MAV_MISSION_DENIED)
            return
        if not mp.in_sequence(msg.seq, len(self.mission) + 1):
            self._send(mp.count_message(mp.sender(msg), len(self.mission) + 1))
            self._mission_ack(msg, mavlink.MAV_MISSION_INVALID_SEQUENCE)
            return
        item = self._home_item() if msg.seq == 0 else self.mission[msg.seq - 1]
        frame, current = download_frame(item.command, item.frame), int(msg.seq == self.current_seq)
        if msg.get_type() == "MISSION_REQUEST":   # ArduPilot answers it with a legacy MISSION_ITEM (degrees)
            self._send(as_legacy_item(item, mp.sender(msg), frame, current))
        else:
            self._send(readdressed(item, mp.sender(msg), frame, current))

    def _home_item(self) -> Message:
        return item_to_wire(home_item(self.home), 0, (0, 0))

    def _on_clear_all(self, msg: Message) -> None:
        if self._rx is not None and self._rx.sender != mp.sender(msg):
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
