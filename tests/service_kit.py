"""Helpers of the service tests (imported by name; the fixtures are in tests/service/conftest.py).

A module of its own, not ``conftest``: several test folders have a conftest.py, and importing
one by that name picks whichever was loaded first.
"""

from __future__ import annotations

import asyncio
import contextlib
import inspect
import json
from collections.abc import AsyncIterator, Callable
from typing import Any

import httpx

from groundstation.service.app import Services
from groundstation.service.server import RunningServer

TOKEN = "test-token-0123456789"


class Live:
    """A running service and an HTTP client pointed at it."""

    def __init__(self, server: RunningServer, services: Services, client: httpx.AsyncClient) -> None:
        self.server = server
        self.services = services
        self.client = client
        self.auth = {"Authorization": f"Bearer {services.token}"}

    async def post(self, path: str, **kw: Any) -> httpx.Response:
        return await self.client.post(path, headers={**self.auth, **kw.pop("headers", {})}, **kw)

    async def get(self, path: str, **kw: Any) -> httpx.Response:
        return await self.client.get(path, **kw)


class Mocks:
    """A mock PX4 UAV and a mock ArduPilot ASV in one simulated world, and the service's vehicle config."""

    def __init__(self, world: Any, uav: Any, asv: Any, vehicles: list[dict[str, Any]]) -> None:
        self.world, self.uav, self.asv, self.vehicles = world, uav, asv, vehicles


async def wait_for(predicate: Callable[[], Any], timeout_s: float = 60.0, every_s: float = 0.2) -> Any:
    """Poll an (async or sync) predicate until it returns something truthy."""

    async def loop() -> Any:
        while True:
            value = predicate()
            if inspect.isawaitable(value):
                value = await value
            if value:
                return value
            await asyncio.sleep(every_s)

    return await asyncio.wait_for(loop(), timeout_s)


@contextlib.asynccontextmanager
async def heard_on_websocket(ws_url: str, token: str) -> AsyncIterator[list[dict[str, Any]]]:
    """Every message of the service's WebSocket (``/api/ws``, the token in the first message), decoded, in a list
    that grows while the body runs."""
    import websockets

    ws = await websockets.connect(f"{ws_url}/api/ws")
    await ws.send(json.dumps({"token": token}))
    heard: list[dict[str, Any]] = []

    async def listen() -> None:
        async for text in ws:
            heard.append(json.loads(text))
    listener = asyncio.create_task(listen())
    try:
        yield heard
    finally:
        listener.cancel()
        await ws.close()


async def all_connected(live: Live) -> bool:
    """Whether every configured vehicle's link is connected (GET /api/health)."""
    return all(v == "connected" for v in (await live.get("/api/health")).json()["vehicles"].values())


async def approved_plan(live: Live, feature: dict[str, Any], swath_width_m: float = 12.0) -> int:
    """Store ``feature`` as a spill, plan it and approve the plan: the plan's id."""
    spill = (await live.post("/api/spills", json=feature)).json()
    r = await live.post("/api/plans", json={"spill_id": spill["id"], "swath_width_m": swath_width_m})
    assert r.status_code == 201, r.text
    plan_id = int(r.json()["id"])
    assert (await live.post(f"/api/plans/{plan_id}/approve")).status_code == 200
    return plan_id


def toml_config(config: dict[str, Any], vehicles: list[dict[str, Any]]) -> str:
    """A ``groundstation serve --config`` file: top-level keys, then one ``[[vehicles]]`` table each."""
    import json

    lines = [f"{k} = {json.dumps(v)}" for k, v in config.items()]
    for v in vehicles:
        lines += ["", "[[vehicles]]", *[f"{k} = {json.dumps(x)}" for k, x in v.items()]]
    return "\n".join(lines) + "\n"


