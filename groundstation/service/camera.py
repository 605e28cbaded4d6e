"""The latest camera frame (JPEG with the detection overlay) and its footprint, for REST and MJPEG.

The pipeline calls :meth:`CameraFeed.publish`; HTTP clients read :attr:`latest_jpeg` or iterate
:meth:`frames` (each waits for the next frame, so a slow client simply skips frames). Without a
camera configured and before any frame, :meth:`check_streamable` says so at once (a stream
would wait for ever).
"""

from __future__ import annotations

import asyncio
from collections.abc import AsyncIterator
from typing import Any

from groundstation.errors import NotFoundError, VideoError


class CameraFeed:
    def __init__(self, configured: bool = False) -> None:
        #: a camera URL is configured: its first frame is worth waiting for
        self.configured = configured
        self.latest_jpeg: bytes | None = None
        self.footprint: dict[str, Any] | None = None
        self.frame_count = 0
        self._changed = asyncio.Event()

    def publish(self, jpeg: bytes, footprint: dict[str, Any] | None = None) -> None:
        self.latest_jpeg = jpeg
        if footprint is not None:
            self.footprint = footprint
        self.frame_count += 1
        self._changed.set()
        self._changed = asyncio.Event()

    def latest(self) -> bytes:
        if self.latest_jpeg is None:
            raise NotFoundError("no camera frame yet: the camera is not configured or has not sent a frame")
        return self.latest_jpeg

    def check_streamable(self) -> None:
        """:class:`VideoError` (503) when a stream could only wait: no camera configured and no frame yet."""
        if self.latest_jpeg is None and not self.configured:
            raise VideoError("no camera is configured, so there is no stream: set [camera] url in the service "
                             "configuration (or GROUNDSTATION_CAMERA_URL)")

    def current_footprint(self) -> dict[str, Any]:
        """The latest footprint Feature; an empty FeatureCollection until a frame with a known pose arrived."""
        if self.footprint is None:
            return {"type": "FeatureCollection", "features": []}
        return self.footprint

    async def frames(self, max_frames: int | None = None) -> AsyncIterator[bytes]:
        sent = 0
        if self.latest_jpeg is not None:
            yield self.latest_jpeg
            sent += 1
        while max_frames is None or sent < max_frames:
            await self._changed.wait()
            if self.latest_jpeg is not None:
                yield self.latest_jpeg
                sent += 1
