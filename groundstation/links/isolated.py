"""A vehicle link in its own supervised process: a crash of the link's library never takes the service down.

MAVSDK 4 runs in-process; under heavy packet loss it has ended the service with ``std::future_error`` or
a segfault, taking both vehicles with it. :class:`IsolatedLink` is a
:class:`~groundstation.links.base.VehicleLink` that runs the real link (``module:Class``, e.g.
``groundstation.links.px4:Px4Link``) in a child process (``links/isolated_child.py``) and forwards every
call and the state stream over a socket pair.

Supervision: when the child dies (a signal, an exit) or stops beating for ``hang_s`` (then it is killed),
the call in flight fails with :class:`~groundstation.errors.LinkError` ``LINK_PROCESS_DIED`` saying what
happened and that the command's effect on the vehicle is unknown; the state stream ends with the same
error (the service's supervisor then calls :meth:`connect` again). A new child is started at once, connected,
and re-synced: it is told the last mission uploaded through it, so it knows the vehicle's mission again
when the vehicle still holds it.
"""

from __future__ import annotations

import asyncio
import contextlib
import itertools
import logging
import os
import signal
import socket
import sys
import time
from collections.abc import AsyncIterator
from dataclasses import dataclass, field
from typing import Any

from groundstation import errors
from groundstation.errors import LinkError
from groundstation.links.isolated_child import frame, read_frame
from groundstation.model import GeoPoint, Mission, VehicleKind, VehicleState

log = logging.getLogger(__name__)

DIED = "LINK_PROCESS_DIED"
_END = object()


def _kill(pid: int) -> None:
    """SIGKILL by PID. Never ``Process.kill()``: subprocess polls (reaps) a dead child first, which takes
    its exit status from asyncio's child watcher (it then reports 255 instead of the signal)."""
    with contextlib.suppress(ProcessLookupError):
        os.kill(pid, signal.SIGKILL)


def describe_exit(returncode: int | None) -> str:
    if returncode is None:
        return "stopped answering"
    if returncode < 0:
        with contextlib.suppress(ValueError):
            return f"died of {signal.Signals(-returncode).name}"
        return f"died of signal {-returncode}"
    return f"exited with status {returncode}"


def _rebuild(vehicle_id: str, name: str | None, message: str, result: str | None) -> Exception:
    cls = getattr(errors, name or "", None)
    if isinstance(cls, type) and issubclass(cls, LinkError):
        return cls(message, result=result)
    if isinstance(cls, type) and issubclass(cls, errors.GroundStationError):
        return cls(message)
    return LinkError(f"{vehicle_id}: the link failed inside its process ({name}: {message}); retry, and check "
                     "the service log", result="LINK_INTERNAL_ERROR")


@dataclass
class _Child:
    proc: asyncio.subprocess.Process
    writer: asyncio.StreamWriter
    reader_task: asyncio.Task[None] | None = None
    calls: dict[int, tuple[str, asyncio.Future[Any]]] = field(default_factory=dict)
    streams: dict[int, asyncio.Queue[Any]] = field(default_factory=dict)
    last_frame: float = field(default_factory=time.monotonic)
    dead: bool = False
    hung: bool = False  # killed by the watchdog
    ready: bool = False  # beating (the link's module is imported)


