"""Run the app under uvicorn inside the current event loop (for ``serve``, the demo and tests).

Uvicorn's access and connection lines drop the query string (:class:`DropQueryStrings`): a
token or anything else put in a URL never reaches the log.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import socket
from collections.abc import AsyncIterator, Coroutine
from dataclasses import dataclass
from typing import Any, TypeVar

import uvicorn
from fastapi import FastAPI

from groundstation.errors import InputError

T = TypeVar("T")


def run_fast(main: Coroutine[Any, Any, T]) -> T:
    """``asyncio.run`` on uvloop when it is installed (the service's processes), else the default loop."""
    try:
        import uvloop
    except ImportError:
        return asyncio.run(main)
    with asyncio.Runner(loop_factory=uvloop.new_event_loop) as runner:
        return runner.run(main)


class DropQueryStrings(logging.Filter):
    """Cut ``?...`` from the request paths in uvicorn's log records (``"GET /api/x?token=..." 200``)."""

    def filter(self, record: logging.LogRecord) -> bool:
        if isinstance(record.args, tuple):
            record.args = tuple(_path_only(a) for a in record.args)
        return True


def _path_only(value: Any) -> Any:
    if isinstance(value, str) and value.startswith("/") and "?" in value:
        return value.partition("?")[0]
    return value


def drop_query_strings_from_logs() -> None:
    """Install :class:`DropQueryStrings` on uvicorn's loggers (once)."""
    for name in ("uvicorn.access", "uvicorn.error"):
        logger = logging.getLogger(name)
        if not any(isinstance(f, DropQueryStrings) for f in logger.filters):
            logger.addFilter(DropQueryStrings())


@dataclass(frozen=True)
class RunningServer:
    host: str
    port: int
    server: uvicorn.Server

    @property
    def url(self) -> str:
        return f"http://{self.host}:{self.port}"

    @property
    def ws_url(self) -> str:
        return f"ws://{self.host}:{self.port}"


@contextlib.asynccontextmanager
async def running(app: FastAPI, host: str = "127.0.0.1", port: int = 0, log_level: str = "warning",
                  start_timeout_s: float = 60.0, stop_timeout_s: float = 20.0) -> AsyncIterator[RunningServer]:
    """Start uvicorn on ``host:port`` (0 = a free port), yield once it listens, stop it on exit."""
    config = uvicorn.Config(app, host=host, port=port, log_level=log_level, lifespan="on",
                            ws="websockets-sansio", timeout_graceful_shutdown=3, backlog=1024)
    drop_query_strings_from_logs()   # after Config: it (re)configures logging
    server = uvicorn.Server(config)
    task = asyncio.create_task(server.serve(), name="uvicorn")
    deadline = asyncio.get_running_loop().time() + start_timeout_s
    while not server.started:
        if task.done():
            exc = task.exception()
            raise InputError(f"the service could not start on {host}:{port}: {exc or 'see the log'}")
        if asyncio.get_running_loop().time() > deadline:
            task.cancel()
            raise InputError(f"the service did not start on {host}:{port} within {start_timeout_s:.0f} s")
        await asyncio.sleep(0.02)
    sock: socket.socket = server.servers[0].sockets[0]
    try:
        yield RunningServer(host, int(sock.getsockname()[1]), server)
    finally:
        server.should_exit = True
        done, _ = await asyncio.wait({task}, timeout=stop_timeout_s)
        if not done:
            server.force_exit = True
            task.cancel()
            with contextlib.suppress(asyncio.CancelledError, Exception):
                await task
