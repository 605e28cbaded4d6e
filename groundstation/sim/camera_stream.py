"""The mock UAV's camera as a real video stream: MJPEG over HTTP on loopback.

Frames are rendered from the mock's own pose by the synthetic camera
(:func:`groundstation.sim.render.render_frame`) over the world's drifting slick, and served
the way IP cameras do, so the service opens it like a real camera (OpenCV/FFmpeg read it)::

    GET /stream.mjpg   multipart/x-mixed-replace; one JPEG per part
    GET /frame.jpg     the latest frame
    GET /pose          the latest frame's pose, JSON

Each part carries the pose it was rendered from (``X-Sim-Time``, ``X-Pose`` = east, north,
alt m, roll, pitch, yaw deg in the world's ENU frame; ``X-Position`` = lat, lon, alt), so
timestamps are tied to the pose exactly. While the UAV is on the ground (no sea in view) a
plain generated frame with the same headers is sent instead.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import math
from collections.abc import Callable
from dataclasses import asdict, dataclass, replace

import cv2
import numpy as np

from groundstation.errors import PoseError
from groundstation.model import CameraModel, CameraPose, GeoPoint
from groundstation.sim.px4 import MockPX4
from groundstation.sim.render import Scene, render_frame
from groundstation.sim.world import World

log = logging.getLogger(__name__)
BOUNDARY = "groundstationframe"


@dataclass(frozen=True)
class Frame:
    """One encoded frame and the pose it shows."""

    jpeg: bytes
    pose: CameraPose
    position: GeoPoint
    index: int

    def headers(self) -> str:
        p = self.pose
        return (f"X-Sim-Time: {p.time_s:.3f}\r\n"
                f"X-Pose: {p.east_m:.3f},{p.north_m:.3f},{p.alt_m:.3f},{p.roll_deg:.3f},{p.pitch_deg:.3f},"
                f"{p.yaw_deg:.3f}\r\n"
                f"X-Position: {self.position.lat_deg:.8f},{self.position.lon_deg:.8f},{self.position.alt_m:.2f}\r\n"
                f"X-Frame-Index: {self.index}\r\n")


PoseSource = Callable[[], tuple[CameraPose, GeoPoint]]


def mock_pose_source(vehicle: MockPX4) -> PoseSource:
    """The camera pose of a mock PX4: its ENU position, attitude and simulated time."""

    def pose() -> tuple[CameraPose, GeoPoint]:
        s = vehicle.model.state
        camera_pose = CameraPose(s.east, s.north, s.up, math.degrees(s.roll_rad), math.degrees(s.pitch_rad),
                                 s.heading_deg, vehicle.world.clock.now())
        return camera_pose, vehicle.position_wgs84()

    return pose


def placeholder_frame(camera: CameraModel, pose: CameraPose, text: str) -> np.ndarray:
    """A plain generated frame (sea-grey, with the pose written on it)."""
    img = np.full((camera.height_px, camera.width_px, 3), (90, 80, 60), np.uint8)
    scale = max(camera.width_px / 1288.0, 0.3)
    lines = [text, f"t={pose.time_s:.1f}s e={pose.east_m:.1f} n={pose.north_m:.1f} h={pose.alt_m:.1f}m"]
    for i, line in enumerate(lines):
        cv2.putText(img, line, (10, int(40 * scale) * (i + 1)), cv2.FONT_HERSHEY_SIMPLEX, scale, (230, 230, 230),
                    max(1, int(2 * scale)))
    return img


class CameraStream:
    """Renders the vehicle's view at ``fps`` (wall clock) and serves it as MJPEG over HTTP."""

    def __init__(self, world: World, pose_source: PoseSource, camera: CameraModel | None = None,
                 fps: float = 5.0, host: str = "127.0.0.1", port: int = 0, jpeg_quality: int = 80,
                 scene: Scene | None = None) -> None:
        self.world = world
        self.pose_source = pose_source
        self.camera = camera or CameraModel()
        self.fps = fps
        self.host, self.port = host, port
        self.jpeg_quality = jpeg_quality
        self.scene = scene or Scene()
        self.latest: Frame | None = None
        self.frames_rendered = 0
        self._new_frame = asyncio.Condition()
        self._server: asyncio.Server | None = None
        self._producer: asyncio.Task[None] | None = None
        self._clients: set[asyncio.Task[object]] = set()
        self._stopping = False

    @property
    def url(self) -> str:
        return f"http://{self.host}:{self.port}/stream.mjpg"

    async def start(self) -> CameraStream:
        self._server = await asyncio.start_server(self._serve, self.host, self.port)
        self.port = self._server.sockets[0].getsockname()[1]
        self._producer = asyncio.create_task(self._produce(), name="camera-stream")
        return self

    async def stop(self) -> None:
        """Stop listening, end every client's connection (a reader sees the stream end at once) and the
        producer. The client handlers end quietly: a cancelled handler task makes asyncio's streams (3.11)
        log a ``CancelledError`` traceback from their done-callback."""
        self._stopping = True
        if self._server is not None:
            self._server.close()
        clients = list(self._clients)
        for task in clients:
            task.cancel()
        if self._producer is not None:
            self._producer.cancel()
        await asyncio.gather(*clients, *(t for t in (self._producer,) if t is not None), return_exceptions=True)
        if self._server is not None:
            with contextlib.suppress(Exception):
                await asyncio.wait_for(self._server.wait_closed(), 1.0)

    async def __aenter__(self) -> CameraStream:
        return await self.start()

    async def __aexit__(self, *exc: object) -> None:
        await self.stop()

    # -- producing ------------------------------------------------------------------------
    def _scene_now(self) -> Scene:
        slick = self.world.slick_now()
        if slick is None:
            return self.scene
        polys = tuple(getattr(slick, "geoms", [slick]))
        return replace(self.scene, slicks=polys)

    def render(self, pose: CameraPose, position: GeoPoint, index: int) -> Frame:
        """Render and encode one frame (CPU work: run it in a thread)."""
        try:
            image = render_frame(self._scene_now(), pose, self.camera, seed=index)
        except PoseError:
            image = placeholder_frame(self.camera, pose, "no sea in view (on the ground)")
        ok, buf = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, self.jpeg_quality])
        if not ok:
            raise RuntimeError("JPEG encoding failed")
        return Frame(buf.tobytes(), pose, position, index)

    async def _produce(self) -> None:
        loop = asyncio.get_running_loop()
        period = 1.0 / self.fps
        while True:
            started = loop.time()
            pose, position = self.pose_source()  # taken in the loop: consistent with the flight model
            frame = await asyncio.to_thread(self.render, pose, position, self.frames_rendered)
            self.frames_rendered += 1
            async with self._new_frame:
                self.latest = frame
                self._new_frame.notify_all()
            await asyncio.sleep(max(0.0, period - (loop.time() - started)))

    async def next_frame(self, after: int = -1) -> Frame:
        async with self._new_frame:
            await self._new_frame.wait_for(lambda: self.latest is not None and self.latest.index > after)
            assert self.latest is not None
            return self.latest

    # -- serving --------------------------------------------------------------------------
    async def _serve(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        task = asyncio.current_task()
        if task is not None:
            self._clients.add(task)
            task.add_done_callback(self._clients.discard)
        try:
            request = await asyncio.wait_for(reader.readuntil(b"\r\n\r\n"), 5.0)
            path = request.split(b" ", 2)[1].decode(errors="replace") if b" " in request else "/"
            await self._route(path.split("?", 1)[0], writer)
        except (asyncio.IncompleteReadError, asyncio.LimitOverrunError, TimeoutError,
                ConnectionError, IndexError):
            pass
        except asyncio.CancelledError:
            if not self._stopping:
                raise
            # stop() ends the connection: the handler returns (see stop), the writer is closed below
        finally:
            writer.close()
            with contextlib.suppress(Exception):
                await writer.wait_closed()

    async def _route(self, path: str, writer: asyncio.StreamWriter) -> None:
        if path == "/stream.mjpg":
            await self._stream(writer)
        elif path == "/frame.jpg":
            frame = await self.next_frame()
            await _respond(writer, "200 OK", "image/jpeg", frame.jpeg, frame.headers())
        elif path == "/pose":
            frame = await self.next_frame()
            body = json.dumps({"pose": asdict(frame.pose), "position": asdict(frame.position),
                               "index": frame.index}).encode()
            await _respond(writer, "200 OK", "application/json", body)
        else:
            await _respond(writer, "404 Not Found", "text/plain", b"try /stream.mjpg, /frame.jpg or /pose\n")

    async def _stream(self, writer: asyncio.StreamWriter) -> None:
        writer.write(("HTTP/1.0 200 OK\r\nCache-Control: no-cache\r\nConnection: close\r\n"
                      f"Content-Type: multipart/x-mixed-replace; boundary={BOUNDARY}\r\n\r\n").encode())
        index = -1
        while True:
            frame = await self.next_frame(index)
            index = frame.index
            writer.write((f"--{BOUNDARY}\r\nContent-Type: image/jpeg\r\nContent-Length: {len(frame.jpeg)}\r\n"
                          f"{frame.headers()}\r\n").encode() + frame.jpeg + b"\r\n")
            await writer.drain()


async def _respond(writer: asyncio.StreamWriter, status: str, content_type: str, body: bytes,
                   extra_headers: str = "") -> None:
    writer.write((f"HTTP/1.0 {status}\r\nContent-Type: {content_type}\r\nContent-Length: {len(body)}\r\n"
                  f"Connection: close\r\n{extra_headers}\r\n").encode() + body)
    await writer.drain()
