"""service/stopping.py: a task that swallows a cancel is cancelled again until it ends; one that will not end
is reported and returned; what a task ended with is retrieved (never "never retrieved")."""

from __future__ import annotations

import asyncio
import gc
import logging
from typing import Any

import pytest

from groundstation.service.stopping import cancel_and_wait


async def _swallows_first_cancels(times: int, ended: list[str]) -> None:
    swallowed = 0
    while True:
        try:
            await asyncio.sleep(3600)
        except asyncio.CancelledError:
            swallowed += 1
            if swallowed > times or "let go" in ended:
                ended.append("cancelled")
                raise


async def test_a_swallowed_cancel_is_repeated() -> None:
    ended: list[str] = []
    task = asyncio.create_task(_swallows_first_cancels(2, ended), name="stubborn")
    await asyncio.sleep(0)
    stuck = await cancel_and_wait([task], timeout_s=30.0)
    assert stuck == set() and task.cancelled() and ended == ["cancelled"]


async def test_a_task_that_never_ends_is_named(caplog: pytest.LogCaptureFixture) -> None:
    ended: list[str] = []
    task = asyncio.create_task(_swallows_first_cancels(10**9, ended), name="never-ends")
    await asyncio.sleep(0)
    with caplog.at_level(logging.WARNING, logger="groundstation.service.stopping"):
        stuck = await cancel_and_wait([task], timeout_s=1.2)
    assert stuck == {task} and not task.done()
    assert "never-ends did not stop within 1 s" in caplog.text
    ended.append("let go")                  # the test leaves nothing running
    task.cancel()
    with pytest.raises(asyncio.CancelledError):
        await task


async def test_an_exception_is_retrieved_and_logged(caplog: pytest.LogCaptureFixture) -> None:
    loop = asyncio.get_running_loop()
    reported: list[dict[str, Any]] = []
    loop.set_exception_handler(lambda _loop, context: reported.append(context))
    try:
        async def fails() -> None:
            raise RuntimeError("the link broke")

        task = asyncio.create_task(fails(), name="failing")
        await asyncio.sleep(0.01)
        with caplog.at_level(logging.WARNING, logger="groundstation.service.stopping"):
            assert await cancel_and_wait([task], timeout_s=5.0) == set()
        assert "failing had ended with RuntimeError('the link broke')" in caplog.text
        del task
        gc.collect()
        assert not [c for c in reported if "never retrieved" in c.get("message", "")]
    finally:
        loop.set_exception_handler(None)
