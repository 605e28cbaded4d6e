"""The ASV link: an ArduPilot Rover boat (ArduRover 4.5.7 as a motor boat) over MAVLink 2 / UDP, with pymavlink.

The link is split by protocol part:

* :mod:`~groundstation.links.asv_wire` - modes, result names, item comparison, the spacing and servo checks;
* :mod:`~groundstation.links.asv_transfer` - mission transfers over :mod:`groundstation.protocol.mission`;
* :mod:`~groundstation.links.asv_params` - parameters: servo functions, the GCS failsafe;
* :mod:`~groundstation.links.asv_commands` - commands (COMMAND_LONG / ACK, waiting out a starting boat);
* :mod:`~groundstation.links.asv_telemetry` - telemetry and the progress of this mission;
* :mod:`~groundstation.links.asv_signing` - MAVLink 2 signing (verify first, vehicle time, persisted state);
* this module - the socket, the receive path, commands and the loop's life cycle; the parts take it as
  a protocol (:class:`~groundstation.links.asv_port.AsvPort`) and never import it.

What ArduRover does and the link allows for (tests/sitl/test_ardurover.py shows each):
item 0 is replaced by the real home; DO items download in frame 0 (the verify ignores a DO item's
frame); arming is refused until the EKF uses GPS ("Arm: Gyros not healthy" ...), so :meth:`AsvLink.arm`
can wait (``arm_wait_s``) and quotes the refusals; at the end of the mission the boat stays armed in
AUTO, so the link brings it to HOLD and disarms it (``on_complete = "hold_disarm"``) or says it hands it
over (``"handover"``).

Address binding (:class:`~groundstation.links.asv_endpoint.AddressBinding`): the link answers only the
address the boat was first heard from; others claiming its system id are dropped and counted.
Without signing a spoofer heard *first* wins: sign the link.
"""

from __future__ import annotations

import asyncio
import collections
import contextlib
import dataclasses
import logging
import time
from collections.abc import AsyncIterator, Callable, Iterator
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from groundstation.errors import CommandDenied, LinkError, LinkTimeout
from groundstation.links import asv_commands, asv_params, asv_telemetry
from groundstation.links.asv_endpoint import AddressBinding, Endpoint
from groundstation.links.asv_config import LINK_TRANSITIONS, Address, AsvLinkConfig, LinkState, TransferState
from groundstation.links.asv_params import GcsFailsafe
from groundstation.links.asv_port import Mailbox
from groundstation.links.asv_signing import SigningStore, install_key, key_from_passphrase
from groundstation.links.asv_telemetry import MissionProgress
from groundstation.links.asv_transfer import RetransmitTimer, clear_mission, download_items, upload_verified
from groundstation.links.asv_wire import MODE_NAMES, ROVER_MODES, Message, check_mission, same_item, short_legs
from groundstation.model import NAN, GeoPoint, MavCmd, Mission, MissionItem, VehicleState
from groundstation.protocol.mission import is_mission_type

__all__ = ["AsvLink", "AsvLinkConfig", "GcsFailsafe", "LinkState", "MissionProgress", "RetransmitTimer", "ROVER_MODES",
           "TransferState", "key_from_passphrase", "same_item", "short_legs"]

log = logging.getLogger(__name__)

_SIGNING_SAVE_S = 2.0