class IsolatedLink:
    """``target`` (``"module:Class"``) built with ``kwargs`` in a child process; see the module docstring."""

    def __init__(self, vehicle_id: str, kind: VehicleKind, target: str, kwargs: dict[str, Any],
                 hang_s: float = 15.0, call_timeout_s: float = 180.0) -> None:
        self.vehicle_id = vehicle_id
        self.kind = kind
        self.target, self.kwargs = target, kwargs
        self.hang_s, self.call_timeout_s = hang_s, call_timeout_s
        self.home: GeoPoint | None = None
        self.restarts = 0
        #: What happened to the last child that died ('' while none has).
        self.last_crash = ""
        self._child: _Child | None = None
        self._ids = itertools.count(1)
        self._lock = asyncio.Lock()
        self._connect_timeout_s: float | None = None
        self._mission: Mission | None = None
        self._restart: asyncio.Task[None] | None = None
        self._watchdog: asyncio.Task[None] | None = None
        self._closed = False
        self._says: tuple[float, str] = (0.0, "")

    def vehicle_says(self, within_s: float = 10.0) -> str:
        """The vehicle's latest STATUSTEXT of the last ``within_s`` seconds, as the child last reported it."""
        at, text = self._says
        return text if time.monotonic() - at <= within_s else ""

    @property
    def child_pid(self) -> int | None:
        return self._child.proc.pid if self._child is not None and not self._child.dead else None

    # ------------------------------------------------------------------ the child process
    async def _spawn(self) -> _Child:
        parent_end, child_end = socket.socketpair()
        try:
            proc = await asyncio.create_subprocess_exec(
                sys.executable, "-m", "groundstation.links.isolated_child", str(child_end.fileno()),
                pass_fds=(child_end.fileno(),), stdin=asyncio.subprocess.DEVNULL)
        finally:
            child_end.close()
        reader, writer = await asyncio.open_connection(sock=parent_end)
        child = _Child(proc, writer)
        child.reader_task = asyncio.create_task(self._read(child, reader), name=f"{self.vehicle_id}-child-reader")
        writer.write(frame(("init", self.target, self.kwargs)))
        if self._watchdog is None or self._watchdog.done():
            self._watchdog = asyncio.create_task(self._watch(), name=f"{self.vehicle_id}-child-watchdog")
        log.info("%s: link process %d started (%s)", self.vehicle_id, proc.pid, self.target)
        return child

    async def _ensure_child(self) -> _Child:
        async with self._lock:
            if self._child is None or self._child.dead:
                self._closed = False
                self._child = await self._spawn()
            return self._child

    async def _read(self, child: _Child, reader: asyncio.StreamReader) -> None:
        while (message := await read_frame(reader)) is not None:
            child.last_frame, child.ready = time.monotonic(), True
            self._dispatch(child, message)
        await self._died(child)

    def _dispatch(self, child: _Child, message: tuple[Any, ...]) -> None:
        kind = message[0]
        if kind in ("ok", "err"):
            entry = child.calls.pop(message[1], None)
            if entry is None or entry[1].done():
                return
            if kind == "ok":
                entry[1].set_result(message[2])
            else:
                entry[1].set_exception(_rebuild(self.vehicle_id, *message[2:]))
        elif kind == "state" and (queue := child.streams.get(message[1])) is not None:
            queue.put_nowait(message[2])
        elif kind == "end" and (queue := child.streams.get(message[1])) is not None:
            queue.put_nowait(_rebuild(self.vehicle_id, *message[2:]) if message[2] else _END)
        elif kind == "attrs":
            self.home = message[1].get("home", self.home)
        elif kind == "beat":
            self._says = (time.monotonic(), message[1]) if message[1] else self._says

    async def _died(self, child: _Child) -> None:
        if child.dead:
            return
        child.dead = True
        try:  # the socket closed: the child is gone or going; one that lingers is killed
            returncode = await asyncio.wait_for(asyncio.shield(child.proc.wait()), 5.0)
        except TimeoutError:
            _kill(child.proc.pid)
            returncode = await child.proc.wait()
        how = f"stopped answering for {self.hang_s:.0f} s and was killed" if child.hung else describe_exit(returncode)
        child.writer.close()
        if self._closed:
            return
        self.last_crash = f"the link process {child.proc.pid} {how}"
        log.error("%s: %s; restarting it", self.vehicle_id, self.last_crash)
        for what, future in child.calls.values():
            if not future.done():
                future.set_exception(LinkError(
                    f"{self.vehicle_id}: {what} failed: {self.last_crash} (a crash of the vehicle library, "
                    "not a refusal by the vehicle); the link is being restarted. Whether the vehicle took the "
                    "command is unknown: check its state, then retry", result=DIED))
        child.calls.clear()
        for queue in child.streams.values():
            queue.put_nowait(LinkError(f"{self.vehicle_id}: telemetry ended: {self.last_crash}; the link is being "
                                       "restarted", result=DIED))
        self._restart = asyncio.create_task(self._respawn(), name=f"{self.vehicle_id}-child-restart")

    async def _respawn(self) -> None:
        """A new child, connected (when the link was) and told the last mission, so it is re-synced."""
        self.restarts += 1
        await asyncio.sleep(0.2)
        await self._ensure_child()
        if self._connect_timeout_s is None:
            return
        try:
            await self._call("connect", self._connect_timeout_s, what="reconnect after the restart", _restart=True)
            if self._mission is not None and await self._call("remember_mission", self._mission,
                                                              what="re-sync the mission", _restart=True):
                log.info("%s: re-synced: the vehicle still holds the mission uploaded before", self.vehicle_id)
        except LinkError as exc:
            log.warning("%s: re-sync after the restart failed: %s", self.vehicle_id, exc)

    async def _watch(self) -> None:
        """Kill a child that has not beaten for ``hang_s`` (a hang inside the library)."""
        while not self._closed:
            await asyncio.sleep(1.0)
            child = self._child
            limit = self.hang_s if child is not None and child.ready else max(self.hang_s, 60.0)  # startup: imports
            if (child is not None and not child.dead and not child.hung
                    and time.monotonic() - child.last_frame > limit):
                log.error("%s: link process %d silent for %.0f s; killing it", self.vehicle_id, child.proc.pid,
                          self.hang_s)
                child.hung = True
                _kill(child.proc.pid)

    async def _call(self, method: str, *args: Any, what: str | None = None, _restart: bool = False,
                    **kwargs: Any) -> Any:
        if not _restart and self._restart is not None and not self._restart.done():
            # the link is coming back (new process, reconnecting): the call waits for it, within its bound
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(asyncio.shield(self._restart), self.call_timeout_s)
        child = await self._ensure_child()
        call_id = next(self._ids)
        future: asyncio.Future[Any] = asyncio.get_running_loop().create_future()
        child.calls[call_id] = (what or method, future)
        child.writer.write(frame(("call", call_id, method, args, kwargs)))
        try:
            return await asyncio.wait_for(asyncio.shield(future), self.call_timeout_s)
        except TimeoutError:
            raise errors.LinkTimeout(f"{self.vehicle_id}: {what or method} got no answer from the link process "
                                     f"within {self.call_timeout_s:.0f} s; check the link and retry",
                                     result="TIMEOUT") from None
        finally:
            child.calls.pop(call_id, None)

    # ------------------------------------------------------------------ VehicleLink
    async def connect(self, timeout_s: float = 30.0) -> None:
        self._connect_timeout_s = timeout_s  # a restart in progress connects first; then this finds it connected
        await self._call("connect", timeout_s, what="connect")

    async def upload_mission(self, mission: Mission) -> None:
        await self._call("upload_mission", mission, what="mission upload")
        self._mission = mission

    async def download_mission(self) -> Mission:
        return await self._call("download_mission", what="mission download")

    async def clear_mission(self) -> None:
        await self._call("clear_mission", what="mission clear")
        self._mission = None

    async def arm(self) -> None:
        await self._call("arm")

    async def disarm(self) -> None:
        await self._call("disarm")

    async def takeoff(self, altitude_m: float) -> None:
        await self._call("takeoff", altitude_m)

    async def start_mission(self) -> None:
        await self._call("start_mission", what="mission start")

    async def pause(self) -> None:
        await self._call("pause")

    async def resume(self) -> None:
        await self._call("resume")

    async def return_to_launch(self) -> None:
        await self._call("return_to_launch", what="return to launch")

    async def land(self) -> None:
        await self._call("land")

    async def abort(self) -> None:
        await self._call("abort")

    async def states(self) -> AsyncIterator[VehicleState]:
        child = await self._ensure_child()
        stream_id = next(self._ids)
        queue: asyncio.Queue[Any] = asyncio.Queue()
        child.streams[stream_id] = queue
        child.writer.write(frame(("states", stream_id)))
        try:
            while True:
                item = await queue.get()
                if item is _END:
                    return
                if isinstance(item, Exception):
                    raise item
                yield item
        finally:
            child.streams.pop(stream_id, None)
            if not child.dead:
                child.writer.write(frame(("stop_states", stream_id)))

    async def close(self) -> None:
        self._closed = True
        if self._restart is not None:
            self._restart.cancel()
        if self._watchdog is not None:
            self._watchdog.cancel()
        child, self._child = self._child, None
        if child is None or child.dead:
            return
        child.writer.write(frame(("close",)))
        try:
            await asyncio.wait_for(child.proc.wait(), 4.0)  # within the fleet's 5 s for a close
        except TimeoutError:
            _kill(child.proc.pid)
            await child.proc.wait()
        child.dead = True
        child.writer.close()
        if child.reader_task is not None:
            child.reader_task.cancel()
