"""Video + pose -> detection -> fused slick, off the event loop.

:class:`CameraWatcher` reads ``(timestamp_s, frame)`` from a frame source, pairs each frame
with the UAV's pose at the frame's arrival time (interpolated in a
:class:`~groundstation.io.telemetry.PoseBuffer` over the link's recent telemetry, less the camera's
latency; the latest pose when no history is given), runs :func:`~groundstation.perception.detect.detect`,
:func:`~groundstation.perception.fusion.georeference` and :func:`~groundstation.perception.fusion.fuse`
in the executor (the newest frame wins when detection is slower than the video), and
publishes the overlay JPEG, the footprint and the fused slick. All the perception is
the pure functions of :mod:`groundstation.perception`; this module only moves values.
"""

from __future__ import annotations

import asyncio
import logging
import math
import time
from collections import deque
from collections.abc import AsyncIterator, Callable, Sequence
from concurrent.futures import Executor
from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np
from shapely.geometry import mapping

from groundstation.errors import GroundStationError, PoseError
from groundstation.geo import LocalFrame
from groundstation.io.telemetry import PoseBuffer
from groundstation.model import CameraModel, CameraPose, Spill, VehicleState
from groundstation.perception import camera as cam
from groundstation.perception.detect import Detection, detect
from groundstation.perception.fusion import OilMap, empty_map, fuse, georeference, map_to_spill
from groundstation.service.camera import CameraFeed
from groundstation.service.detections import Detections

log = logging.getLogger(__name__)

FrameSource = AsyncIterator[tuple[float, np.ndarray]]
#: (time.monotonic() at reception, state) of the UAV's recent telemetry, oldest first.
StateHistory = Sequence[tuple[float, VehicleState]]
#: Telemetry this far either side of a frame's time is used to interpolate its pose (s).
POSE_WINDOW_S = 2.0
#: Sightings of the whole slick kept for the drift estimate (about 8 minutes at 4 frames/s).
MAX_SIGHTINGS = 2000


def usable(state: VehicleState) -> bool:
    """A state a frame can be georeferenced from: a position and more than 1 m above the sea."""
    return math.isfinite(state.lat_deg) and math.isfinite(state.lon_deg) and math.isfinite(state.alt_m) \
        and state.alt_m > 1.0


def pose_at(history: StateHistory, t_s: float, frame: LocalFrame) -> CameraPose:
    """The pose at monotonic time ``t_s`` interpolated from the telemetry ``history`` (pure).

    PoseError when the telemetry around ``t_s`` cannot vouch for it (none within
    :data:`POSE_WINDOW_S`, a gap over 1 s, or ``t_s`` more than 0.5 s past the newest sample).
    """
    buf = PoseBuffer(max_gap_s=1.0, max_extrapolation_s=0.5)
    for received, state in history:
        if abs(received - t_s) <= POSE_WINDOW_S and usable(state):
            buf.add(received, pose_from_state(state, frame))
    return buf.at(t_s)


def pose_from_state(state: VehicleState, frame: LocalFrame) -> CameraPose:
    """The UAV's telemetry as a camera pose in ``frame`` (altitude above the sea = above home)."""
    east, north = frame.to_enu(state.lon_deg, state.lat_deg)
    return CameraPose(float(east), float(north), state.alt_m, state.roll_deg if math.isfinite(state.roll_deg) else 0.0,
                      state.pitch_deg if math.isfinite(state.pitch_deg) else 0.0,
                      state.heading_deg if math.isfinite(state.heading_deg) else 0.0, state.time_s)


@dataclass(frozen=True)
class FrameResult:
    """What one frame gave: its detection, pose, footprint (ENU) and the overlay JPEG."""

    detection: Detection
    pose: CameraPose
    footprint_enu: Any
    jpeg: bytes
    slick_enu: Spill | None

    @property
    def whole_slick_in_view(self) -> bool:
        return self.detection.found and not any(s.partial for s in self.detection.slicks)


def analyse_frame(frame: np.ndarray, pose: CameraPose | None, camera: CameraModel, enu: LocalFrame,
                  modality: str = "visible") -> FrameResult:
    """Runs in the executor: detect, georeference (when the pose allows) and draw the overlay."""
    gsd = None
    if pose is not None:
        try:
            gsd = cam.ground_sample_distance_m(pose, camera)  # lets the detector tell a slick from a hull
        except GroundStationError:
            gsd = None
    detection = detect(frame, modality, metres_per_px=gsd)
    slick: Spill | None = None
    footprint = None
    if pose is not None:
        try:
            slick = georeference(detection, pose, camera, enu, source="camera")
            footprint = cam.footprint(pose, camera)
        except GroundStationError as exc:
            log.debug("frame not georeferenced: %s", exc)
    return FrameResult(detection, pose, footprint, overlay_jpeg(frame, detection), slick)  # type: ignore[arg-type]


