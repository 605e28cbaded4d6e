"""A real service on loopback: uvicorn in the test's event loop, SQLite in a temp dir."""

from __future__ import annotations

import json
from collections.abc import AsyncIterator, Callable
from pathlib import Path
from typing import Any

import httpx
import pytest

from service_kit import TOKEN, Live, Mocks
from support import free_udp_port

from groundstation.service.app import build_services, create_app
from groundstation.service.config import config_from_mapping
from groundstation.service.server import running


@pytest.fixture
def make_service(tmp_path: Path) -> Callable[..., Any]:
    """``async with make_service(**config) as live`` - config keys of ServiceConfig, link_factory=..."""
    import contextlib

    @contextlib.asynccontextmanager
    async def make(link_factory: Any = None, clock: Any = None, **values: Any) -> AsyncIterator[Live]:
        values.setdefault("data_dir", tmp_path / "data")
        values.setdefault("token", TOKEN)
        values.setdefault("static_dir", None)
        config = config_from_mapping(values)
        services = build_services(config, link_factory=link_factory, env={}, clock=clock)
        app = create_app(services)
        async with running(app) as server:
            async with httpx.AsyncClient(base_url=server.url, timeout=30.0) as client:
                yield Live(server, services, client)

    return make


@pytest.fixture
async def live(make_service: Callable[..., Any]) -> AsyncIterator[Live]:
    async with make_service() as svc:
        yield svc


SCENARIOS = Path(__file__).resolve().parents[3] / "shared" / "scenarios"


@pytest.fixture
def blob_geojson() -> dict[str, Any]:
    path = SCENARIOS / "thesis-blob.geojson"
    if not path.exists():
        pytest.skip(f"shared scenario not found: {path}")
    return json.loads(path.read_text())


# ---------------------------------------------------------------- mock vehicles over real UDP

@pytest.fixture
async def mocks() -> AsyncIterator[Mocks]:
    from dataclasses import replace

    from groundstation.geo import LEIXOES_LAT, LEIXOES_LON, LocalFrame
    from groundstation.model import GeoPoint
    from groundstation.sim.asv import MockASV
    from groundstation.sim.px4 import MockPX4, Px4Config
    from groundstation.sim.world import SimClock, World

    uav_port, asv_port = free_udp_port(), free_udp_port()
    world = World(frame=LocalFrame(LEIXOES_LAT, LEIXOES_LON), clock=SimClock(20.0))
    uav = MockPX4(world=world, config=replace(Px4Config(), target=("127.0.0.1", uav_port),
                                              home=GeoPoint(LEIXOES_LAT - 0.0012, LEIXOES_LON - 0.0010, 0.0)))
    asv = MockASV(target=("127.0.0.1", asv_port), home=GeoPoint(LEIXOES_LAT - 0.0014, LEIXOES_LON - 0.0004, 0.0),
                  world=world)
    await uav.start()
    await asv.start()
    try:
        yield Mocks(world, uav, asv, [
            {"vehicle_id": "uav1", "kind": "uav", "url": f"udpin://127.0.0.1:{uav_port}"},
            {"vehicle_id": "asv1", "kind": "asv", "url": f"udpin:127.0.0.1:{asv_port}"},
        ])
    finally:
        await asv.stop()
        await uav.stop()
