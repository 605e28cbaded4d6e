"""PX4's MAVLink mission manager, as the mock PX4 speaks it (modelled on PX4 v1.16 ``mavlink_mission.cpp``).

What a ground station sees, the way PX4 does it:

* Upload: ``MISSION_COUNT`` -> the vehicle requests each item. On a fresh link its *int mode*
  is off, so it asks with the legacy ``MISSION_REQUEST``; it switches to ``MISSION_REQUEST_INT``
  as soon as a ``MISSION_ITEM_INT`` arrives (or toggles when the GCS nacks with
  ``MAV_MISSION_UNSUPPORTED``, which is what MAVSDK does). A request is repeated every 0.25 s;
  after 5 s without a message the transfer is abandoned ("Operation timeout").
* Every item is validated as PX4 does; a bad one ("IGN MISSION_ITEM: Invalid item") ends the
  transfer with its MISSION_ACK code (a DO item in a global frame -> ``MAV_MISSION_UNSUPPORTED``,
  an unknown frame -> ``MAV_MISSION_UNSUPPORTED_FRAME``) and the old mission stays.
* The new mission replaces the old one only when the last item arrived (PX4 writes into the
  inactive storage and swaps), then ``MISSION_ACK ACCEPTED``.
* Download (``MISSION_REQUEST_LIST``), clear (``MISSION_CLEAR_ALL``), set current
  (``MISSION_SET_CURRENT``); mission, fence and rally types are stored apart.

Faults: ``reject_result`` answers every ``MISSION_COUNT`` with that MISSION_ACK code (NO_SPACE,
DENIED ...); ``drop_link_after_items`` cuts the link after that many items of an upload.
"""

from __future__ import annotations

import enum
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from groundstation.sim.px4_items import NOT_IN_MISSION, StoredItem, int32, items_crc, parse_item
from groundstation.sim.transport import DIALECT as mav
from groundstation.sim.transport import MavlinkEndpoint

__all__ = ["MissionFaults", "Px4MissionManager", "StoredItem", "TransferState"]

#: Wall seconds between repeated item requests, and before an idle transfer is abandoned (PX4).
RETRY_TIMEOUT_S = 0.25
PROTOCOL_TIMEOUT_S = 5.0

#: Items PX4 SITL can store per mission type (its dataman file; measured: 10,001 is NO_SPACE).
MAX_ITEMS = {mav.MAV_MISSION_TYPE_MISSION: 10000, mav.MAV_MISSION_TYPE_FENCE: 64, mav.MAV_MISSION_TYPE_RALLY: 8}
#: Wall seconds per item PX4's navigator takes to check a new mission; until then Mission mode is
#: "currently not available" to an armed vehicle (a 5,000-item mission: half a second).
CHECK_S_PER_ITEM = 1e-4
class TransferState(enum.Enum):
    IDLE = "idle"
    GETLIST = "receiving"   # a GCS uploads to us
    SENDLIST = "sending"    # a GCS downloads from us


@dataclass
class MissionFaults:
    """Mission-protocol faults of the mock (change at any time)."""

    reject_result: int | None = None          # e.g. MAV_MISSION_NO_SPACE or MAV_MISSION_DENIED
    drop_link_after_items: int | None = None  # cut the link after this many items of an upload
    drop_link_s: float = 10.0


@dataclass
class _Transfer:
    state: TransferState = TransferState.IDLE
    mission_type: int = mav.MAV_MISSION_TYPE_MISSION
    partner: tuple[int, int] = (0, 0)
    seq: int = 0
    count: int = 0
    current_seq: int = -1
    items: list[StoredItem] | None = None
    last_sent: float = 0.0
    last_recv: float = 0.0


StatusText = Callable[[int, str], None]


