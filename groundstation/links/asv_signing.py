"""MAVLink 2 signing for the ASV link: verify first, then store; timestamps from the vehicle; persisted state.

MAVLink 2 signing (https://mavlink.io/en/guide/message_signing.html) appends a 48-bit timestamp
(10 us units since 2015-01-01) and a 48-bit SHA-256 signature to each packet. A receiver keeps the
highest timestamp it accepted per stream (link id, system, component) and refuses anything not
newer: that is the replay protection. Three things here differ from pymavlink 2.4.50's own codec:

* **Verify first, then store.** pymavlink's ``MAVLink.check_signature`` stores the packet's timestamp
  for its stream *before* it compares the signature, so one forged packet with timestamp 2^48 - 1
  on the vehicle's stream makes every later genuine packet "old" and the link deaf for ever.
  :class:`VerifyFirstMAVLink` checks the signature (constant time) first and touches no state for a
  packet that fails it, as the MAVLink C library (and so ArduPilot) does.
* **Timestamps from the vehicle.** Our outgoing timestamp starts from the persisted state (or 0), not
  from the wall clock, and follows the vehicle: every good packet's timestamp and every signed
  ``SYSTEM_TIME`` move it forward (:meth:`VerifyFirstMAVLink.follow_vehicle_time`). ArduPilot SITL
  under ``--speed 4`` runs its clock ahead of the wall clock (71 s after 25 s); a ground station
  signing with wall-clock time is then refused as more than 60 s old.
* **Replay protection across a restart.** :class:`SigningStore` saves our timestamp and every
  stream's last accepted timestamp to a JSON file; a restarted link refuses packets recorded before.

Counters (:class:`SigningCounters`) tell unsigned, badly signed, replayed and stale packets apart.
"""

from __future__ import annotations

import contextlib
import hashlib
import hmac
import json
import os
import re
import tempfile
from dataclasses import asdict, dataclass
from pathlib import Path
import logging
import time
from typing import Any, Protocol

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from groundstation.errors import CommandDenied, InputError, LinkError, LinkTimeout
from groundstation.links.asv_port import AsvPort
from groundstation.model import VehicleState

log = logging.getLogger(__name__)

#: 2015-01-01T00:00:00Z, the signing epoch, in Unix seconds.
SIGNING_EPOCH_UNIX_S = 1420070400
#: A new stream may start at most this far (60 s, in 10 us units) behind our timestamp.
NEW_STREAM_WINDOW = 6_000_000
KEY_BYTES = 32


def key_from_passphrase(passphrase: str) -> bytes:
    """The 32-byte signing key MAVProxy's ``signing setup PASSPHRASE`` gives a vehicle (SHA-256)."""
    return hashlib.sha256(passphrase.encode()).digest()


def parse_key(text: str | bytes, where: str) -> bytes:
    """A signing key from 64 hex digits (spaces and a ``0x`` allowed) or 32 raw bytes."""
    if isinstance(text, bytes) and len(text) == KEY_BYTES:
        return text
    digits = re.sub(r"\s+", "", text.decode(errors="replace") if isinstance(text, bytes) else text)
    digits = digits.removeprefix("0x")
    try:
        key = bytes.fromhex(digits)
    except ValueError:
        key = b""
    if len(key) != KEY_BYTES:
        raise InputError(f"the MAVLink 2 signing key in {where} is not 64 hex digits (32 bytes): write the "
                         "vehicle's key as hex, e.g. the output of `python -c \"import hashlib; "
                         "print(hashlib.sha256(b'PASSPHRASE').hexdigest())\"`")
    return key


def load_signing_key(key_hex: str | None, key_file: str | os.PathLike[str] | None) -> bytes | None:
    """The key of one vehicle's config: ``signing_key`` (hex) or ``signing_key_file``; None when neither."""
    if key_hex and key_file:
        raise InputError("give a vehicle signing_key or signing_key_file, not both")
    if key_hex:
        return parse_key(key_hex, "signing_key")
    if key_file:
        path = Path(key_file).expanduser()
        try:
            return parse_key(path.read_bytes().strip(), str(path))
        except OSError as exc:
            raise InputError(f"cannot read the signing key file {path}: {exc.strerror}; check the path "
                             "and that the service may read it") from exc
    return None


