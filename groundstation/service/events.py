"""The in-process event bus that fans messages out to WebSocket clients.

A message is ``{"type": ..., "data": {...}, "seq": n}``, encoded to JSON once per publish.
Each subscriber owns a bounded queue; a subscriber too slow to keep up loses its oldest
*telemetry* messages (:data:`LOSSY`: vehicle states, progress, spray, detections; the next one
replaces them), counted in ``dropped``, instead of slowing everyone else down. Alerts, events,
missions and plans are never dropped for telemetry: an operator on a slow link must still see the
failsafe (only a subscriber holding a whole queue of them unread loses its oldest).
"""

from __future__ import annotations

import asyncio
import json
import math
from collections import deque
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from dataclasses import dataclass, field
from typing import Any

MESSAGE_TYPES = ("hello", "vehicle", "progress", "detection", "plan", "event", "alert", "spray", "mission")
#: What a slow subscriber may lose: messages the next one of their kind supersedes.
LOSSY = frozenset({"vehicle", "progress", "detection", "spray"})


def _clean(value: Any) -> Any:
    """JSON-safe: NaN / inf become null (browsers' JSON.parse refuses NaN)."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    return value


def encode(kind: str, data: dict[str, Any], seq: int) -> str:
    return json.dumps({"type": kind, "seq": seq, "data": _clean(data)}, allow_nan=False, default=str)


@dataclass(eq=False)
class Subscription:
    """One subscriber's queue (at most ``size`` messages): :meth:`get` the next, in publish order."""

    size: int
    dropped: int = 0
    messages: deque[tuple[bool, str]] = field(default_factory=deque)       # (lossy, text)
    _ready: asyncio.Event = field(default_factory=asyncio.Event)

    def put(self, text: str, lossy: bool) -> None:
        if len(self.messages) >= self.size:
            self._drop_one()
        self.messages.append((lossy, text))
        self._ready.set()

    def _drop_one(self) -> None:
        self.dropped += 1
        for i, (lossy, _) in enumerate(self.messages):
            if lossy:
                del self.messages[i]
                return
        self.messages.popleft()              # a whole queue of alerts unread: the oldest goes

    async def get(self) -> str:
        while not self.messages:
            self._ready.clear()
            await self._ready.wait()
        return self.messages.popleft()[1]


class EventBus:
    def __init__(self, queue_size: int = 2048) -> None:
        self.queue_size = queue_size
        self._subs: set[Subscription] = set()
        self._seq = 0

    @property
    def subscribers(self) -> int:
        return len(self._subs)

    def publish(self, kind: str, data: dict[str, Any]) -> int:
        """Queue a message for every subscriber; never blocks. Returns its sequence number."""
        if kind not in MESSAGE_TYPES:
            raise ValueError(f"unknown message type {kind!r}; known: {MESSAGE_TYPES}")
        self._seq += 1
        text = encode(kind, data, self._seq)
        for sub in self._subs:
            sub.put(text, kind in LOSSY)
        return self._seq

    @asynccontextmanager
    async def subscribe(self) -> AsyncIterator[Subscription]:
        sub = Subscription(self.queue_size)
        self._subs.add(sub)
        try:
            yield sub
        finally:
            self._subs.discard(sub)
