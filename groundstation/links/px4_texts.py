"""The vehicle's STATUSTEXT messages, kept with their arrival time so a refusal quotes only its own reason.

PX4 sends the reason for a refusal (``Arming denied: ...``, ``IGN MISSION_ITEM: Invalid item``) just
AFTER the COMMAND_ACK / MISSION_ACK. :meth:`StatusTexts.reason` therefore waits briefly for texts that
arrive after the command was sent, and never returns an older one.
"""

from __future__ import annotations

import asyncio
import time
from collections import deque
from dataclasses import dataclass

#: MAV_SEVERITY_WARNING: texts at this severity or worse are preferred as a refusal's reason.
_WARNING = 3


@dataclass(frozen=True)
class Text:
    at: float        # time.monotonic() on arrival
    severity: int    # MAVSDK StatusTextType: 0 debug .. 3 warning .. 7 emergency
    text: str


class StatusTexts:
    """The last ``keep`` texts; :meth:`reason` waits for the ones that belong to a refusal."""

    def __init__(self, keep: int = 50) -> None:
        self._texts: deque[Text] = deque(maxlen=keep)
        self._arrived = asyncio.Event()

    def add(self, text: str, severity: int = 0) -> None:
        self._texts.append(Text(time.monotonic(), int(severity), text.strip()))
        self._arrived.set()
        self._arrived = asyncio.Event()

    def since(self, mark: float) -> list[Text]:
        return [t for t in self._texts if t.at >= mark]

    def latest(self, within_s: float) -> str:
        recent = self.since(time.monotonic() - within_s)
        return recent[-1].text if recent else ""

    async def reason(self, mark: float, wait_s: float = 1.5, gap_s: float = 0.2) -> str:
        """The texts that arrived after ``mark`` (when the command was sent), waiting up to ``wait_s`` for the
        first and ``gap_s`` for any that follow it; warnings and worse first; '' when none came."""
        deadline = time.monotonic() + wait_s
        while not self.since(mark) and time.monotonic() < deadline:
            await self._wait(deadline - time.monotonic())
        while self.since(mark):
            count = len(self.since(mark))
            await self._wait(gap_s)
            if len(self.since(mark)) == count:
                break
        texts = self.since(mark)
        serious = [t for t in texts if t.severity >= _WARNING]  # MAVSDK: WARNING = 3 .. EMERGENCY = 7
        chosen = list(dict.fromkeys(t.text for t in (serious or texts) if t.text))
        return " / ".join(chosen[:3])

    async def _wait(self, timeout_s: float) -> None:
        try:
            await asyncio.wait_for(self._arrived.wait(), max(timeout_s, 0.0))
        except TimeoutError:
            pass