def unix_us_to_signing(time_unix_us: int) -> int:
    """A Unix time in microseconds as a signing timestamp (10 us units since 2015-01-01)."""
    return max(0, time_unix_us // 10 - SIGNING_EPOCH_UNIX_S * 100_000)


@dataclass
class SigningCounters:
    """Packets the signed link took and refused, by reason (the dashboard shows them)."""

    good: int = 0
    unsigned: int = 0
    bad_signature: int = 0
    replayed: int = 0          # a timestamp not newer than its stream's last accepted one
    stale: int = 0             # a new stream more than 60 s behind our timestamp

    def as_dict(self) -> dict[str, int]:
        return asdict(self)


class VerifyFirstMAVLink(mavlink.MAVLink):  # type: ignore[misc]
    """pymavlink's codec with a ``check_signature`` that verifies before it stores (see the module)."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.counters = SigningCounters()
        self._refused_signed = False

    def check_signature(self, msgbuf: bytearray, srcSystem: int, srcComponent: int) -> bool:  # noqa: N803
        key = self.signing.secret_key
        if not hmac.compare_digest(hashlib.sha256(key + bytes(msgbuf[:-6])).digest()[:6], bytes(msgbuf[-6:])):
            return self._refuse("bad_signature")
        tlow, thigh = self.mav_sign_unpacker.unpack(msgbuf[-12:-6])
        timestamp = tlow + (thigh << 32)
        stream = (msgbuf[-13], srcSystem, srcComponent)
        last = self.signing.stream_timestamps.get(stream)
        if last is not None and timestamp <= last:
            return self._refuse("replayed")
        if last is None and timestamp + NEW_STREAM_WINDOW < self.signing.timestamp:
            return self._refuse("stale")
        self.signing.stream_timestamps[stream] = timestamp
        self.signing.timestamp = max(self.signing.timestamp, timestamp)
        self.counters.good += 1
        return True

    def _refuse(self, reason: str) -> bool:
        setattr(self.counters, reason, getattr(self.counters, reason) + 1)
        self._refused_signed = True
        return False

    def refuse_unsigned(self, _mav: Any, _msg_id: int) -> bool:
        """pymavlink's ``allow_unsigned_callback``: it is called for unsigned *and* refused signed packets."""
        if self._refused_signed:
            self._refused_signed = False
        else:
            self.counters.unsigned += 1
        return False

    def follow_vehicle_time(self, time_unix_us: int) -> None:
        """Move our timestamp up to the vehicle's clock (from its signed SYSTEM_TIME); never back."""
        if self.signing.secret_key is not None and time_unix_us > 0:
            self.signing.timestamp = max(self.signing.timestamp, unix_us_to_signing(time_unix_us))

    def start_signing(self, key: bytes, link_id: int, timestamp: int = 0) -> None:
        """Sign everything sent with ``key``; refuse (and count) unsigned and badly signed packets."""
        if len(key) != KEY_BYTES:
            raise LinkError(f"the MAVLink 2 signing key must be 32 bytes, got {len(key)}")
        self.signing.secret_key = key
        self.signing.sign_outgoing = True
        self.signing.link_id = link_id
        self.signing.timestamp = max(self.signing.timestamp, timestamp)
        self.signing.allow_unsigned_callback = self.refuse_unsigned

    def stop_signing(self) -> None:
        self.signing.secret_key = None
        self.signing.sign_outgoing = False
        self.signing.allow_unsigned_callback = None


def setup_signing_message(target: tuple[int, int], key: bytes, timestamp: int) -> Any:
    """``SETUP_SIGNING`` (256): give the vehicle ``key``, its signing clock starting at ``timestamp``.

    An all-zero key with timestamp 0 turns the vehicle's signing off. ArduPilot refuses it while armed
    ("ERROR: Won't setup signing when armed") and sends no ACK: the next signed heartbeat is the answer.
    """
    return mavlink.MAVLink_setup_signing_message(target[0], target[1], list(key), timestamp)


class SigningStore:
    """Our signing timestamp and each stream's last accepted one, kept in a JSON file across restarts."""

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path).expanduser()
        self._saved: tuple[int, tuple[tuple[Any, int], ...]] | None = None

    def load(self, mav: VerifyFirstMAVLink) -> None:
        """Restore into ``mav``'s signing state; a missing file is a first start."""
        try:
            data = json.loads(self.path.read_text())
        except FileNotFoundError:
            return
        except (OSError, ValueError) as exc:
            raise LinkError(f"cannot read the signing state {self.path}: {exc}; delete it only if you accept "
                            "that packets recorded before this start could be replayed once") from exc
        streams = {(int(s[0]), int(s[1]), int(s[2])): int(s[3]) for s in data.get("streams", [])}
        mav.signing.stream_timestamps.update(streams)
        mav.signing.timestamp = max([mav.signing.timestamp, int(data.get("timestamp", 0)), *streams.values()])

    def save(self, mav: VerifyFirstMAVLink) -> bool:
        """Write the state when it changed (atomically); True when written."""
        streams = tuple(sorted(mav.signing.stream_timestamps.items()))
        state = (int(mav.signing.timestamp), streams)
        if state == self._saved:
            return False
        payload = {"timestamp": state[0], "streams": [[*k, v] for k, v in streams]}
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=self.path.parent, prefix=self.path.name, suffix=".tmp")
        try:
            with os.fdopen(fd, "w") as out:
                json.dump(payload, out)
                out.flush()
                os.fsync(out.fileno())
            os.replace(tmp, self.path)
        except BaseException:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
            raise
        self._saved = state
        return True


