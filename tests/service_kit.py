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
