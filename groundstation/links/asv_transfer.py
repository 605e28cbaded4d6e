"""The mission-transfer half of the ASV link: retransmission timer, the upload state machine, exchanges.

The MAVLink mission protocol itself - its messages, what each MISSION_ACK means, the sequencing of a
transfer - is :mod:`groundstation.protocol.mission`, shared with the mock ASV. This module is the
ground station's end of it, ArduPilot flavour:

* upload: ``MISSION_COUNT``, then each item the vehicle asks for (``MISSION_REQUEST_INT`` or, ArduPilot
  4.5.7 always, the legacy ``MISSION_REQUEST``) as ``MISSION_ITEM_INT``, until its ``MISSION_ACK``
  (:class:`~groundstation.protocol.mission.UploadAck` says what each one means here);
* download: ``MISSION_REQUEST_LIST``, then ``MISSION_REQUEST_INT`` per item into a
  :class:`~groundstation.protocol.mission.Receipt`, then our ``MISSION_ACK``;
* every message that needs an answer is re-sent after a retransmission timeout from the measured
  round trip (RFC 6298 style); a transfer fails with :class:`LinkTimeout` when nothing moves it
  forward for ``transfer_timeout_s``.

The functions take the link as a :class:`TransferPort` (its send path, mailboxes, target and timer);
they hold no state of their own beyond one transfer.
"""

from __future__ import annotations

import asyncio
import logging
import time
from collections.abc import Callable
from typing import Any, Protocol

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from groundstation.errors import LinkTimeout, MissionRejected
from groundstation.links.asv_config import TransferState
from groundstation.links.asv_port import AsvPort, Mailbox
from groundstation.links.asv_telemetry import MissionProgress
from groundstation.links.asv_wire import first_difference
from groundstation.model import Mission, MissionItem
from groundstation.protocol import mission as mp
from groundstation.protocol.mission_items import home_item, item_from_wire, item_to_wire

__all__ = ["Mailbox", "RetransmitTimer", "TransferPort", "TransferState", "Upload", "clear_mission",
           "download_items", "exchange", "rejected", "upload_verified"]

log = logging.getLogger(__name__)

Message = Any
rejected = mp.rejected


class RetransmitTimer:
    """Retransmission timeout from measured round trips (RFC 6298), clamped to [min, max].

    Each silent timeout stretches it by half; any progress of the transfer (or a fresh round-trip
    sample) brings it back to the measured value: losses on a radio link are not congestion.
    """

    def __init__(self, initial_s: float, min_s: float, max_s: float) -> None:
        self._base = initial_s
        self._min, self._max = min_s, max_s
        self._srtt: float | None = None
        self._rttvar = 0.0
        self._factor = 1.0

    @property
    def rto_s(self) -> float:
        return min(self._max, self._base * self._factor)

    def sample(self, rtt_s: float) -> None:
        if self._srtt is None:
            self._srtt, self._rttvar = rtt_s, rtt_s / 2
        else:
            self._rttvar = 0.75 * self._rttvar + 0.25 * abs(self._srtt - rtt_s)
            self._srtt = 0.875 * self._srtt + 0.125 * rtt_s
        self._base = min(self._max, max(self._min, self._srtt + 4 * self._rttvar))
        self._factor = 1.0

    def progress(self) -> None:
        self._factor = 1.0

    def backoff(self) -> None:
        self._factor = min(self._factor * 1.5, 32.0)


class TransferPort(AsvPort, Protocol):
    """What a mission transfer needs of the link."""

    transfer_state: TransferState
    progress: MissionProgress
    _rto: RetransmitTimer
    _mission_lock: asyncio.Lock

    def _for_us(self, msg: Message) -> bool: ...

    def _publish(self, changes: dict[str, Any]) -> None: ...


