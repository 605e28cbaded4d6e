"""The camera watcher: frames + the UAV's telemetry -> detection -> fused slick close to the truth."""

from __future__ import annotations

import asyncio
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest
from shapely.geometry import Point

from groundstation.errors import PoseError
from groundstation.geo import leixoes
from groundstation.model import CameraPose, VehicleState
from groundstation.service.camera import CameraFeed
from groundstation.service.detections import Detections
from groundstation.service.events import EventBus
from groundstation.service.spills import SpillService
from groundstation.service.store import Store
from groundstation.service.watcher import CameraWatcher, pose_at, pose_from_state
from groundstation.sim.render import Scene, random_slick, render_frame


async def test_watcher_fuses_frames_into_the_true_slick(tmp_path) -> None:  # type: ignore[no-untyped-def]
    frame = leixoes()
    truth = random_slick(np.random.default_rng(3), (40.0, 30.0), 30.0, lobes=4)
    lon, lat = frame.to_wgs84(40.0, 30.0)
    state = VehicleState("uav1", "uav", time_s=0.0, lat_deg=float(lat), lon_deg=float(lon), alt_m=70.0,
                         heading_deg=30.0, roll_deg=0.0, pitch_deg=0.0)
    pose = pose_from_state(state, frame)
    assert abs(pose.east_m - 40.0) < 0.01 and abs(pose.north_m - 30.0) < 0.01 and pose.yaw_deg == 30.0
    images = [render_frame(Scene.with_slicks(truth), CameraPose(40.0, 30.0, 70.0, 0, 0, 30.0, float(i)), seed=i)
              for i in range(3)]

    async def frames():  # type: ignore[no-untyped-def]
        for i, image in enumerate(images):
            yield float(i), image
            await asyncio.sleep(0.05)

    bus, store = EventBus(), Store(tmp_path / "gs.sqlite3")
    executor = ThreadPoolExecutor(2)
    feed = CameraFeed()
    detections = Detections(SpillService(store, bus, executor), bus)
    watcher = CameraWatcher(frames=frames, pose=lambda: state, enu=frame, executor=executor, feed=feed,
                            detections=detections)
    watcher.reset()
    await watcher._consume(frames())
    assert watcher.frames_analysed >= 1 and feed.latest()[:2] == b"\xff\xd8"
    assert watcher.last is not None and watcher.last.whole_slick_in_view
    fused = watcher.fused()
    assert fused is not None and detections.latest is not None
    iou = fused.geometry.intersection(truth).area / fused.geometry.union(truth).area
    assert iou > 0.85, iou
    assert feed.current_footprint()["geometry"]["type"] == "Polygon"
    assert fused.geometry.buffer(1.0).contains(Point(40.0, 30.0))
    executor.shutdown()
    store.close()


def _state_at(frame, east_m: float, north_m: float, alt_m: float = 70.0, heading_deg: float = 0.0) -> VehicleState:  # type: ignore[no-untyped-def]
    lon, lat = frame.to_wgs84(east_m, north_m)
    return VehicleState("uav1", "uav", time_s=0.0, lat_deg=float(lat), lon_deg=float(lon), alt_m=alt_m,
                        heading_deg=heading_deg, roll_deg=0.0, pitch_deg=0.0)


def test_pose_at_interpolates_the_recent_telemetry_and_refuses_what_it_cannot_vouch_for() -> None:
    frame = leixoes()
    history = [(100.0, _state_at(frame, 0.0, 0.0, heading_deg=10.0)),
               (100.2, _state_at(frame, 2.0, 1.0, alt_m=1.5)),  # 1.5 m: still usable
               (100.4, _state_at(frame, 4.0, 2.0, heading_deg=30.0)),
               (100.5, _state_at(frame, 9.0, 9.0, alt_m=0.5))]   # on deck: not usable
    mid = pose_at(history, 100.3, frame)
    assert mid.east_m == pytest.approx(3.0, abs=0.01) and mid.north_m == pytest.approx(1.5, abs=0.01)
    assert mid.alt_m == pytest.approx(35.75, abs=0.01) and 10.0 < mid.yaw_deg < 30.0
    with pytest.raises(PoseError, match="no telemetry"):
        pose_at(history, 101.5, frame)      # 1.1 s past the newest usable sample
    with pytest.raises(PoseError, match="no telemetry received"):
        pose_at(history, 110.0, frame)      # nothing within the window
    with pytest.raises(PoseError, match="gap"):
        pose_at([history[0], (101.5, history[2][1])], 100.8, frame)


async def test_watcher_takes_each_frames_pose_from_the_history_less_the_latency(tmp_path) -> None:  # type: ignore[no-untyped-def]
    """The UAV moved 400 m in the last second: a frame is georeferenced where the UAV was when it was taken
    (arrival - latency), not where the latest state puts it; with stale telemetry it is not georeferenced."""
    frame = leixoes()
    truth = random_slick(np.random.default_rng(3), (40.0, 30.0), 30.0, lobes=4)
    image = render_frame(Scene.with_slicks(truth), CameraPose(40.0, 30.0, 70.0, 0, 0, 30.0, 0.0), seed=1)

    async def frames():  # type: ignore[no-untyped-def]
        for i in range(3):
            yield float(i), image
            await asyncio.sleep(0.05)

    bus, store = EventBus(), Store(tmp_path / "gs.sqlite3")
    executor = ThreadPoolExecutor(2)
    detections = Detections(SpillService(store, bus, executor), bus)
    latency = 1.0

    def history():  # type: ignore[no-untyped-def]
        now = time.monotonic()  # at (now - 1 s) over the slick, now 400 m east of it
        return [(now - 1.5, _state_at(frame, 40.0, 30.0, heading_deg=30.0)),
                (now - 0.5, _state_at(frame, 40.0, 30.0, heading_deg=30.0)),
                (now, _state_at(frame, 440.0, 30.0, heading_deg=30.0))]

    latest = _state_at(frame, 440.0, 30.0, heading_deg=30.0)
    watcher = CameraWatcher(frames=frames, pose=lambda: latest, enu=frame, executor=executor, feed=CameraFeed(),
                            detections=detections, history=history, latency_s=latency)
    watcher.reset()
    await watcher._consume(frames())
    fused = watcher.fused()
    assert watcher.frames_without_pose == 0 and fused is not None
    assert fused.geometry.intersection(truth).area / fused.geometry.union(truth).area > 0.85

    stale = CameraWatcher(frames=frames, pose=lambda: latest, enu=frame, executor=executor, feed=CameraFeed(),
                          detections=detections, history=lambda: [(time.monotonic() - 30.0, latest)])
    stale.reset()
    await stale._consume(frames())
    assert stale.frames_without_pose >= 1 and stale.frames_fused == 0 and "no telemetry" in stale.pose_problem
    executor.shutdown()
    store.close()
