"""The MAVLink mission protocol (https://mavlink.io/en/services/mission.html), for both ends.

The ASV link (:mod:`groundstation.links.asv_transfer`) and the mock ASV
(:mod:`groundstation.sim.asv_mission`) build their messages, name and read their MISSION_ACKs and
sequence their transfers with this one module:

* **upload**: ``MISSION_COUNT`` -> the vehicle asks for each item in order with ``MISSION_REQUEST_INT``
  or (ArduPilot 4.5.7, always) the legacy ``MISSION_REQUEST``; both are answered with
  ``MISSION_ITEM_INT`` -> after the last item the vehicle's ``MISSION_ACK``.
* **download**: ``MISSION_REQUEST_LIST`` -> ``MISSION_COUNT`` -> a request per item -> the item ->
  the ground station's ``MISSION_ACK``. Item 0 is home on ArduPilot.
* **clear**: ``MISSION_CLEAR_ALL`` -> ``MISSION_ACK``.
* **sequencing** (:class:`Receipt`, the receiving end of either transfer): an item is taken only as
  the next one expected; any other is answered ``INVALID_SEQUENCE`` (ArduPilot: a duplicate, and it
  asks again), an item outside a transfer ``ERROR``, a second transfer meanwhile ``DENIED``.
* **what an ACK means to the uploader** (:func:`upload_ack`): ACCEPTED after the last item: done;
  INVALID_SEQUENCE: a duplicate, not an error; ERROR after the last item: ambiguous (a refused last
  item, or ArduPilot's answer to it re-sent after a lost ACCEPTED): a download decides; anything
  else: refused (:func:`rejected`), and the vehicle keeps its previous mission.
* **timeouts**: the sender re-sends after :data:`ITEM_TIMEOUT_S` (the spec's 250 ms; the link adapts
  it to the measured round trip); ArduPilot re-requests after :data:`ARDUPILOT_REQUEST_RESEND_S` and
  cancels a silent upload (``OPERATION_CANCELLED``) after :data:`ARDUPILOT_UPLOAD_TIMEOUT_S`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from enum import Enum

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from groundstation.errors import MissionRejected
from groundstation.protocol.mission_items import MISSION_TYPE, Message

REQUESTS = frozenset({"MISSION_REQUEST", "MISSION_REQUEST_INT"})
ITEMS = frozenset({"MISSION_ITEM_INT", "MISSION_ITEM"})
#: The spec's retransmission timeout for items and requests.
ITEM_TIMEOUT_S = 0.25
#: ArduPilot 4.5.7 re-requests an item after this long without it ...
ARDUPILOT_REQUEST_RESEND_S = 1.0
#: ... and cancels an upload that has been silent this long.
ARDUPILOT_UPLOAD_TIMEOUT_S = 8.0

ACCEPTED = int(mavlink.MAV_MISSION_ACCEPTED)

#: What the operator can do about each refusal.
RESULT_ADVICE = {
    "NO_SPACE": "the vehicle cannot store that many items: split the mission or raise its mission storage",
    "DENIED": "the vehicle refuses uploads now (another transfer in progress, or armed and busy): "
              "wait, or hold the vehicle, and retry",
    "OPERATION_CANCELLED": "the vehicle cancelled the transfer (it waited too long for an item): retry",
    "UNSUPPORTED": "the vehicle does not support one of the items: check commands and frames",
    "UNSUPPORTED_FRAME": "an item uses a frame the vehicle does not support: use GLOBAL(_RELATIVE_ALT)_INT",
    "INVALID_SEQUENCE": "the items arrived out of order: retry",
}


def result_name(code: int) -> str:
    """``MAV_MISSION_RESULT`` number -> short name, e.g. 4 -> ``NO_SPACE``."""
    entry = mavlink.enums["MAV_MISSION_RESULT"].get(code)
    return entry.name.removeprefix("MAV_MISSION_") if entry else f"RESULT_{code}"


def result_code(name: str) -> int:
    """Short name -> ``MAV_MISSION_RESULT`` number, e.g. ``NO_SPACE`` -> 4."""
    return int(getattr(mavlink, f"MAV_MISSION_{name}"))


def rejected(vehicle_id: str, code: int, what: str) -> MissionRejected:
    """The error for a refusing MISSION_ACK, with what to do about it."""
    name = result_name(code)
    advice = RESULT_ADVICE.get(name, "check the mission items and the vehicle's messages")
    return MissionRejected(f"{vehicle_id} rejected the mission {what}: {name}; {advice}. "
                           "The vehicle keeps its previous mission.", result=name)


# --------------------------------------------------------------------------- messages (target: system, component)


def count_message(target: tuple[int, int], count: int) -> Message:
    return mavlink.MAVLink_mission_count_message(target[0], target[1], count, MISSION_TYPE)


def request_message(target: tuple[int, int], seq: int, legacy: bool = False) -> Message:
    """``MISSION_REQUEST_INT`` for item ``seq`` (``legacy``: the old ``MISSION_REQUEST``)."""
    kind = mavlink.MAVLink_mission_request_message if legacy else mavlink.MAVLink_mission_request_int_message
    return kind(target[0], target[1], seq, MISSION_TYPE)


def request_list_message(target: tuple[int, int]) -> Message:
    return mavlink.MAVLink_mission_request_list_message(target[0], target[1], MISSION_TYPE)


def ack_message(target: tuple[int, int], result: int) -> Message:
    return mavlink.MAVLink_mission_ack_message(target[0], target[1], result, MISSION_TYPE)


def clear_all_message(target: tuple[int, int]) -> Message:
    return mavlink.MAVLink_mission_clear_all_message(target[0], target[1], MISSION_TYPE)


def sender(msg: Message) -> tuple[int, int]:
    """Who sent ``msg`` (system, component): where its answer goes."""
    return int(msg.get_srcSystem()), int(msg.get_srcComponent())


def is_mission_type(msg: Message) -> bool:
    """Whether ``msg`` is about the mission (not a fence or rally list); MAVLink 1 messages carry no type."""
    return bool(getattr(msg, "mission_type", MISSION_TYPE) == MISSION_TYPE)


# --------------------------------------------------------------------------- sequencing


def in_sequence(seq: int, count: int) -> bool:
    """Whether a request for item ``seq`` can be answered from ``count`` items."""
    return 0 <= seq < count


def item_with_seq(seq: int) -> Callable[[Message], bool]:
    """A test for the item answering a request for ``seq``."""
    return lambda m: m.get_type() in ITEMS and m.seq == seq


@dataclass
class Receipt:
    """The receiving end of a transfer: items 0 .. ``count`` - 1, each taken only as the next one."""

    count: int
    items: list[Message] = field(default_factory=list)

    @property
    def next_seq(self) -> int:
        return len(self.items)

    @property
    def complete(self) -> bool:
        return len(self.items) >= self.count

    def expects(self, msg: Message) -> bool:
        """Whether ``msg`` is the item to take next."""
        return not self.complete and item_with_seq(self.next_seq)(msg)

    def take(self, msg: Message) -> int:
        """Keep the item when it is the next one: ACCEPTED; else INVALID_SEQUENCE (nothing kept)."""
        if not self.expects(msg):
            return int(mavlink.MAV_MISSION_INVALID_SEQUENCE)
        self.items.append(msg)
        return ACCEPTED


class UploadAck(Enum):
    """What a MISSION_ACK during an upload means to the uploader."""

    DONE = "done"                # ACCEPTED after the last item
    EARLY = "early"              # ACCEPTED before the last item went out: not for this upload, ignored
    DUPLICATE = "duplicate"      # INVALID_SEQUENCE: a re-sent item the vehicle has; it asks for the next
    AMBIGUOUS = "ambiguous"      # ERROR after the last item: a download decides
    REFUSED = "refused"          # anything else: the upload failed, the vehicle keeps its mission


def upload_ack(result: int, last_item_sent: bool) -> UploadAck:
    if result == ACCEPTED:
        return UploadAck.DONE if last_item_sent else UploadAck.EARLY
    if result == mavlink.MAV_MISSION_INVALID_SEQUENCE:
        return UploadAck.DUPLICATE
    if result == mavlink.MAV_MISSION_ERROR and last_item_sent:
        return UploadAck.AMBIGUOUS
    return UploadAck.REFUSED