class AsvLink:
    """:class:`~groundstation.links.base.VehicleLink` for an ArduPilot Rover boat (ROAZ II)."""

    kind = "asv"

    def __init__(self, vehicle_id: str = "asv1", config: AsvLinkConfig | None = None) -> None:
        self.vehicle_id = vehicle_id
        self.config = config or AsvLinkConfig()
        self.state = LinkState.CLOSED
        self.transfer_state = TransferState.IDLE
        self.target_system: int | None = self.config.target_system
        self.params: dict[str, float] = {}
        self.gcs_failsafe: GcsFailsafe | None = None   # None: not read (yet); .off: the dashboard's warning
        self.progress = MissionProgress()
        self.finish_note = ""                          # what the link did when the loop ended
        self.finished = asyncio.Event()
        self.binding = AddressBinding(vehicle_id)    # the boat's address; packets from others: spoofed
        self.vehicle_time_us = 0                       # the boat's SYSTEM_TIME.time_unix_usec, last seen
        self.servo_pwm: dict[int, int] = {}
        self.telemetry_messages = 0
        self.status_texts: collections.deque[tuple[float, int, str]] = collections.deque(maxlen=40)
        self.snapshot = VehicleState(vehicle_id=vehicle_id, kind="asv", time_s=time.time(), link_ok=False)
        self._endpoint: Endpoint | None = None
        self._store = SigningStore(self.config.signing_state_file) if self.config.signing_state_file else None
        self._mailboxes: list[Mailbox] = []
        self._listeners: list[asyncio.Queue[VehicleState]] = []
        self._tasks: list[asyncio.Task[None]] = []
        self._heard = asyncio.Event()
        self._mission_lock = asyncio.Lock()
        self._command_lock = asyncio.Lock()
        self._last_heartbeat = 0.0
        self._rto = RetransmitTimer(self.config.initial_rto_s, self.config.min_rto_s, self.config.max_rto_s)
        self._handlers: dict[str, Callable[[Message], dict[str, Any]]] = {
            "HEARTBEAT": self._on_heartbeat, "GLOBAL_POSITION_INT": asv_telemetry.on_position,
            "ATTITUDE": asv_telemetry.on_attitude, "VFR_HUD": asv_telemetry.on_hud,
            "SYS_STATUS": asv_telemetry.on_sys_status, "BATTERY_STATUS": asv_telemetry.on_battery,
            "MISSION_CURRENT": self._on_mission_current, "MISSION_ITEM_REACHED": self._on_item_reached,
            "SERVO_OUTPUT_RAW": self._on_servos, "STATUSTEXT": self._on_statustext,
            "SYSTEM_TIME": self._on_system_time,
        }

    # ---------------------------------------------------------------- lifecycle

    @property
    def local_address(self) -> Address:
        if self._endpoint is None or self._endpoint.transport is None:
            raise LinkError("the ASV link is not open: call open() or connect() first")
        return self._endpoint.transport.get_extra_info("sockname")[:2]  # type: ignore[no-any-return]

    @property
    def signing_stats(self) -> dict[str, int]:
        """Signed packets taken (``good``) and packets refused: ``unsigned``, ``bad_signature``, ``replayed``,
        ``stale``; all 0 on an unsigned link. ``spoofed``: packets from a second address claiming the boat."""
        counts = self._endpoint.mav.counters.as_dict() if self._endpoint else dict.fromkeys(
            ("good", "unsigned", "bad_signature", "replayed", "stale"), 0)
        return {**counts, "spoofed": self.binding.spoofed}

    @property
    def last_heartbeat(self) -> float:
        """When (``time.monotonic()``) the boat's last HEARTBEAT came, 0.0 before the first: its mode and arming
        are only as fresh as this (the other telemetry comes more often)."""
        return self._last_heartbeat

    @property
    def signing_timestamp(self) -> int:
        return int(self._endpoint.mav.signing.timestamp) if self._endpoint else 0

    def _set_state(self, new: LinkState) -> None:
        if new is self.state:
            return
        if new not in LINK_TRANSITIONS[self.state]:
            raise LinkError(f"ASV link {self.vehicle_id}: cannot go from {self.state.value} to {new.value}")
        log.info("%s link %s -> %s", self.vehicle_id, self.state.value, new.value)
        self.state = new

    async def open(self) -> Address:
        """Bind the UDP socket (port 0 picks a free one) and start heartbeats; returns the local address."""
        if self.state is not LinkState.CLOSED:
            return self.local_address
        loop = asyncio.get_running_loop()
        source = (self.config.source_system, self.config.source_component)
        try:
            _, endpoint = await loop.create_datagram_endpoint(
                lambda: Endpoint(self._on_message, source), local_addr=self.config.listen)
        except OSError as exc:
            raise LinkError(f"cannot listen for {self.vehicle_id} on UDP {self.config.listen}: {exc}; "
                            "pick a free port or stop the program using it") from exc
        self._endpoint = endpoint
        endpoint.peer = self.config.remote
        if self.config.signing_key is not None:
            self._start_signing(self.config.signing_key)
        self._set_state(LinkState.OPEN)
        self._tasks = [asyncio.create_task(self._heartbeat_loop()), asyncio.create_task(self._watchdog())]
        return self.local_address

    def _start_signing(self, key: bytes) -> None:
        assert self._endpoint is not None
        self._endpoint.mav.start_signing(key, self.config.signing_link_id)
        if self._store is not None:
            self._store.load(self._endpoint.mav)

    async def connect(self, timeout_s: float = 30.0) -> None:
        """Wait for the boat's heartbeat, then read (and if configured set) its GCS failsafe."""
        await self.open()
        try:
            await asyncio.wait_for(self._heard.wait(), timeout_s)
        except TimeoutError:
            raise LinkTimeout(f"no heartbeat from {self.vehicle_id} on UDP {self.local_address} within "
                              f"{timeout_s:g} s: check the boat is on, its telemetry goes to this port"
                              + (" and its signing key matches" if self._signing else ""),
                              result="NO_HEARTBEAT") from None
        if self.config.check_failsafe:
            await self.check_gcs_failsafe()

    async def check_gcs_failsafe(self) -> GcsFailsafe:
        """Read the GCS failsafe (set it first when ``set_gcs_failsafe_s`` says so); warn when it is off."""
        if self.config.set_gcs_failsafe_s is not None:
            self.gcs_failsafe = await asv_params.enable_gcs_failsafe(self, self.config.set_gcs_failsafe_s)
        else:
            self.gcs_failsafe = await asv_params.read_gcs_failsafe(self)
        level = logging.WARNING if self.gcs_failsafe.off else logging.INFO
        log.log(level, "%s: %s", self.vehicle_id, self.gcs_failsafe.describe())
        return self.gcs_failsafe

    async def close(self) -> None:
        for task in self._tasks:
            task.cancel()
        await asyncio.gather(*self._tasks, return_exceptions=True)
        self._tasks = []
        self._save_signing()
        if self._endpoint and self._endpoint.transport:
            self._endpoint.transport.close()
            await asyncio.sleep(0)               # the socket closes on the next loop pass: the port is free after
        self._endpoint = None
        if self.state is not LinkState.CLOSED:
            self._set_state(LinkState.CLOSED)

    async def __aenter__(self) -> AsvLink:
        await self.open()
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.close()

    @property
    def _signing(self) -> bool:
        return self._endpoint is not None and self._endpoint.mav.signing.secret_key is not None

    def _save_signing(self) -> None:
        if self._store is not None and self._endpoint is not None and self._signing:
            try:
                self._store.save(self._endpoint.mav)
            except OSError as exc:
                log.error("%s: cannot save the signing state to %s: %s (replays of older packets would be "
                          "accepted after a restart)", self.vehicle_id, self._store.path, exc)

    async def _heartbeat_loop(self) -> None:
        last_save = time.monotonic()
        while True:
            self._send(mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID,
                                                          0, 0, mavlink.MAV_STATE_ACTIVE, 3))
            if time.monotonic() - last_save >= _SIGNING_SAVE_S:
                self._save_signing()
                last_save = time.monotonic()
            await asyncio.sleep(self.config.heartbeat_interval_s)

    async def _watchdog(self) -> None:
        while True:
            await asyncio.sleep(min(0.5, self.config.heartbeat_timeout_s / 4))
            stale = time.monotonic() - self._last_heartbeat > self.config.heartbeat_timeout_s
            if stale and self.state is LinkState.CONNECTED:
                self._set_state(LinkState.LOST)
                self._publish({"link_ok": False})

    # ---------------------------------------------------------------- receive path

    def _send(self, msg: Message) -> None:
        if self._endpoint is not None:
            self._endpoint.send(msg)

    def _target(self) -> tuple[int, int]:
        return (self.target_system or 1, self.config.target_component)

    def _from_vehicle(self, msg: Message) -> bool:
        src = msg.get_srcSystem()
        if self.target_system is None and msg.get_type() == "HEARTBEAT" and msg.type != mavlink.MAV_TYPE_GCS:
            self.target_system = src
        return bool(src == self.target_system and msg.get_srcComponent() == self.config.target_component)

    def _bound_to(self, msg: Message, addr: Address) -> bool:
        silent = time.monotonic() - self._last_heartbeat > self.config.heartbeat_timeout_s
        return self.binding.accept(msg, addr, silent)

    def _on_message(self, msg: Message, addr: Address) -> None:
        if not self._from_vehicle(msg) or not self._bound_to(msg, addr):
            return
        if self._endpoint is not None:
            self._endpoint.peer = addr
        kind = msg.get_type()
        for box in self._mailboxes:
            if kind in box.kinds:
                box.queue.put_nowait(msg)
        handler = self._handlers.get(kind)
        if handler is not None:
            self.telemetry_messages += 1
            self._publish(handler(msg))

    def _publish(self, changes: dict[str, Any]) -> None:
        if not changes:
            return
        self.snapshot = dataclasses.replace(self.snapshot, time_s=time.time(), **changes)
        for queue in self._listeners:
            if queue.full():
                queue.get_nowait()
            queue.put_nowait(self.snapshot)

    def _on_heartbeat(self, msg: Message) -> dict[str, Any]:
        self._last_heartbeat = time.monotonic()
        if self.state in (LinkState.OPEN, LinkState.LOST):
            self._set_state(LinkState.CONNECTED)
        self._heard.set()
        return {"mode": MODE_NAMES.get(msg.custom_mode, f"MODE_{msg.custom_mode}"), "link_ok": True,
                "armed": bool(msg.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)}

    def _on_statustext(self, msg: Message) -> dict[str, Any]:
        text = msg.text.decode(errors="replace") if isinstance(msg.text, bytes) else str(msg.text)
        text = text.rstrip("\x00")
        self.status_texts.append((time.monotonic(), int(msg.severity), text))
        if self.progress.on_text(text):
            self._loop_complete()
            return {"mission_current": self.progress.count}
        return {}

    def recent_status(self, within_s: float = 2.0, max_severity: int = mavlink.MAV_SEVERITY_DEBUG) -> list[str]:
        """The vehicle's STATUSTEXT messages of the last ``within_s`` seconds, at most ``max_severity``."""
        now = time.monotonic()
        return [text for t, sev, text in self.status_texts if now - t <= within_s and sev <= max_severity]

    def vehicle_says(self, within_s: float = 10.0) -> str:
        """The boat's latest warning (else latest STATUSTEXT) of the last ``within_s`` seconds ('' when none)."""
        texts = self.recent_status(within_s, asv_commands.REASON_SEVERITY) or self.recent_status(within_s)
        return texts[-1] if texts else ""

    def _on_servos(self, msg: Message) -> dict[str, Any]:
        self.servo_pwm = {ch: int(getattr(msg, f"servo{ch}_raw", 0)) for ch in range(1, 17)}
        return {"sprayer_on": self.servo_pwm.get(self.config.pump_servo, 0) > 1500}

    def _on_system_time(self, msg: Message) -> dict[str, Any]:
        self.vehicle_time_us = int(msg.time_unix_usec)
        if self._endpoint is not None:
            self._endpoint.mav.follow_vehicle_time(self.vehicle_time_us)
        return {}

    def _on_mission_current(self, msg: Message) -> dict[str, Any]:
        """Progress; from this mission's COMPLETE on ``mission_current`` reads its item count (see the docs)."""
        if self.progress.on_current(msg):
            self._loop_complete()
        changes = asv_telemetry.on_mission_current(msg)
        if self.progress.complete:
            changes["mission_current"] = self.progress.count
        return changes

    def _on_item_reached(self, msg: Message) -> dict[str, Any]:
        self.progress.on_reached(msg)
        return {}

    @contextlib.contextmanager
    def _mailbox(self, *kinds: str) -> Iterator[Mailbox]:
        box = Mailbox(frozenset(kinds))
        self._mailboxes.append(box)
        try:
            yield box
        finally:
            self._mailboxes.remove(box)

    def _for_us(self, msg: Message) -> bool:
        target = getattr(msg, "target_system", 0)
        return bool(target in (0, self.config.source_system) and is_mission_type(msg))

    async def states(self) -> AsyncIterator[VehicleState]:  # type: ignore[override]
        """Every telemetry update as a :class:`VehicleState` (a slow reader skips to the newest)."""
        queue: asyncio.Queue[VehicleState] = asyncio.Queue(maxsize=64)
        self._listeners.append(queue)
        try:
            while True:
                yield await queue.get()
        finally:
            self._listeners.remove(queue)

    # ---------------------------------------------------------------- mission transfer

    def _require_vehicle(self, what: str) -> None:
        if self.state is LinkState.CLOSED or self.target_system is None:
            raise LinkError(f"cannot {what}: {self.vehicle_id} is not connected; call connect() first")

    async def upload_mission(self, mission: Mission) -> None:
        """Check (spacing, servo channels), upload (home as seq 0) and verify by download; raise on any failure."""
        self.transfer_state = TransferState.VALIDATING
        try:
            check_mission(mission, self.config.min_wp_spacing_m)
            self._require_vehicle("upload a mission")
            await asv_params.check_servo_channels(self, mission)
            async with self._mission_lock:
                await upload_verified(self, mission)
        except BaseException:
            self.transfer_state = TransferState.FAILED
            raise
        self.transfer_state = TransferState.DONE
        self.progress = MissionProgress.of(mission)
        self.finish_note = ""
        self.finished = asyncio.Event()

    async def download_mission(self) -> Mission:
        """The mission the boat holds now (its home from seq 0)."""
        self._require_vehicle("download the mission")
        async with self._mission_lock:
            self.transfer_state = TransferState.DOWNLOADING
            try:
                items: tuple[MissionItem, ...] = await download_items(self)
            except BaseException:
                self.transfer_state = TransferState.FAILED
                raise
            self.transfer_state = TransferState.DONE
        home = GeoPoint(items[0].lat_deg, items[0].lon_deg, items[0].alt_m) if items else GeoPoint(NAN, NAN)
        return Mission(vehicle_id=self.vehicle_id, kind="asv", home=home, items=tuple(items[1:]))

    async def clear_mission(self) -> None:
        """MISSION_CLEAR_ALL until the vehicle acknowledges it."""
        await clear_mission(self)

    # ---------------------------------------------------------------- commands

    async def command(self, command: int, *params: float) -> None:
        """``COMMAND_LONG`` with retries until a ``COMMAND_ACK``; raise unless ACCEPTED (:mod:`asv_commands`)."""
        await asv_commands.send_command(self, command, *params)

    async def set_mode(self, mode: str) -> None:
        """Rover mode by name (MANUAL, HOLD, AUTO, GUIDED, RTL ...) with DO_SET_MODE."""
        if mode not in ROVER_MODES:
            raise LinkError(f"unknown Rover mode {mode!r}; use one of {', '.join(sorted(ROVER_MODES))}")
        await self.command(MavCmd.DO_SET_MODE, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, ROVER_MODES[mode])

    async def arm(self, wait_s: float | None = None) -> None:
        """Arm, retried ``boot_wait_s`` while the boat is starting ("Arm: Gyros not healthy" ...), or any refusal
        ``wait_s`` (default ``arm_wait_s``); then :class:`CommandDenied` quoting the boat's reasons."""
        wait = self.config.arm_wait_s if wait_s is None else wait_s
        await asv_commands.while_starting(self, lambda: self.command(MavCmd.COMPONENT_ARM_DISARM, 1), wait,
                                          booting_too=wait_s is None)

    async def disarm(self) -> None:
        await self.command(MavCmd.COMPONENT_ARM_DISARM, 0)

    async def takeoff(self, altitude_m: float) -> None:
        raise CommandDenied(f"{self.vehicle_id} is a boat: it cannot take off; start its mission instead",
                            result="UNSUPPORTED")

    async def start_mission(self) -> None:
        """AUTO, arm (waiting up to ``arm_wait_s`` for the EKF), MISSION_START: the boat starts at item 1."""
        await asv_commands.while_starting(self, lambda: self.set_mode("AUTO"), 0.0, booting_too=True)  # EKF starting
        if not self.snapshot.armed:
            await self.arm()
        await self.command(MavCmd.MISSION_START, 0, 0)   # progress counts from the boat's first ACTIVE on

    async def pause(self) -> None:
        await self.set_mode("HOLD")

    async def resume(self) -> None:
        """Back to AUTO: ArduPilot continues toward the current item (MIS_RESTART 0)."""
        await self.set_mode("AUTO")

    async def return_to_launch(self) -> None:
        await self.set_mode("RTL")

    async def abort(self) -> None:
        """Stop now: HOLD (thrusters stop, the boat drifts)."""
        await self.set_mode("HOLD")

    async def set_servo(self, channel: int, pwm_us: int) -> None:
        """DO_SET_SERVO: e.g. the sprinkler pump (on > 1500 us) or its aim (only on a channel with no function)."""
        await self.command(MavCmd.DO_SET_SERVO, channel, pwm_us)

    # ---------------------------------------------------------------- the loop's end

    def _loop_complete(self) -> None:
        self._tasks.append(asyncio.create_task(self._finish_loop()))

    async def _finish_loop(self) -> None:
        await asv_telemetry.finish_loop(self)

    # ---------------------------------------------------------------- signing

    async def install_signing_key(self, key: bytes, timeout_s: float = 5.0) -> None:
        """SETUP_SIGNING: give the boat ``key`` (timestamp from its clock), then sign this link with it
        (:func:`~groundstation.links.asv_signing.install_key`)."""
        await install_key(self, key, timeout_s)
