"""Planning progress on stderr (shell side of :mod:`groundstation.planning.progress`).

``with stderr_progress(): plan(...)`` prints ``planning: <stage> <done>/<total>`` lines, but only once
the work has lasted ``after_s`` seconds (a quick plan stays silent) and at most every
``min_interval_s`` seconds (reports in between are dropped).
"""

from __future__ import annotations

import sys
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import TextIO

from groundstation.planning import progress


class _Throttle:
    """Formats and rate-limits progress reports into lines for ``write``."""

    def __init__(self, write: Callable[[str], None], min_interval_s: float, after_s: float,
                 clock: Callable[[], float]) -> None:
        self._write, self._min_interval_s, self._clock = write, min_interval_s, clock
        self._quiet_until = clock() + after_s
        self._last_line_at = float("-inf")
        self._lock = threading.Lock()

    def __call__(self, stage: str, done: int | None, total: int | None) -> None:
        now = self._clock()
        if now < self._quiet_until or now - self._last_line_at < self._min_interval_s:
            return
        with self._lock:
            if now - self._last_line_at < self._min_interval_s:
                return
            self._last_line_at = now
        self._write(format_line(stage, done, total))


def format_line(stage: str, done: int | None, total: int | None) -> str:
    """``planning: <stage> <done>/<total>`` (or just the count, or just the stage).

    >>> format_line("ASV loop 3/12", 2000, 18000)
    'planning: ASV loop 3/12 2000/18000'
    >>> format_line("UAV sweep angles", None, None)
    'planning: UAV sweep angles'
    """
    if done is None:
        return f"planning: {stage}"
    return f"planning: {stage} {done}/{total}" if total is not None else f"planning: {stage} {done}"


@contextmanager
def stderr_progress(min_interval_s: float = 2.0, after_s: float = 3.0, stream: TextIO | None = None,
                    clock: Callable[[], float] = time.monotonic) -> Iterator[None]:
    """Show the planners' progress reports on ``stream`` (default stderr) while the block runs."""
    out = stream

    def write(line: str) -> None:
        target = out if out is not None else sys.stderr
        print(line, file=target, flush=True)

    with progress.sink(_Throttle(write, min_interval_s, after_s, clock)):
        yield
