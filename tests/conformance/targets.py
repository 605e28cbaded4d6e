"""The conformance suite's targets: what a probe needs to know of the autopilot under test."""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field

from probes import Gcs

SPEED = 4.0
#: Leixoes, as tests/conftest.py's SITL_HOME: both targets start here.
SITL_HOME = (41.1770, -8.7150)


@dataclass
class Target:
    """One autopilot under test: where its API link sends, its system id, what it said while starting."""

    name: str
    api_port: int
    sysid: int
    home: tuple[float, float] = SITL_HOME
    startup_texts: list[str] = field(default_factory=list)

    @property
    def url(self) -> str:
        return f"udpin://0.0.0.0:{self.api_port}"

    def gcs(self) -> Gcs:
        gcs = Gcs(self.api_port, self.sysid)
        gcs.wait_heartbeat(30.0)
        return gcs


class StartupListener:
    """A heartbeating ground station on the API port while the autopilot starts (a thread)."""

    def __init__(self, port: int, sysid: int) -> None:
        self.gcs = Gcs(port, sysid)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            self.gcs.recv(0.1)

    def stop(self, settle_s: float) -> list[str]:
        """Keep listening ``settle_s`` more seconds, then close; the texts heard."""
        time.sleep(settle_s)
        self._stop.set()
        self._thread.join(5.0)
        self.gcs.close()
        return list(self.gcs.texts)