class Upload:
    """One mission upload (MISSION_COUNT, answer requests, final MISSION_ACK) with its state."""

    def __init__(self, link: TransferPort, items: tuple[MissionItem, ...]) -> None:
        self.link = link
        target = link._target()
        self.wire = [item_to_wire(item, seq, target) for seq, item in enumerate(items)]
        self.pending: Message = mp.count_message(target, len(items))
        self.highest_sent = -1
        self.sent_at = 0.0
        self.resent = False
        self.last_error: int | None = None

    async def run(self) -> bool | None:
        """True: ACCEPTED. False: an error ACK after the last item (ambiguous). None: silence after the last item."""
        link = self.link
        link.transfer_state = TransferState.SENDING_COUNT
        with link._mailbox(*mp.REQUESTS, "MISSION_ACK") as box:
            self._transmit(self.pending, resent=False)
            deadline = time.monotonic() + link.config.transfer_timeout_s
            while True:
                msg = await box.get(link._rto.rto_s)
                if msg is None:
                    still = self._on_silence(deadline)
                    if still is None:
                        return None
                    deadline = still
                    continue
                if not link._for_us(msg):
                    continue
                outcome = self._on_reply(msg)
                if outcome is not None:
                    return outcome
                if msg.get_type() in mp.REQUESTS:
                    deadline = time.monotonic() + link.config.transfer_timeout_s

    def _transmit(self, msg: Message, resent: bool) -> None:
        self.pending, self.sent_at, self.resent = msg, time.monotonic(), resent
        self.link._send(msg)

    def _on_silence(self, deadline: float) -> float | None:
        if time.monotonic() > deadline:
            if self.highest_sent == len(self.wire) - 1:
                return None  # the last item went out; its ACK may be lost: the verify decides
            self._cancel()
            check_deadline(self.link, deadline, f"upload (item {self.highest_sent + 1} of {len(self.wire)})")
        self.link._rto.backoff()
        self._transmit(self.pending, resent=True)
        return deadline

    def _on_reply(self, msg: Message) -> bool | None:
        if msg.get_type() in mp.REQUESTS:
            self._answer(msg.seq)
            return None
        meaning = mp.upload_ack(msg.type, last_item_sent=self.highest_sent == len(self.wire) - 1)
        if meaning is mp.UploadAck.DONE:
            return True
        if meaning is mp.UploadAck.EARLY:
            return None
        if meaning is mp.UploadAck.DUPLICATE:
            self._skip_ahead()
            return None
        if meaning is mp.UploadAck.AMBIGUOUS:
            self.last_error = int(msg.type)
            return False  # a refused last item, or ArduPilot's answer to it re-sent after a lost ACCEPTED
        raise mp.rejected(self.link.vehicle_id, msg.type,
                          f"upload (at item {max(self.highest_sent, 0)} of {len(self.wire)})")

    def _answer(self, seq: int) -> None:
        if not mp.in_sequence(seq, len(self.wire)):
            return
        if seq > self.highest_sent:
            if self.highest_sent >= 0 and not self.resent and seq == self.highest_sent + 1:
                self.link._rto.sample(time.monotonic() - self.sent_at)
            self.link._rto.progress()
            self.highest_sent = seq
            self.link.transfer_state = TransferState.SENDING_ITEMS
        self._transmit(self.wire[seq], resent=False)

    def _skip_ahead(self) -> None:
        """A re-sent item k was a duplicate: the vehicle has it and its request for k + 1 got lost.

        ArduPilot only re-requests after ``ARDUPILOT_REQUEST_RESEND_S`` (1 s); it accepts any item with the sequence number it
        expects, so send k + 1 now instead of waiting.
        """
        seq = self.pending.seq if self.pending.get_type() == "MISSION_ITEM_INT" else -1
        if self.resent and 0 <= seq < len(self.wire) - 1:
            self.highest_sent = max(self.highest_sent, seq + 1)
            self._transmit(self.wire[seq + 1], resent=True)

    def _cancel(self) -> None:
        self.link._send(mp.ack_message(self.link._target(), mavlink.MAV_MISSION_OPERATION_CANCELLED))



async def download_items(link: TransferPort) -> tuple[MissionItem, ...]:
    """Every item the vehicle holds, seq 0 (home) first."""
    with link._mailbox("MISSION_COUNT", *mp.ITEMS, "MISSION_ACK") as box:
        count_msg = await exchange(link, box, mp.request_list_message(link._target()),
                                   lambda m: m.get_type() == "MISSION_COUNT", "download (mission count)",
                                   stray_errors=STRAY_ERRORS)
        receipt = mp.Receipt(count_msg.count)
        while not receipt.complete:
            seq = receipt.next_seq
            reply = await exchange(link, box, mp.request_message(link._target(), seq), receipt.expects,
                                   f"download (item {seq} of {receipt.count})", stray_errors=STRAY_ERRORS)
            receipt.take(reply)
        link._send(mp.ack_message(link._target(), mp.ACCEPTED))
    return tuple(item_from_wire(msg) for msg in receipt.items)


