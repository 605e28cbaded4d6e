"""Stopping tasks for good: cancel, await, and cancel again a task that swallowed the cancel.

On Python 3.11 ``asyncio.wait_for`` swallows a cancel that lands in the same loop turn as what it awaits
completes (the result is returned instead; fixed in 3.12), which a busy or briefly blocked loop makes likely;
a task looping on such waits then carries on as if nothing was asked, outlives its owner and writes to a
closed store. :func:`cancel_and_wait` repeats the cancel until the task
ends or the time is up, and retrieves what each task ended with, so nothing is reported as "never retrieved".
"""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Iterable
from typing import Any

log = logging.getLogger(__name__)

#: How often a cancel is repeated while a task has not ended (s).
RECANCEL_S = 0.5


async def cancel_and_wait(tasks: Iterable[asyncio.Task[Any]], timeout_s: float) -> set[asyncio.Task[Any]]:
    """Cancel ``tasks`` and wait up to ``timeout_s`` for them to end, cancelling again every
    :data:`RECANCEL_S`; the tasks still running then are returned (and said, once, in the log).
    A task that had ended with an exception is logged with it."""
    tasks = set(tasks)
    pending = {t for t in tasks if not t.done()}
    loop = asyncio.get_running_loop()
    deadline = loop.time() + timeout_s
    while pending:
        left = deadline - loop.time()
        if left <= 0:
            break
        for task in pending:
            task.cancel()
        _, pending = await asyncio.wait(pending, timeout=min(left, RECANCEL_S))
    for task in pending:
        log.warning("%s did not stop within %.0f s", task.get_name(), timeout_s)
    for task in tasks - pending:
        if not task.cancelled() and task.exception() is not None:
            log.warning("%s had ended with %r", task.get_name(), task.exception())
    return pending
