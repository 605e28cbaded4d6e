"""The ASV link's UDP socket: MAVLink 2 with the verify-first signing codec (:mod:`asv_signing`)."""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Callable

from groundstation.links.asv_config import Address
from groundstation.links.asv_signing import VerifyFirstMAVLink
from groundstation.links.asv_wire import Message

log = logging.getLogger(__name__)


class Endpoint(asyncio.DatagramProtocol):
    """One UDP socket speaking MAVLink 2 with the verify-first codec; parsed messages go to ``on_message``."""

    def __init__(self, on_message: Callable[[Message, Address], None], source: tuple[int, int]) -> None:
        self.mav = VerifyFirstMAVLink(self, source[0], source[1])
        self.mav.robust_parsing = True
        self.on_message = on_message
        self.transport: asyncio.DatagramTransport | None = None
        self.peer: Address | None = None
        self.bad_packets = 0

    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        self.transport = transport  # type: ignore[assignment]

    def datagram_received(self, data: bytes, addr: Address) -> None:
        for msg in self.mav.parse_buffer(data) or ():
            if msg.get_type() == "BAD_DATA":
                self.bad_packets += 1
            else:
                self.on_message(msg, addr)

    def error_received(self, exc: Exception) -> None:  # ICMP port unreachable etc.: UDP has no link to lose
        log.debug("udp error: %s", exc)

    def write(self, buf: bytes) -> None:  # pymavlink calls this from MAVLink.send
        if self.transport is not None and self.peer is not None:
            self.transport.sendto(buf, self.peer)

    def send(self, msg: Message) -> None:
        self.mav.send(msg)


class AddressBinding:
    """The address the boat was first heard from; another address claiming it is refused and counted.

    A new address is taken only when the bound one has been silent (``silent``) and a heartbeat comes
    from the new one: a boat whose radio bridge restarted is found again, a spoofer talking alongside
    the boat never is.
    """

    def __init__(self, vehicle_id: str) -> None:
        self.vehicle_id = vehicle_id
        self.address: Address | None = None
        self.spoofed = 0

    def accept(self, msg: Message, addr: Address, silent: bool) -> bool:
        if self.address is None or addr == self.address:
            self.address = addr
            return True
        if silent and msg.get_type() == "HEARTBEAT":
            log.warning("%s: the boat's address %s:%d went silent; now answering %s:%d", self.vehicle_id,
                        *self.address, *addr)
            self.address = addr
            return True
        if self.spoofed % 100 == 0:
            log.warning("%s: packets from %s:%d claim to be system %d, already heard from %s:%d: ignored "
                        "(a spoofer, or a second boat with the same SYSID_THISMAV)", self.vehicle_id, *addr,
                        msg.get_srcSystem(), *self.address)
        self.spoofed += 1
        return False