#: Generic ``MAV_MISSION_ERROR`` ACKs a download step lets pass (asking again) before it takes one as a refusal.
#: ArduPilot (and the mock) answer a mission item that arrives outside an upload with that ACK: on a slow, lossy
#: link the upload's last item may be sent again just before its ACK arrives, and the vehicle's answer to the
#: copy reaches the verifying download that follows (seen at 60 ms latency, 10 % loss, on a busy machine).
STRAY_ERRORS = 3


async def exchange(link: TransferPort, box: Mailbox, request: Message, accept: Callable[[Message], bool],
                   what: str, stray_errors: int = 0) -> Message:
    """Send ``request`` until a message ``accept`` takes arrives; error ACKs and silence raise (up to
    ``stray_errors`` generic-error ACKs are taken as answers to an earlier transfer's stray copies: asked again)."""
    deadline = time.monotonic() + link.config.transfer_timeout_s
    sent_at = last_sent = time.monotonic()
    resent = False
    link._send(request)
    while True:
        msg = await box.get(max(0.0, last_sent + link._rto.rto_s - time.monotonic()))
        if msg is None:
            check_deadline(link, deadline, what)
            link._rto.backoff()
            link._send(request)
            last_sent, resent = time.monotonic(), True
            continue
        if not link._for_us(msg):
            continue
        if accept(msg):
            if not resent:
                link._rto.sample(time.monotonic() - sent_at)
            link._rto.progress()
            return msg
        if msg.get_type() == "MISSION_ACK" and msg.type != mp.ACCEPTED:
            if msg.type == mavlink.MAV_MISSION_ERROR and stray_errors > 0:
                stray_errors -= 1
                log.info("%s: a MISSION_ACK ERROR during %s (an answer to a stray copy of an earlier item?); "
                         "asking again", link.vehicle_id, what)
                check_deadline(link, deadline, what)
                link._send(request)
                last_sent, resent = time.monotonic(), True
                continue
            raise mp.rejected(link.vehicle_id, msg.type, what)


def check_deadline(link: TransferPort, deadline: float, what: str) -> None:
    if time.monotonic() > deadline:
        raise LinkTimeout(
            f"{link.vehicle_id} stopped answering during mission {what}: nothing for "
            f"{link.config.transfer_timeout_s:g} s. Check the radio link and retry; a vehicle that follows "
            "the MAVLink mission protocol keeps its previous mission after an unfinished upload "
            "(download it to be sure before starting)", result="TIMEOUT")


async def upload_verified(link: TransferPort, mission: Mission) -> None:
    """Upload (home as seq 0) and verify by download; raise on any difference.

    ArduRover answers NO_SPACE ("Only 0 items are supported") until its storage is up, ~1 s after boot: retried.
    """
    deadline = time.monotonic() + link.config.transfer_timeout_s
    while True:
        try:
            return await _upload_and_verify(link, mission)
        except MissionRejected as exc:
            booting = any("Only 0 items" in text for text in link.recent_status(2.0))
            if exc.result != "NO_SPACE" or not booting or time.monotonic() > deadline:
                raise
            log.info("%s is still starting (it stores 0 items yet): upload again in 1 s", link.vehicle_id)
        await asyncio.sleep(1.0)


async def _upload_and_verify(link: TransferPort, mission: Mission) -> None:
    upload = Upload(link, (home_item(mission.home),) + mission.items)
    acked = await upload.run()
    link.transfer_state = TransferState.VERIFYING
    held = await download_items(link)
    diff = first_difference(mission.items, held[1:])
    if diff is None:
        link._publish({"mission_count": len(mission.items)})
        return
    if acked is False and upload.last_error is not None:  # the vehicle really refused the last item
        raise mp.rejected(link.vehicle_id, upload.last_error,
                       f"upload (at item {len(mission.items)} of {len(mission.items)})")
    reason = "accepted" if acked else "did not confirm"
    raise MissionRejected(
        f"{link.vehicle_id} {reason} the upload but holds a different mission (first difference at item "
        f"{diff + 1} of {len(mission.items)}; it holds {len(held) - 1} items): the mission is NOT "
        "uploaded; retry, and do not start the boat before a successful upload", result="VERIFY_MISMATCH")


async def clear_mission(link: TransferPort) -> None:
    """MISSION_CLEAR_ALL until the vehicle acknowledges it."""
    link._require_vehicle("clear the mission")
    async with link._mission_lock:
        with link._mailbox("MISSION_ACK") as box:
            await exchange(link, box, mp.clear_all_message(link._target()), lambda m: m.type == mp.ACCEPTED, "clear")
    link._publish({"mission_count": 0})
    link.progress = MissionProgress()
