"""An attacker's MAVLink 2 tools for the signing tests: packets packed with any key, timestamp and identity,
and a UDP socket that sends them and keeps what comes back. pymavlink does the packing (a real codec)."""

from __future__ import annotations

import asyncio
from dataclasses import dataclass, field
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

#: The largest 48-bit signing timestamp: a stream that stored it would refuse every later packet.
MAX_TIMESTAMP = 2**48 - 1
WRONG_KEY = bytes(range(100, 132))


def pack(msg: Any, src_system: int, src_component: int, key: bytes | None = None, timestamp: int = 0,
         link_id: int = 0) -> bytes:
    """``msg`` as a datagram from (``src_system``, ``src_component``); signed with ``key`` at ``timestamp`` if given."""
    codec = mavlink.MAVLink(None, src_system, src_component)
    if key is not None:
        codec.signing.secret_key = key
        codec.signing.sign_outgoing = True
        codec.signing.link_id = link_id
        codec.signing.timestamp = timestamp
    return bytes(msg.pack(codec))


@dataclass
class Spoofer(asyncio.DatagramProtocol):
    """A UDP socket on 127.0.0.1 that sends forged packets and records every message it receives."""

    received: list[Any] = field(default_factory=list)
    transport: asyncio.DatagramTransport | None = None

    def __post_init__(self) -> None:
        self._codec = mavlink.MAVLink(None)
        self._codec.robust_parsing = True

    async def open(self) -> Spoofer:
        loop = asyncio.get_running_loop()
        await loop.create_datagram_endpoint(lambda: self, local_addr=("127.0.0.1", 0))
        return self

    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        self.transport = transport  # type: ignore[assignment]

    def datagram_received(self, data: bytes, addr: tuple[str, int]) -> None:
        self.received.extend(m for m in self._codec.parse_buffer(data) or () if m.get_type() != "BAD_DATA")

    def send(self, datagram: bytes, to: tuple[str, int]) -> None:
        assert self.transport is not None
        self.transport.sendto(datagram, to)

    def received_types(self) -> set[str]:
        return {m.get_type() for m in self.received}

    async def close(self) -> None:
        if self.transport is not None:
            self.transport.close()
            await asyncio.sleep(0)
