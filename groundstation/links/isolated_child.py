"""The child side of ``links/isolated.py``: one vehicle link (e.g. :class:`~groundstation.links.px4.Px4Link`,
MAVSDK in-process) run in its own process, driven over a socket by the service's :class:`IsolatedLink`.

Frames are a 4-byte big-endian length and a pickle of a tuple (both ends are this project's code)::

    parent -> child   ("init", "module:Class", kwargs)  ("call", id, method, args, kwargs)
                      ("states", id)  ("stop_states", id)  ("close",)
    child -> parent   ("ok", id, value)  ("err", id, class name, message, result)
                      ("state", id, VehicleState)  ("end", id, class name, message, result)
                      ("attrs", {"home": ...})  ("beat", the vehicle's latest STATUSTEXT)

The child beats every :data:`BEAT_S` so the parent sees a hung child as well as a dead one, and exits
when the parent's end of the socket closes (the service died): it never outlives the service.
Run as ``python -m groundstation.links.isolated_child FD``.
"""

from __future__ import annotations

import asyncio
import contextlib
import importlib
import logging
import pickle
import socket
import struct
import sys
from typing import Any

log = logging.getLogger(__name__)

BEAT_S = 1.0
_HEADER = struct.Struct(">I")


async def read_frame(reader: asyncio.StreamReader) -> tuple[Any, ...] | None:
    """The next frame, or None at the end of the stream."""
    try:
        header = await reader.readexactly(_HEADER.size)
        return pickle.loads(await reader.readexactly(_HEADER.unpack(header)[0]))  # noqa: S301 - our own process
    except (asyncio.IncompleteReadError, ConnectionError):
        return None


def frame(message: tuple[Any, ...]) -> bytes:
    body = pickle.dumps(message, protocol=pickle.HIGHEST_PROTOCOL)
    return _HEADER.pack(len(body)) + body


def _error(exc: BaseException) -> tuple[str, str, str | None]:
    return type(exc).__name__, str(exc), getattr(exc, "result", None)


class Child:
    """Runs the link's calls and state streams as tasks; every answer goes back as one frame."""

    def __init__(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        self.reader, self.writer = reader, writer
        self.link: Any = None
        self.tasks: dict[int, asyncio.Task[None]] = {}

    def send(self, message: tuple[Any, ...]) -> None:
        if not self.writer.is_closing():
            self.writer.write(frame(message))

    async def run(self) -> None:
        first = await read_frame(self.reader)  # "init": the link's module is imported before the first beat
        if first is None or not await self._handle(first):
            return
        beat = asyncio.create_task(self._beat())
        try:
            while (message := await read_frame(self.reader)) is not None:
                if not await self._handle(message):
                    break
        finally:
            beat.cancel()
            for task in self.tasks.values():
                task.cancel()
            if self.link is not None:
                with contextlib.suppress(Exception):
                    await asyncio.wait_for(self.link.close(), 5.0)
            with contextlib.suppress(Exception):
                await self.writer.drain()

    async def _handle(self, message: tuple[Any, ...]) -> bool:
        kind = message[0]
        if kind == "init":
            module, _, name = message[1].partition(":")
            self.link = getattr(importlib.import_module(module), name)(**message[2])
        elif kind == "call":
            self.tasks[message[1]] = asyncio.create_task(self._call(*message[1:]))
        elif kind == "states":
            self.tasks[message[1]] = asyncio.create_task(self._states(message[1]))
        elif kind == "stop_states":
            if (task := self.tasks.pop(message[1], None)) is not None:
                task.cancel()
        elif kind == "close":
            return False
        return True

    async def _call(self, call_id: int, method: str, args: tuple[Any, ...], kwargs: dict[str, Any]) -> None:
        try:
            value = await getattr(self.link, method)(*args, **kwargs)
        except Exception as exc:
            self.send(("err", call_id, *_error(exc)))
        else:
            if method == "connect":
                self.send(("attrs", {"home": getattr(self.link, "home", None)}))
            self.send(("ok", call_id, value))
        finally:
            self.tasks.pop(call_id, None)
        await self.writer.drain()

    async def _states(self, stream_id: int) -> None:
        try:
            async for state in self.link.states():
                self.send(("state", stream_id, state))
                await self.writer.drain()
        except asyncio.CancelledError:
            raise
        except Exception as exc:
            self.send(("end", stream_id, *_error(exc)))
        else:
            self.send(("end", stream_id, None, "", None))

    async def _beat(self) -> None:
        says = getattr(self.link, "vehicle_says", None)
        while True:
            self.send(("beat", says(10.0) if callable(says) else ""))
            await self.writer.drain()
            await asyncio.sleep(BEAT_S)


async def serve(fd: int) -> None:
    sock = socket.socket(fileno=fd)
    reader, writer = await asyncio.open_connection(sock=sock)
    await Child(reader, writer).run()
    writer.close()


def main(argv: list[str]) -> int:
    logging.basicConfig(level=logging.WARNING, format="%(asctime)s %(name)s %(levelname)s: %(message)s")
    asyncio.run(serve(int(argv[0])))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
