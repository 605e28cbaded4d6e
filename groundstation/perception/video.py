"""Frame sources with one interface: video file, stream URL, image folder, single image, synthetic.

Every source is iterable and yields ``(timestamp_s, frame)``; frames are BGR ``uint8``
(or what the file holds: grey / 16-bit images from a folder). ``events`` collects what
went wrong on the way (truncated file, unreadable image, stalled stream, reconnect)
so the caller can report it; none of these is fatal once the source has produced a
frame. What cannot work at all (a file that does not exist, a stream that never opens)
raises :class:`~groundstation.errors.VideoError` with the reason.

* :class:`VideoFileSource` - mp4/avi/... through OpenCV's FFmpeg backend; timestamps
  from the container (``CAP_PROP_POS_MSEC``).
* :class:`StreamSource` - ``udp://``, ``rtp://``, ``rtsp://``, ``http(s)://`` (MJPEG or
  MPEG-TS) through OpenCV's FFmpeg backend with open/read timeouts; a stalled or
  broken stream is reported and reopened with back-off, up to ``max_reconnects``.
  Timestamps are seconds of the local monotonic clock since the source started
  (align with telemetry by the offset between that clock and the log's).
* :class:`FolderSource` - sorted images at a nominal ``fps``.
* :class:`SyntheticSource` - an injected renderer (the mock UAV's
  :func:`groundstation.sim.render.render_frame`) along poses; its ``pose_buffer()``
  gives the matching telemetry.

This is the shell: it does I/O and logs; detection and fusion stay pure.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

import cv2
import numpy as np

from groundstation.errors import VideoError
from groundstation.io.telemetry import PoseBuffer
from groundstation.model import CameraPose

log = logging.getLogger(__name__)

IMAGE_SUFFIXES = (".jpg", ".jpeg", ".png", ".bmp", ".tif", ".tiff", ".webp", ".pgm", ".ppm")
VIDEO_SUFFIXES = (".mp4", ".avi", ".mkv", ".mov", ".ts", ".m4v", ".mjpeg", ".mjpg", ".webm")
STREAM_SCHEMES = ("udp://", "rtp://", "rtsp://", "rtmp://", "http://", "https://", "tcp://", "srt://")

Frame = tuple[float, np.ndarray]


class FrameSource(Protocol):
    """What every source offers."""

    name: str
    events: list[str]

    def __iter__(self) -> Iterator[Frame]: ...

    def close(self) -> None: ...


def _capture(target: str, timeout_ms: int | None = None) -> cv2.VideoCapture:
    params: list[int] = []
    if timeout_ms is not None:
        params = [cv2.CAP_PROP_OPEN_TIMEOUT_MSEC, int(timeout_ms), cv2.CAP_PROP_READ_TIMEOUT_MSEC, int(timeout_ms)]
    return cv2.VideoCapture(target, cv2.CAP_FFMPEG, params)


@dataclass
class _LocalFile:
    """A source read from one local file: checks that it exists and names the source after it."""

    path: Path
    events: list[str] = field(default_factory=list)
    name: str = ""
    _what = "file"

    def __post_init__(self) -> None:
        self.path = Path(self.path)
        self.name = self.name or self.path.name
        if not self.path.is_file():
            raise VideoError(f"{self._what} not found: {self.path}")


@dataclass
class VideoFileSource(_LocalFile):
    """A video file; a truncated or corrupt tail ends the iteration with an event, not an exception."""

    _what = "video file"

    def __post_init__(self) -> None:
        super().__post_init__()
        self._cap = _capture(str(self.path))
        if not self._cap.isOpened():
            raise VideoError(f"cannot open video {self.path.name}: not a video OpenCV/FFmpeg can decode")
        self.frame_count = int(self._cap.get(cv2.CAP_PROP_FRAME_COUNT) or 0)
        self.fps = float(self._cap.get(cv2.CAP_PROP_FPS) or 0.0)

    def __iter__(self) -> Iterator[Frame]:
        index = 0
        try:
            while True:
                ok, frame = self._cap.read()
                if not ok or frame is None:
                    break
                t_ms = self._cap.get(cv2.CAP_PROP_POS_MSEC)
                yield (t_ms / 1000.0 if t_ms > 0 or index == 0 else index / (self.fps or 30.0)), frame
                index += 1
        finally:
            self.close()
        if index == 0:
            raise VideoError(f"video {self.path.name} has no decodable frame (truncated or corrupt)")
        if self.frame_count and index < self.frame_count - 1:
            msg = f"{self.name}: decoding stopped after {index} of {self.frame_count} frames (truncated or corrupt file)"
            log.warning(msg)
            self.events.append(msg)

    def close(self) -> None:
        self._cap.release()


@dataclass
class StreamSource:
    """A live stream URL, reopened when it stalls or breaks."""

    url: str
    timeout_s: float = 5.0
    max_reconnects: int | None = 10
    backoff_s: float = 0.5
    max_backoff_s: float = 5.0
    clock: Callable[[], float] = time.monotonic
    events: list[str] = field(default_factory=list)
    name: str = ""

    def __post_init__(self) -> None:
        self.name = self.name or self.url
        self._t0 = self.clock()
        self._stop = False
        self._wake = threading.Event()
        self.reconnects = 0
        self._cap = self._open(first=True)

    def _open(self, first: bool = False) -> cv2.VideoCapture:
        cap = _capture(self.url, int(self.timeout_s * 1000))
        if not cap.isOpened():
            cap.release()
            if first:
                raise VideoError(f"cannot open stream {self.url}: nothing answered within {self.timeout_s:.1f} s "
                                 "(check the URL, the port and that the camera is sending)")
            return cap
        return cap

    def _report(self, msg: str) -> None:
        log.warning(msg)
        self.events.append(msg)

    def __iter__(self) -> Iterator[Frame]:
        delay = self.backoff_s
        try:
            while not self._stop:
                ok, frame = self._cap.read() if self._cap.isOpened() else (False, None)
                if ok and frame is not None:
                    delay = self.backoff_s
                    yield self.clock() - self._t0, frame
                    continue
                if self.max_reconnects is not None and self.reconnects >= self.max_reconnects:
                    self._report(f"{self.name}: stream lost, gave up after {self.reconnects} reconnects")
                    return
                self.reconnects += 1
                self._report(f"{self.name}: stream stalled or broken; reconnect {self.reconnects} in {delay:.1f} s")
                self._cap.release()
                if self._wake.wait(delay):                          # stop() during the back-off
                    return
                delay = min(self.max_backoff_s, delay * 2.0)
                self._cap = self._open()
        finally:
            self.close()

    def stop(self) -> None:
        """Ask the iteration to end after the current read or open (from another thread); ends a back-off at once."""
        self._stop = True
        self._wake.set()

    def close(self) -> None:
        self._cap.release()


@dataclass
class FolderSource:
    """Images of a folder in name order, at a nominal ``fps``; unreadable files are skipped with an event."""

    folder: Path
    fps: float = 1.0
    events: list[str] = field(default_factory=list)
    name: str = ""

    def __post_init__(self) -> None:
        self.folder = Path(self.folder)
        self.name = self.name or self.folder.name
        if not self.folder.is_dir():
            raise VideoError(f"image folder not found: {self.folder}")
        self.files = sorted(p for p in self.folder.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
        if not self.files:
            raise VideoError(f"no images ({', '.join(IMAGE_SUFFIXES)}) in {self.folder}")

    def __iter__(self) -> Iterator[Frame]:
        for i, path in enumerate(self.files):
            frame = read_image(path, self.events)
            if frame is not None:
                yield i / self.fps, frame

    def close(self) -> None:
        """Nothing to release."""


def read_image(path: Path, events: list[str] | None = None) -> np.ndarray | None:
    """One image as stored (8-bit BGR/BGRA/grey or 16-bit grey); None + event when unreadable."""
    frame = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if frame is None or frame.size == 0:
        msg = f"{path.name}: unreadable image, skipped"
        log.warning(msg)
        if events is not None:
            events.append(msg)
        return None
    return frame


@dataclass
class ImageSource(_LocalFile):
    """A single image file as a one-frame source (t = 0)."""

    _what = "image"

    def __iter__(self) -> Iterator[Frame]:
        frame = read_image(self.path, self.events)
        if frame is None:
            raise VideoError(f"cannot read image {self.path.name}: not an image OpenCV can decode")
        yield 0.0, frame

    def close(self) -> None:
        """Nothing to release."""


@dataclass
class SyntheticSource:
    """Rendered frames along a sequence of poses (their ``time_s`` are the timestamps).

    ``render(pose, seed)`` draws one frame, e.g.
    ``lambda pose, seed: groundstation.sim.render.render_frame(scene, pose, camera, seed)``;
    it is passed in because perception never imports the simulator.
    """

    render: Callable[[CameraPose, int], np.ndarray]
    poses: Sequence[CameraPose]
    seed: int = 0
    events: list[str] = field(default_factory=list)
    name: str = "synthetic"

    def _time(self, i: int) -> float:
        t = self.poses[i].time_s
        return float(t) if np.isfinite(t) else float(i)

    def __iter__(self) -> Iterator[Frame]:
        for i, pose in enumerate(self.poses):
            yield self._time(i), self.render(pose, self.seed + i)

    def pose_buffer(self) -> PoseBuffer:
        """The telemetry that matches the frames."""
        buf = PoseBuffer()
        for i, pose in enumerate(self.poses):
            buf.add(self._time(i), pose)
        return buf

    def close(self) -> None:
        """Nothing to release."""


def open_source(spec: str | Path, fps: float = 1.0, timeout_s: float = 5.0,
                max_reconnects: int | None = 10) -> FrameSource:
    """The right source for a path or URL: stream URL, folder, image, or video file."""
    text = str(spec)
    if text.lower().startswith(STREAM_SCHEMES):
        return StreamSource(text, timeout_s=timeout_s, max_reconnects=max_reconnects)
    path = Path(text)
    if path.is_dir():
        return FolderSource(path, fps=fps)
    if not path.exists():
        raise VideoError(f"source not found: {text} (a video file, an image, a folder of images or a stream URL)")
    if path.suffix.lower() in IMAGE_SUFFIXES:
        return ImageSource(path)
    return VideoFileSource(path)