class Px4MissionManager:
    """The mission protocol of one mock PX4 on one endpoint."""

    def __init__(self, endpoint: MavlinkEndpoint, statustext: StatusText,
                 faults: MissionFaults | None = None,
                 on_replaced: Callable[[int, bool], None] | None = None,
                 on_set_current: Callable[[int], None] | None = None) -> None:
        self.endpoint = endpoint
        self.faults = faults or MissionFaults()
        self.stored: dict[int, list[StoredItem]] = {t: [] for t in MAX_ITEMS}
        self.crc: dict[int, int] = {t: 0 for t in MAX_ITEMS}
        self.current_seq = 0
        self.int_mode = False
        self.uploads_accepted = 0
        self.retry_timeout_s = RETRY_TIMEOUT_S
        self.protocol_timeout_s = PROTOCOL_TIMEOUT_S
        self._tx = _Transfer()
        self._statustext = statustext
        self._on_replaced = on_replaced or (lambda seq, changed: None)
        self._checked_at = 0.0
        self._on_set_current = on_set_current or (lambda seq: None)

    # -- public view -------------------------------------------------------------------
    @property
    def mission(self) -> list[StoredItem]:
        return self.stored[mav.MAV_MISSION_TYPE_MISSION]

    @property
    def state(self) -> TransferState:
        return self._tx.state

    def set_current(self, seq: int) -> None:
        self.current_seq = seq

    def checked(self) -> bool:
        """PX4's navigator has checked the mission stored last (a moment after a large upload)."""
        return time.monotonic() >= self._checked_at

    # -- plumbing -----------------------------------------------------------------------
    @property
    def _mav(self) -> Any:
        return self.endpoint.mav

    def _mine(self, msg: Any) -> bool:
        return msg.target_system == self._mav.srcSystem and msg.target_component in (
            self._mav.srcComponent, mav.MAV_COMP_ID_MISSIONPLANNER, mav.MAV_COMP_ID_ALL)

    @staticmethod
    def _src(msg: Any) -> tuple[int, int]:
        return msg.get_srcSystem(), msg.get_srcComponent()

    def _ack(self, to: tuple[int, int], result: int, mission_type: int | None = None) -> None:
        mtype = self._tx.mission_type if mission_type is None else mission_type
        self.endpoint.send(self._mav.mission_ack_encode(to[0], to[1], result, mtype))

    def _idle(self) -> None:
        self._tx.state = TransferState.IDLE

    def handle(self, msg: Any) -> bool:
        """Handle a mission-protocol message; False when it is not one."""
        handler = self._HANDLERS.get(msg.get_type())
        if handler is None:
            return False
        if self._mine(msg):
            handler(self, msg)
        return True

    def tick(self) -> None:
        """Repeat a lost request, abandon a stalled transfer (call often, wall clock)."""
        tx, now = self._tx, time.monotonic()
        if tx.state == TransferState.GETLIST and tx.last_sent and now - tx.last_sent > self.retry_timeout_s:
            self._request(tx.seq)
        elif tx.state != TransferState.IDLE and tx.last_recv and now - tx.last_recv > self.protocol_timeout_s:
            self._statustext(mav.MAV_SEVERITY_CRITICAL, "Operation timeout")
            self._idle()

    # -- upload (GCS -> vehicle) ----------------------------------------------------------
    def _on_count(self, msg: Any) -> None:
        tx, src = self._tx, self._src(msg)
        tx.last_recv = time.monotonic()
        if tx.state == TransferState.GETLIST:
            self._count_while_receiving(msg, src)
        elif tx.state == TransferState.SENDLIST:
            self._statustext(mav.MAV_SEVERITY_CRITICAL, "WPM: IGN MISSION_COUNT: Busy")
            self._ack(src, mav.MAV_MISSION_ERROR)
        else:
            self._start_upload(msg, src)

    def _count_while_receiving(self, msg: Any, src: tuple[int, int]) -> None:
        if src != self._tx.partner:
            self._ack(src, mav.MAV_MISSION_ERROR)
        elif self._tx.seq == 0:
            self._request(0)  # our first request was lost
        else:
            self._statustext(mav.MAV_SEVERITY_CRITICAL, "WPM: REJ. CMD: Busy")
            self._ack(src, mav.MAV_MISSION_ERROR)

    def _start_upload(self, msg: Any, src: tuple[int, int]) -> None:
        tx = self._tx
        tx.partner, tx.mission_type = src, msg.mission_type
        if tx.mission_type not in MAX_ITEMS:
            self._ack(src, mav.MAV_MISSION_INVALID)
        elif self.faults.reject_result is not None:
            self._ack(src, self.faults.reject_result)
        elif msg.count > MAX_ITEMS[tx.mission_type]:
            self._ack(src, mav.MAV_MISSION_NO_SPACE)
        elif msg.count == 0:
            self._replace(tx.mission_type, [], 0)
            self._ack(src, mav.MAV_MISSION_ACCEPTED)
        else:
            tx.state, tx.seq, tx.count, tx.current_seq, tx.items = (
                TransferState.GETLIST, 0, msg.count, -1, [])
            self._request(0)

    def _request(self, seq: int) -> None:
        tx = self._tx
        tx.last_sent = time.monotonic()
        encode = self._mav.mission_request_int_encode if self.int_mode else self._mav.mission_request_encode
        self.endpoint.send(encode(tx.partner[0], tx.partner[1], seq, tx.mission_type))

    def _on_item(self, msg: Any) -> None:
        self.int_mode = msg.get_type() == "MISSION_ITEM_INT"
        tx, src = self._tx, self._src(msg)
        if src != tx.partner:
            self._statustext(mav.MAV_SEVERITY_CRITICAL, "REJ. MIS ITEM: partner id mismatch")
        elif msg.mission_type != tx.mission_type:
            self._ack(src, mav.MAV_MISSION_ERROR)
        elif tx.state == TransferState.GETLIST:
            self._receive_item(msg)
        elif tx.state == TransferState.IDLE:
            self._item_without_transfer(msg)
        else:
            self._statustext(mav.MAV_SEVERITY_CRITICAL, "IGN MISSION_ITEM: Busy")
            self._ack(src, mav.MAV_MISSION_ERROR)

    def _item_without_transfer(self, msg: Any) -> None:
        if self._tx.seq == msg.seq + 1:  # the GCS missed our final ACK
            self._ack(self._tx.partner, mav.MAV_MISSION_ACCEPTED)
        else:
            self._statustext(mav.MAV_SEVERITY_CRITICAL, "IGN MISSION_ITEM: No transfer")
            self._ack(self._tx.partner, mav.MAV_MISSION_ERROR)

    def _receive_item(self, msg: Any) -> None:
        tx = self._tx
        tx.last_recv = time.monotonic()
        if msg.seq != tx.seq:
            return
        item = parse_item(msg, self.int_mode)
        if isinstance(item, int):
            self._reject_item(item)
            return
        if tx.mission_type == mav.MAV_MISSION_TYPE_MISSION and item.command in NOT_IN_MISSION:
            self._ack(tx.partner, mav.MAV_MISSION_ERROR)
            self._idle()
            return
        self._store_item(msg, item)

    def _reject_item(self, result: int) -> None:
        self._statustext(mav.MAV_SEVERITY_CRITICAL, "IGN MISSION_ITEM: Invalid item")
        self._ack(self._tx.partner, result)
        self._idle()

    def _store_item(self, msg: Any, item: StoredItem) -> None:
        tx = self._tx
        assert tx.items is not None
        tx.items.append(item)
        if msg.current:
            tx.current_seq = msg.seq
        tx.seq = msg.seq + 1
        drop_after = self.faults.drop_link_after_items
        if drop_after is not None and tx.seq == drop_after:
            self.endpoint.drop_link(self.faults.drop_link_s)
        if tx.seq == tx.count:
            self._finish_upload()
        else:
            self._request(tx.seq)

    def _finish_upload(self) -> None:
        tx = self._tx
        assert tx.items is not None
        self._idle()
        self._replace(tx.mission_type, tx.items, self._current_after_upload(tx.items, tx.current_seq))
        self._ack(tx.partner, mav.MAV_MISSION_ACCEPTED)

    def _current_after_upload(self, items: list[StoredItem], flagged: int) -> int:
        """PX4 v1.16: the same mission again keeps the current item; a new one starts at the item flagged
        current, or (none flagged) keeps the current index, within the new mission."""
        if items_crc(items) == self.crc[mav.MAV_MISSION_TYPE_MISSION] and len(items) == len(self.mission):
            return self.current_seq
        if flagged >= 0:
            return flagged
        return min(max(self.current_seq, 0), len(items) - 1)

    def _replace(self, mission_type: int, items: list[StoredItem], current: int) -> None:
        changed = items_crc(items) != self.crc[mission_type] or len(items) != len(self.stored[mission_type])
        self.stored[mission_type] = list(items)
        self.crc[mission_type] = items_crc(items)
        if mission_type == mav.MAV_MISSION_TYPE_MISSION:
            self.current_seq = max(current, 0)
            self.uploads_accepted += 1
            self._checked_at = time.monotonic() + CHECK_S_PER_ITEM * len(items)
            self._on_replaced(self.current_seq, changed)

    def _on_ack(self, msg: Any) -> None:
        tx = self._tx
        if self._src(msg) != tx.partner:
            return
        if tx.state == TransferState.SENDLIST and msg.mission_type == tx.mission_type:
            tx.last_recv = time.monotonic()
            self._idle()
        elif tx.state == TransferState.GETLIST:
            self._ack_while_receiving(msg)

    def _ack_while_receiving(self, msg: Any) -> None:
        if msg.type == mav.MAV_MISSION_UNSUPPORTED:  # the GCS wants the other request flavour
            self.int_mode = not self.int_mode
            self._request(self._tx.seq)
        elif msg.type == mav.MAV_MISSION_OPERATION_CANCELLED:
            self._idle()

    # -- download (vehicle -> GCS) --------------------------------------------------------
    def _on_request_list(self, msg: Any) -> None:
        tx, src = self._tx, self._src(msg)
        if tx.state == TransferState.SENDLIST and tx.seq == tx.count:
            self._idle()  # the last download completed without its ACK
        resend = tx.state == TransferState.SENDLIST and msg.mission_type == tx.mission_type and src == tx.partner
        if tx.state != TransferState.IDLE and not resend:
            self._statustext(mav.MAV_SEVERITY_INFO, "Mission download request ignored, already active")
            return
        if msg.mission_type not in MAX_ITEMS:
            self._ack(src, mav.MAV_MISSION_INVALID, msg.mission_type)
            return
        tx.state, tx.mission_type, tx.partner, tx.seq = TransferState.SENDLIST, msg.mission_type, src, 0
        tx.count, tx.last_recv = len(self.stored[msg.mission_type]), time.monotonic()
        self.endpoint.send(self._mav.mission_count_encode(src[0], src[1], tx.count, tx.mission_type))

    def _on_request(self, msg: Any) -> None:
        self.int_mode = msg.get_type() == "MISSION_REQUEST_INT"
        tx, src = self._tx, self._src(msg)
        if src != tx.partner:
            self._statustext(mav.MAV_SEVERITY_CRITICAL, "WPM: REJ. CMD: partner id mismatch")
        elif tx.state == TransferState.SENDLIST and msg.mission_type == tx.mission_type:
            self._send_requested(msg.seq)
        elif tx.state == TransferState.GETLIST:
            self._statustext(mav.MAV_SEVERITY_CRITICAL, "WPM: REJ. CMD: Busy")
        # IDLE: silently ignored, as PX4 does

    def _send_requested(self, seq: int) -> None:
        tx = self._tx
        tx.last_recv = time.monotonic()
        if seq == tx.seq and seq < tx.count:
            tx.seq += 1
        elif seq != tx.seq - 1:
            self._idle()
            self._ack(tx.partner, mav.MAV_MISSION_ERROR)
            self._statustext(mav.MAV_SEVERITY_CRITICAL, "WPM: REJ. CMD: Req. WP was unexpected")
            return
        self._send_item(seq)

    def _send_item(self, seq: int) -> None:
        tx = self._tx
        item = self.stored[tx.mission_type][seq]
        current = int(tx.mission_type == mav.MAV_MISSION_TYPE_MISSION and seq == self.current_seq)
        x, y = item.x, item.y
        if self.int_mode:
            scale = 1e7 if item.is_global else 1.0
            x, y = int32(x * scale), int32(y * scale)
            encode = self._mav.mission_item_int_encode
        else:
            encode = self._mav.mission_item_encode
        self.endpoint.send(encode(tx.partner[0], tx.partner[1], seq, item.frame(self.int_mode), item.command,
                                  current, int(item.autocontinue), item.param1, item.param2, item.param3,
                                  item.param4, x, y, item.z, tx.mission_type))

    # -- clear, set current ----------------------------------------------------------------
    def _on_clear_all(self, msg: Any) -> None:
        if self._tx.state != TransferState.IDLE:
            self._statustext(mav.MAV_SEVERITY_CRITICAL, "WPM: IGN CLEAR CMD: Busy")
            return
        self._tx.mission_type = msg.mission_type
        types = list(MAX_ITEMS) if msg.mission_type == mav.MAV_MISSION_TYPE_ALL else [msg.mission_type]
        for mission_type in types:
            if mission_type in MAX_ITEMS:
                self._replace(mission_type, [], 0)
        self._ack(self._src(msg), mav.MAV_MISSION_ACCEPTED, msg.mission_type)

    def _on_set_current_msg(self, msg: Any) -> None:
        if self._tx.state != TransferState.IDLE:
            self._statustext(mav.MAV_SEVERITY_CRITICAL, "WPM: IGN WP CURR CMD: Busy")
        elif msg.seq < len(self.mission):
            self.current_seq = msg.seq
            self._on_set_current(msg.seq)
        else:
            self._statustext(mav.MAV_SEVERITY_CRITICAL, "WPM: WP CURR CMD: Not in list")

    _HANDLERS: dict[str, Callable[[Px4MissionManager, Any], None]] = {
        "MISSION_COUNT": _on_count,
        "MISSION_ITEM": _on_item,
        "MISSION_ITEM_INT": _on_item,
        "MISSION_ACK": _on_ack,
        "MISSION_REQUEST_LIST": _on_request_list,
        "MISSION_REQUEST": _on_request,
        "MISSION_REQUEST_INT": _on_request,
        "MISSION_CLEAR_ALL": _on_clear_all,
        "MISSION_SET_CURRENT": _on_set_current_msg,
    }
