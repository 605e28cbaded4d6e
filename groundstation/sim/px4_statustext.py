"""STATUSTEXT as PX4 v1.16 sends it: the text ends in a tab (not its preflight health reports), in
50-byte chunks of one id; while a command is being answered the texts wait until its COMMAND_ACK has
gone out (PX4 sends the reason of a refusal after the ACK)."""

from __future__ import annotations

import logging

from groundstation.sim.transport import MavlinkEndpoint

log = logging.getLogger(__name__)


class Px4StatusTexts:
    """The STATUSTEXTs of one mock PX4; ``sent`` keeps every text, without the tab."""

    def __init__(self, endpoint: MavlinkEndpoint, vehicle_id: str) -> None:
        self.endpoint = endpoint
        self.vehicle_id = vehicle_id
        self.sent: list[str] = []
        self._held: list[tuple[int, str, bool]] | None = None
        self._text_id = 0

    def send(self, severity: int, text: str, tab: bool = True) -> None:
        self.sent.append(text)
        log.debug("%s: %s", self.vehicle_id, text)
        if self._held is not None:
            self._held.append((severity, text, tab))
            return
        self._text_id = self._text_id % 65535 + 1
        raw = (text + "\t" if tab else text).encode()
        for chunk_seq, start in enumerate(range(0, len(raw), 50)):
            self.endpoint.send(self.endpoint.mav.statustext_encode(severity, raw[start:start + 50], self._text_id,
                                                                   chunk_seq))

    def hold(self) -> None:
        """Keep the texts back (a command is being answered)."""
        self._held = []

    def release(self) -> None:
        held, self._held = self._held or [], None
        for severity, text, tab in held:
            self.send(severity, text, tab)
