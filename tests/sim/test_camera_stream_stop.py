"""Stopping the mock camera stream with clients attached: each client sees its stream end, and asyncio
reports nothing (a cancelled connection handler makes 3.11's streams log a CancelledError traceback)."""

from __future__ import annotations

import asyncio
from typing import Any

from shapely.geometry import Point

from groundstation.model import CameraModel, CameraPose, GeoPoint
from groundstation.sim.camera_stream import BOUNDARY, CameraStream
from groundstation.sim.world import SimClock, World

SMALL = CameraModel(width_px=322, height_px=241, fx_px=142.06, fy_px=142.06, cx_px=161.0, cy_px=120.5)


async def test_stop_ends_every_client_quietly() -> None:
    loop = asyncio.get_running_loop()
    reported: list[dict[str, Any]] = []
    loop.set_exception_handler(lambda _loop, context: reported.append(context))
    try:
        world = World(clock=SimClock(1.0), slick=Point(0, 0).buffer(15.0))
        stream = await CameraStream(world, lambda: (CameraPose(0.0, 0.0, 60.0, time_s=world.clock.now()),
                                                    GeoPoint(41.18, -8.70, 60.0)), SMALL, fps=10.0).start()
        clients = []
        for _ in range(2):
            reader, writer = await asyncio.open_connection("127.0.0.1", stream.port)
            writer.write(b"GET /stream.mjpg HTTP/1.0\r\n\r\n")
            await writer.drain()
            await asyncio.wait_for(reader.readuntil(f"--{BOUNDARY}".encode()), 60.0)   # a frame is streaming
            clients.append((reader, writer))
        await asyncio.wait_for(stream.stop(), 30.0)
        for reader, writer in clients:
            rest = await asyncio.wait_for(reader.read(), 30.0)          # to the end: the server closed it
            assert reader.at_eof(), len(rest)
            writer.close()
        await asyncio.sleep(0.1)                                        # done-callbacks have run
        assert reported == [], [c.get("message") for c in reported]
        try:                                                            # nothing listens any more
            await asyncio.open_connection("127.0.0.1", stream.port)
            raise AssertionError("the stream still accepts connections after stop()")
        except OSError:
            pass
    finally:
        loop.set_exception_handler(None)
