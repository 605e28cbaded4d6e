"""Planning progress on stderr (shell side of :mod:`groundstation.planning.progress`).

``with stderr_progress(): plan(...)`` prints ``planning: <stage> <done>/<total>`` lines, but only once
the work has lasted ``after_s`` seconds (a quick plan stays silent): the first report of each stage,
then at most one every ``min_interval_s`` seconds within that stage (reports in between are dropped).
"""

from __future__ import annotations

import math
import os
import sys
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import TextIO

from groundstation.errors import InputError
from groundstation.planning import progress


class _Throttle:
    """Formats and rate-limits progress reports into lines for ``write``."""

    def __init__(self, write: Callable[[str], None], min_interval_s: float, after_s: float,
                 clock: Callable[[], float]) -> None:
        self._write, self._min_interval_s, self._clock = write, min_interval_s, clock
        self._quiet_until = clock() + after_s
        self._last_line_at = float("-inf")
        self._stage: str | None = None
        self._lock = threading.Lock()

    def __call__(self, stage: str, done: int | None, total: int | None) -> None:
        now = self._clock()
        if now < self._quiet_until:
            return
        with self._lock:  # a new stage always gets its line; counts within a stage at most every interval
            if stage == self._stage and now - self._last_line_at < self._min_interval_s:
                return
            self._last_line_at, self._stage = now, stage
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
def stderr_progress(min_interval_s: float = 2.0, after_s: float | None = None, stream: TextIO | None = None,
                    clock: Callable[[], float] = time.monotonic) -> Iterator[None]:
    """Show the planners' progress reports on ``stream`` (default stderr) while the block runs.

    ``after_s`` defaults to ``$GROUNDSTATION_PROGRESS_AFTER_S`` or :data:`QUIET_S` (0: report from the start).
    """
    out = stream
    if after_s is None:
        after_s = _after_s_from_env()

    def write(line: str) -> None:
        target = out if out is not None else sys.stderr
        print(line, file=target, flush=True)

    with progress.sink(_Throttle(write, min_interval_s, after_s, clock)):
        yield


#: Seconds of work before the first progress line (a quick plan stays silent).
QUIET_S = 3.0


def _after_s_from_env() -> float:
    raw = os.environ.get("GROUNDSTATION_PROGRESS_AFTER_S", "")
    try:
        value = float(raw) if raw.strip() else QUIET_S
    except ValueError:
        raise InputError(f"GROUNDSTATION_PROGRESS_AFTER_S={raw!r} is not a number of seconds; "
                         "set it to e.g. 0 (progress from the start) or unset it") from None
    if not (value >= 0 and math.isfinite(value)):
        raise InputError(f"GROUNDSTATION_PROGRESS_AFTER_S={raw!r} must be >= 0 seconds")
    return value

