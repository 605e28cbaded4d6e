"""The mock UAV's camera as an MJPEG stream on loopback: OpenCV opens it like a real camera."""

from __future__ import annotations

import asyncio

import cv2
import httpx
from shapely.geometry import Point

from support import free_udp_port
from groundstation.model import CameraModel
from groundstation.sim.camera_stream import CameraStream, mock_pose_source
from groundstation.sim.px4 import MockPX4, Px4Config
from groundstation.sim.px4_flight import Px4Mode
from groundstation.sim.world import SimClock, World

SMALL = CameraModel(width_px=322, height_px=241, fx_px=142.06, fy_px=142.06, cx_px=161.0, cy_px=120.5)


def read_two_frames(url: str) -> list[tuple[int, int]]:
    cap = cv2.VideoCapture(url)
    try:
        shapes = []
        for _ in range(2):
            ok, frame = cap.read()
            assert ok, f"OpenCV could not read {url}"
            shapes.append(frame.shape[:2])
        return shapes
    finally:
        cap.release()


async def test_stream_opens_in_opencv_and_parts_carry_the_pose() -> None:
    world = World(clock=SimClock(50.0), slick=Point(0, 0).buffer(15.0))
    async with MockPX4(world, Px4Config(target=("127.0.0.1", free_udp_port()))) as mock:
        mock.params.values["MIS_TAKEOFF_ALT"] = (30.0, mock.params.values["MIS_TAKEOFF_ALT"][1])
        mock.arm()
        mock.request_mode(Px4Mode.AUTO_TAKEOFF)
        async with CameraStream(world, mock_pose_source(mock), SMALL, fps=10.0) as stream:
            first = await stream.next_frame()
            assert first.pose.alt_m < 30.0
            shapes = await asyncio.to_thread(read_two_frames, stream.url)
            assert shapes == [(241, 322), (241, 322)]
            async with httpx.AsyncClient() as client:
                reply = await client.get(f"http://127.0.0.1:{stream.port}/frame.jpg")
                pose = (await client.get(f"http://127.0.0.1:{stream.port}/pose")).json()
            assert reply.headers["content-type"] == "image/jpeg"
            east, north, alt = (float(v) for v in reply.headers["x-pose"].split(",")[:3])
            assert abs(east - mock.model.state.east) < 1.0 and 0.0 <= alt <= 30.5
            assert float(reply.headers["x-sim-time"]) <= world.clock.now()
            assert pose["index"] >= int(reply.headers["x-frame-index"])
            assert stream.frames_rendered >= 2
