"""The configured camera read in a thread for the operation's watcher (moved out of ``pipeline.py``)."""

from __future__ import annotations

import asyncio
from typing import Any

from groundstation.service.watcher import FrameSource

#: How long stopping the camera waits for its reader thread (one stream open/read timeout and a margin).
READER_JOIN_S = 6.0


async def frames_from_url(url: str, file_fps: float = 5.0) -> FrameSource:
    """The configured camera through :func:`groundstation.perception.video.open_source` (stream URL,
    video file, folder), read in a thread; yields ``(timestamp_s, frame)``, newest first when behind.
    Files and folders are paced at ``file_fps``; streams come at the camera's rate."""
    import threading

    from groundstation.errors import VideoError
    from groundstation.perception.video import STREAM_SCHEMES, open_source

    loop = asyncio.get_running_loop()
    queue: asyncio.Queue[Any] = asyncio.Queue(maxsize=2)
    stop = threading.Event()
    live = url.lower().startswith(STREAM_SCHEMES)

    def put(item: Any) -> None:
        if queue.full():
            queue.get_nowait()
        queue.put_nowait(item)

    opened: list[Any] = []

    def hand_over(item: Any) -> bool:
        try:
            loop.call_soon_threadsafe(put, item)
            return True
        except RuntimeError:  # the event loop is closed: the service is shutting down
            return False

    def read() -> None:
        end: Any = None
        try:
            source = open_source(url, fps=file_fps, max_reconnects=None)
            opened.append(source)
            try:
                for item in source:
                    if stop.is_set() or not hand_over(item):
                        return
                    if not live and stop.wait(1.0 / file_fps):
                        return
            finally:
                source.close()
        except VideoError as exc:
            end = exc
        if not stop.is_set():
            hand_over(end or VideoError(f"the camera source {url} ended"))

    reader = threading.Thread(target=read, name="camera-reader", daemon=True)
    reader.start()
    try:
        while True:
            item = await queue.get()
            if isinstance(item, BaseException):
                raise item
            yield item
    finally:
        # stop the reader and wait for it (at most one open/read timeout): a thread left inside
        # OpenCV/FFmpeg when the interpreter exits aborts the process ("terminate called ...")
        stop.set()
        for source in opened:
            if hasattr(source, "stop"):
                source.stop()
        reader.join(timeout=READER_JOIN_S)
