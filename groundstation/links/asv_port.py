"""What the ASV link's parts need of the link: :class:`AsvPort`, and the :class:`Mailbox` they wait on.

The link (:class:`groundstation.links.asv.AsvLink`) owns the socket and the receive path; its parts
(:mod:`~groundstation.links.asv_transfer`, :mod:`~groundstation.links.asv_params`,
:mod:`~groundstation.links.asv_signing`, :mod:`~groundstation.links.asv_telemetry`) take it as this
protocol (each part extends it with what else it uses), so an arrow points from the link to its parts
and never back: the parts import this module, never the link's.
"""

from __future__ import annotations

import asyncio
from contextlib import AbstractContextManager
from typing import Any, Protocol

from groundstation.links.asv_config import AsvLinkConfig

Message = Any  # a pymavlink MAVLink_message


class Mailbox:
    """Messages of some types, queued for one waiting coroutine."""

    def __init__(self, kinds: frozenset[str]) -> None:
        self.kinds = kinds
        self.queue: asyncio.Queue[Message] = asyncio.Queue()

    async def get(self, timeout_s: float) -> Message | None:
        try:
            return await asyncio.wait_for(self.queue.get(), timeout_s)
        except TimeoutError:
            return None


class AsvPort(Protocol):
    """The link as its parts see it: who it talks to, its send path and its mailboxes."""

    vehicle_id: str
    config: AsvLinkConfig

    def _target(self) -> tuple[int, int]:
        """The boat's (system, component)."""

    def _send(self, msg: Message) -> None: ...

    def _mailbox(self, *kinds: str) -> AbstractContextManager[Mailbox]:
        """Queue the messages of ``kinds`` that arrive while the context is open."""

    def _require_vehicle(self, what: str) -> None:
        """Raise LinkError (saying ``what`` could not be done) unless a boat was heard."""

    def recent_status(self, within_s: float = 2.0, max_severity: int = 7) -> list[str]:
        """The boat's STATUSTEXTs of the last ``within_s`` seconds."""