class _Codec(Protocol):
    @property
    def mav(self) -> VerifyFirstMAVLink: ...


class SigningPort(AsvPort, Protocol):
    """What SETUP_SIGNING needs of the link: its codec, the boat's state and clock, and to start signing."""

    snapshot: VehicleState
    vehicle_time_us: int

    @property
    def _endpoint(self) -> _Codec | None: ...

    def _start_signing(self, key: bytes) -> None: ...


async def install_key(link: SigningPort, key: bytes, timeout_s: float = 5.0) -> None:
    """SETUP_SIGNING: give the boat ``key`` (timestamp from its own clock), then sign this link with it.

    Send it over a trusted link (USB / SERIAL0, or a link already signed with the old key). Refused while
    armed. Done when a correctly signed heartbeat arrives."""
    link._require_vehicle("set up signing")
    if link.snapshot.armed:
        raise CommandDenied(f"{link.vehicle_id} is armed: ArduPilot won't set up signing when armed; "
                            "disarm it first", result="DENIED")
    assert link._endpoint is not None
    mav = link._endpoint.mav
    start = max(mav.signing.timestamp, unix_us_to_signing(link.vehicle_time_us))
    message = setup_signing_message(link._target(), key, start)
    with link._mailbox("HEARTBEAT") as box:
        link._send(message)
        link._start_signing(key)
        mav.signing.timestamp = max(mav.signing.timestamp, start)
        deadline = time.monotonic() + timeout_s
        while (left := deadline - time.monotonic()) > 0:
            beat = await box.get(min(left, 1.0))
            if beat is not None and getattr(beat, "_signed", False):
                log.info("%s: signing set up (SETUP_SIGNING), the boat signs with the new key", link.vehicle_id)
                return
            mav.stop_signing()
            link._send(message)
            mav.start_signing(key, link.config.signing_link_id)
    raise LinkTimeout(f"{link.vehicle_id} sent no heartbeat signed with the new key within {timeout_s:g} s of "
                      "SETUP_SIGNING: send it over the vehicle's USB / SERIAL0 link, disarmed", result="TIMEOUT")


def signing_options(key_hex: str | None, key_file: str | None) -> dict[str, Any]:
    """``AsvLinkConfig`` fields from a vehicle's ``signing_key`` / ``signing_key_file`` (state kept beside the file)."""
    key = load_signing_key(key_hex, key_file)
    if key is None:
        return {}
    state = f"{Path(key_file).expanduser()}.state.json" if key_file else None
    if state is None:
        log.warning("signing_key given inline: the signing timestamps are not kept across restarts (a packet "
                    "recorded before a restart could be replayed once after it); use signing_key_file")
    return {"signing_key": key, "signing_state_file": state}