def overlay_jpeg(frame: np.ndarray, detection: Detection, quality: int = 75) -> bytes:
    """The frame with slicks outlined in red and rejected decoys in yellow, as JPEG (half size)."""
    img = frame if frame.ndim == 3 else cv2.cvtColor(frame, cv2.COLOR_GRAY2BGR)
    img = np.ascontiguousarray(img.copy())
    for polys, colour in (([s.polygon for s in detection.slicks], (0, 0, 255)),
                          ([r.polygon for r in detection.rejected], (0, 220, 255))):
        for poly in polys:
            pts = np.asarray(poly.exterior.coords, np.int32).reshape(-1, 1, 2)
            cv2.polylines(img, [pts], True, colour, 3)
    small = cv2.resize(img, (img.shape[1] // 2, img.shape[0] // 2), interpolation=cv2.INTER_AREA)
    ok, buf = cv2.imencode(".jpg", small, [cv2.IMWRITE_JPEG_QUALITY, quality])
    return bytes(buf) if ok else b""


@dataclass
class CameraWatcher:
    """Owns the fusion map of one operation; ``reset()`` starts a new map."""

    frames: Callable[[], FrameSource]
    pose: Callable[[], VehicleState | None]
    enu: LocalFrame
    executor: Executor
    feed: CameraFeed
    detections: Detections
    camera: CameraModel = field(default_factory=CameraModel)
    modality: str = "visible"
    fuse_enabled: Callable[[CameraPose], bool] = lambda _pose: True
    history: Callable[[], StateHistory] | None = None
    latency_s: float = 0.0
    last: FrameResult | None = None
    frames_seen: int = 0
    frames_analysed: int = 0
    frames_fused: int = 0
    frames_without_pose: int = 0
    pose_problem: str = ""
    #: The clock of the slick's drift (the fleet's); each sighting is (clock time, centroid east, north).
    clock: Callable[[], float] = time.time
    sightings: deque[tuple[float, float, float]] = field(default_factory=lambda: deque(maxlen=MAX_SIGHTINGS))
    fused_at: list[float] = field(default_factory=list)
    _map: OilMap | None = None

    def reset(self) -> None:
        self._map = empty_map(self.enu)
        self.frames_fused = 0
        self.fused_at.clear()

    def fused_age_s(self) -> float:
        """How long ago, on average, the fused frames were taken (the age of the fused slick's outline)."""
        return max(self.clock() - sum(self.fused_at) / len(self.fused_at), 0.0) if self.fused_at else 0.0

    def fused(self) -> Spill | None:
        if self._map is None or self._map.logodds.size == 0:
            return None
        return map_to_spill(self._map)

    async def run(self) -> None:
        """Read frames forever (reopening the source when it ends or fails)."""
        self.reset()
        while True:
            try:
                await self._consume(self.frames())
            except (GroundStationError, OSError) as exc:
                log.warning("camera: %s; reopening in 1 s", exc)
            await asyncio.sleep(1.0)

    async def _consume(self, source: FrameSource) -> None:
        latest: list[tuple[float, np.ndarray, float, VehicleState | None]] = []
        ready = asyncio.Event()

        async def reader() -> None:
            async for stamp, frame in source:
                self.frames_seen += 1
                # the arrival time (and, without a history, the state then); the pose is looked up
                # only for the frames analysed, not for those the detector drops when behind
                latest[:] = [(stamp, frame, time.monotonic(), None if self.history else self.pose())]
                ready.set()

        task = asyncio.create_task(reader())
        try:
            while not task.done():
                waiter = asyncio.ensure_future(ready.wait())
                await asyncio.wait({waiter, task}, return_when=asyncio.FIRST_COMPLETED)
                waiter.cancel()
                if not latest:
                    continue
                ready.clear()
                stamp, frame, arrived, state = latest.pop()
                await self._analyse(stamp, frame, self._pose_for(arrived, state))
            task.result()
        finally:
            task.cancel()

    def _pose_for(self, arrived_s: float, state: VehicleState | None) -> CameraPose | None:
        """The UAV's pose when a frame arriving at ``arrived_s`` (monotonic) was taken, the camera's latency
        earlier; without a history, ``state`` (the UAV's latest state at the frame's arrival)."""
        if self.history is None:
            return pose_from_state(state, self.enu) if state is not None and usable(state) else None
        try:
            return pose_at(self.history(), arrived_s - self.latency_s, self.enu)
        except PoseError as exc:
            self.frames_without_pose += 1
            if str(exc) != self.pose_problem:
                log.info("camera: frame not georeferenced: %s", exc)
            self.pose_problem = str(exc)
            return None

    async def _analyse(self, stamp: float, frame: np.ndarray, pose: CameraPose | None) -> None:
        loop = asyncio.get_running_loop()
        result = await loop.run_in_executor(self.executor, analyse_frame, frame, pose, self.camera, self.enu,
                                            self.modality)
        self.frames_analysed += 1
        self.last = result
        footprint = None
        if result.footprint_enu is not None and not result.footprint_enu.is_empty:
            footprint = {"type": "Feature", "geometry": mapping(self.enu.geom_to_wgs84(result.footprint_enu)),
                         "properties": {"layer": "footprint", "alt_m": pose.alt_m if pose else None}}
        self.feed.publish(result.jpeg, footprint)
        if result.slick_enu is not None and result.whole_slick_in_view and not result.slick_enu.geometry.is_empty:
            centre = result.slick_enu.geometry.centroid      # the whole slick: its centre moves with the drift
            self.sightings.append((self.clock(), float(centre.x), float(centre.y)))
        if result.slick_enu is not None and pose is not None and self._map is not None and self.fuse_enabled(pose):
            self._map = await loop.run_in_executor(self.executor, fuse, self._map, result.slick_enu, pose,
                                                   self.camera, f"camera:{stamp:.3f}")
            self.frames_fused += 1
            self.fused_at.append(self.clock())
            fused = await loop.run_in_executor(self.executor, map_to_spill, self._map)
            if not fused.geometry.is_empty:
                self.detections.update(fused, {"frames": self.frames_analysed, "in_view": result.whole_slick_in_view,
                                               "slicks_in_frame": len(result.detection.slicks)})