class ServiceProcess:
    """``python -m groundstation serve --config FILE`` as a real process (its output in ``log_path``)."""

    def __init__(self, config_path: Any, url: str, log_path: Any) -> None:
        self.config_path, self.url, self.log_path = config_path, url, log_path
        self.proc: Any = None

    def start(self) -> None:
        import os
        import subprocess
        import sys
        from pathlib import Path

        root = Path(__file__).resolve().parents[1]
        log = open(self.log_path, "ab")
        self.proc = subprocess.Popen([sys.executable, "-m", "groundstation", "serve", "--config",
                                      str(self.config_path)], cwd=root, stdout=log, stderr=log,
                                     env={**os.environ, "PYTHONUNBUFFERED": "1"})
        log.close()

    def kill9(self) -> None:
        import os
        import signal

        os.kill(self.proc.pid, signal.SIGKILL)
        self.proc.wait(10)

    def stop(self) -> None:
        import subprocess

        if self.proc is not None and self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(15)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(5)

    def log_tail(self, lines: int = 80) -> str:
        try:
            with open(self.log_path, errors="replace") as f:
                return "".join(f.readlines()[-lines:])
        except OSError:
            return ""


class TeamMocks:
    """Several mock PX4 UAVs and mock ArduPilot ASVs in one simulated world, and the service's vehicle config
    (``uav1..uavN``, ``asv1..asvM``)."""

    def __init__(self, world: Any, uavs: list[Any], asvs: list[Any], vehicles: list[dict[str, Any]]) -> None:
        self.world, self.uavs, self.asvs, self.vehicles = world, uavs, asvs, vehicles

    def by_id(self) -> dict[str, Any]:
        """vehicle id -> its mock."""
        return {**{f"uav{k + 1}": m for k, m in enumerate(self.uavs)},
                **{f"asv{k + 1}": m for k, m in enumerate(self.asvs)}}


#: Where the team mocks start (degrees from Leixoes' origin, south of the scenarios' slicks, spread apart).
_UAV_OFFSETS = ((-0.0012, -0.0010), (-0.0012, 0.0010), (-0.0016, 0.0), (-0.0010, -0.0020))
_ASV_OFFSETS = ((-0.0014, -0.0004), (-0.0014, 0.0004), (-0.0018, -0.0008), (-0.0018, 0.0008))


@contextlib.asynccontextmanager
async def team_mocks(uavs: int, asvs: int, speed: float = 20.0) -> AsyncIterator[TeamMocks]:
    """``uavs`` MockPX4 and ``asvs`` MockASV on loopback UDP ports of their own (at most 4 of each), started;
    stopped on exit."""
    from dataclasses import replace

    from support import free_udp_port

    from groundstation.geo import LEIXOES_LAT, LEIXOES_LON, LocalFrame
    from groundstation.model import GeoPoint
    from groundstation.sim.asv import MockASV
    from groundstation.sim.px4 import MockPX4, Px4Config
    from groundstation.sim.world import SimClock, World

    world = World(frame=LocalFrame(LEIXOES_LAT, LEIXOES_LON), clock=SimClock(speed))
    started: list[Any] = []
    vehicles: list[dict[str, Any]] = []
    uav_mocks: list[Any] = []
    asv_mocks: list[Any] = []
    try:
        for k in range(uavs):
            port = free_udp_port()
            dlat, dlon = _UAV_OFFSETS[k]
            home = GeoPoint(LEIXOES_LAT + dlat, LEIXOES_LON + dlon, 0.0)
            mock = MockPX4(world=world, config=replace(Px4Config(), vehicle_id=f"uav{k + 1}",
                                                      target=("127.0.0.1", port), home=home))
            await mock.start()
            started.append(mock)
            uav_mocks.append(mock)
            vehicles.append({"vehicle_id": f"uav{k + 1}", "kind": "uav", "url": f"udpin://127.0.0.1:{port}"})
        for k in range(asvs):
            port = free_udp_port()
            dlat, dlon = _ASV_OFFSETS[k]
            mock = MockASV(target=("127.0.0.1", port), world=world,
                           home=GeoPoint(LEIXOES_LAT + dlat, LEIXOES_LON + dlon, 0.0))
            await mock.start()
            started.append(mock)
            asv_mocks.append(mock)
            vehicles.append({"vehicle_id": f"asv{k + 1}", "kind": "asv", "url": f"udpin:127.0.0.1:{port}"})
        yield TeamMocks(world, uav_mocks, asv_mocks, vehicles)
    finally:
        for mock in reversed(started):
            await mock.stop()
