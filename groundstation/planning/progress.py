"""Progress of long planning work (pure core side): ``report`` is a no-op unless a sink is installed.

The planners call :func:`report` from their long loops; the shell decides whether and how to
show it by installing a callback for the duration of a call::

    >>> seen = []
    >>> with sink(lambda stage, done, total: seen.append((stage, done, total))):
    ...     report("ASV loop 1/2", 10, 100)
    >>> report("nobody listens")  # no sink: nothing happens
    >>> seen
    [('ASV loop 1/2', 10, 100)]

The sink lives in a :mod:`contextvars` variable, so threads and asyncio tasks each see their
own (a thread started inside ``with sink(...)`` does not inherit it unless run in a copied
context). The callback is called synchronously and should be cheap; rate limiting (how often
a line is printed) belongs to the callback, though :func:`report` itself costs one context
variable lookup when nothing is installed. Nothing here does I/O.
"""

from __future__ import annotations

import contextvars
from collections.abc import Callable, Iterator
from contextlib import contextmanager

#: A progress callback: (stage, done, total); done / total are None when not counted.
Sink = Callable[[str, "int | None", "int | None"], None]

_SINK: contextvars.ContextVar[Sink | None] = contextvars.ContextVar("groundstation_planning_progress", default=None)


def report(stage: str, done: int | None = None, total: int | None = None) -> None:
    """Tell the installed sink (if any) that ``stage`` has ``done`` of ``total`` units of work behind it."""
    callback = _SINK.get()
    if callback is not None:
        callback(stage, done, total)


def active() -> bool:
    """True when a sink is installed (lets a caller skip computing an expensive progress figure)."""
    return _SINK.get() is not None


@contextmanager
def sink(callback: Sink) -> Iterator[None]:
    """Install ``callback`` as the progress sink of this context (thread / task) for the ``with`` block."""
    token = _SINK.set(callback)
    try:
        yield
    finally:
        _SINK.reset(token)


__all__ = ["Sink", "active", "report", "sink"]
