"""The real service with the project's mock vehicles, for the browser tests.

One asyncio loop in a background thread runs the mock PX4 UAV and the mock ArduPilot
ASV (``groundstation.sim``) on loopback UDP, the real links (MAVSDK for the UAV,
pymavlink for the ASV) and the real FastAPI app under uvicorn on 127.0.0.1 (it mounts the
dashboard from ``web_root()``). The test thread drives Chromium and reads the API back
with httpx; the only reach into the simulation is fault injection on the mocks, as the
mocks' own tests do.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import threading
import time
import warnings
from collections.abc import AsyncIterator
from dataclasses import replace
from pathlib import Path
from typing import Any

import httpx

from support import free_udp_port
from groundstation.geo import LEIXOES_LAT, LEIXOES_LON, LocalFrame
from groundstation.model import GeoPoint

log = logging.getLogger(__name__)

TOKEN = "browser-test-token-0123456789"
STOP_TIMEOUT_S = 20.0
SPEED = 4.0  # simulated seconds per wall second: vehicles visibly move within seconds


class MockSystem:
    """``with MockSystem(data_dir) as system``: the service at ``system.url`` with uav1 and asv1."""

    vehicle_ids = ("uav1", "asv1")

    def __init__(self, data_dir: Path, slick_file: Path, asv_signing_key: bytes | None = None,
                 asv_params: dict[str, float] | None = None) -> None:
        """``asv_signing_key``: the mock ASV and its link sign (MAVLink 2); ``asv_params``: the mock ASV's
        parameters set before the service connects (e.g. ``{"FS_GCS_ENABLE": 1}``)."""
        self.data_dir = data_dir
        self.slick_file = slick_file
        self.asv_signing_key = asv_signing_key
        self.asv_params = asv_params or {}
        self.token = TOKEN
        self.url = ""
        self.loop = asyncio.new_event_loop()
        self.thread = threading.Thread(target=self.loop.run_forever, name="mock-system", daemon=True)
        self._stack: contextlib.AsyncExitStack | None = None
        self.uav: Any = None
        self.asv: Any = None
        self.asv_address: tuple[str, int] | None = None   # where the service's ASV link listens
        self.client: httpx.Client | None = None

    # ------------------------------------------------------------ lifecycle (test thread)
    def __enter__(self) -> MockSystem:
        self.thread.start()
        try:
            self._call(self._start(), timeout=120)
        except BaseException:
            self.__exit__()
            raise
        self.client = httpx.Client(base_url=self.url, timeout=60.0,
                                   headers={"Authorization": f"Bearer {self.token}"})
        return self

    def __exit__(self, *exc: object) -> None:
        if self.client is not None:
            self.client.close()
        try:
            if self._stack is not None:
                started = time.monotonic()
                try:
                    self._call(self._stack.aclose(), timeout=STOP_TIMEOUT_S)
                except TimeoutError:
                    self._call(self._cancel_stuck(), timeout=10)
                self._call(self._cancel_leftovers(), timeout=10)
                log.info("mock system stopped in %.1f s", time.monotonic() - started)
        finally:
            self.loop.call_soon_threadsafe(self.loop.stop)
            self.thread.join(timeout=10)
            if not self.thread.is_alive():
                self.loop.close()

    async def _cancel_leftovers(self) -> None:
        """After a clean stop: end what is still parked (a WebSocket's queue getter ...) and the
        async generators, so nothing is left to be collected after the loop is closed."""
        me = asyncio.current_task()
        rest = [t for t in asyncio.all_tasks() if t is not me]
        for task in rest:
            task.cancel()
        if rest:
            await asyncio.wait(rest, timeout=5)
        await self.loop.shutdown_asyncgens()

    async def _cancel_stuck(self) -> None:
        """The service did not stop in time: say which tasks hung, then cancel them all.

        Leaving them would keep the loop thread alive into interpreter shutdown (which
        aborts the whole pytest run).
        """
        me = asyncio.current_task()
        stuck = [t for t in asyncio.all_tasks() if t is not me]
        names = sorted({t.get_name() for t in stuck})
        warnings.warn(f"the service did not stop within {STOP_TIMEOUT_S:.0f} s; stuck tasks: {names}",
                      RuntimeWarning, stacklevel=1)
        for task in stuck:
            task.cancel()
        await asyncio.wait(stuck, timeout=5)

    def _call(self, coro: Any, timeout: float) -> Any:
        return asyncio.run_coroutine_threadsafe(coro, self.loop).result(timeout)

    # ------------------------------------------------------------ in the loop
    async def _start(self) -> None:
        from groundstation.links.asv import AsvLink, AsvLinkConfig
        from groundstation.links.px4 import Px4Link
        from groundstation.service.app import build_services, create_app
        from groundstation.service.config import config_from_mapping
        from groundstation.service.server import running
        from groundstation.sim.asv import MockASV
        from groundstation.sim.px4 import MockPX4, Px4Config
        from groundstation.sim.world import SimClock, World

        stack = contextlib.AsyncExitStack()
        self._stack = stack
        uav_port, asv_port = free_udp_port(), free_udp_port()
        world = World(frame=LocalFrame(LEIXOES_LAT, LEIXOES_LON), clock=SimClock(SPEED))
        # Both start south-west of the scenarios' slicks, a little apart.
        uav_home = GeoPoint(LEIXOES_LAT - 0.0012, LEIXOES_LON - 0.0010, 0.0)
        asv_home = GeoPoint(LEIXOES_LAT - 0.0014, LEIXOES_LON - 0.0004, 0.0)
        self.uav = await stack.enter_async_context(_started(MockPX4(
            world=world, config=replace(Px4Config(), target=("127.0.0.1", uav_port), home=uav_home))))
        asv = MockASV(target=("127.0.0.1", asv_port), home=asv_home, world=world, signing_key=self.asv_signing_key)
        asv.ardupilot.params.update({k: float(v) for k, v in self.asv_params.items()})
        self.asv = await stack.enter_async_context(_started(asv))
        self.asv_address = ("127.0.0.1", asv_port)
        links = {
            "uav1": Px4Link("uav1", f"udpin://127.0.0.1:{uav_port}"),
            "asv1": AsvLink("asv1", AsvLinkConfig(listen=self.asv_address, signing_key=self.asv_signing_key)),
        }
        config = config_from_mapping({
            "data_dir": str(self.data_dir), "token": self.token, "auto": False,
            "vehicles": [
                {"vehicle_id": "uav1", "kind": "uav", "url": f"udpin://127.0.0.1:{uav_port}"},
                {"vehicle_id": "asv1", "kind": "asv", "url": f"udpin:127.0.0.1:{asv_port}"},
            ],
        })
        services = build_services(config, link_factory=lambda v: links[v.vehicle_id], env={})
        server = await stack.enter_async_context(running(create_app(services)))
        self.url = server.url
        await self._until_connected()

    async def _until_connected(self, timeout_s: float = 90.0) -> None:
        async with httpx.AsyncClient(base_url=self.url, timeout=10.0) as client:
            async def both() -> None:
                while True:
                    vehicles = (await client.get("/api/health")).json()["vehicles"]
                    if all(vehicles.get(v) == "connected" for v in self.vehicle_ids):
                        return
                    await asyncio.sleep(0.3)

            await asyncio.wait_for(both(), timeout_s)

    # ------------------------------------------------------------ the API (test thread)
    def get(self, path: str) -> Any:
        assert self.client is not None
        response = self.client.get(path)
        response.raise_for_status()
        return response.json()

    def post(self, path: str, body: Any = None, **kw: Any) -> Any:
        assert self.client is not None
        response = self.client.post(path, json=body, **kw) if body is not None else self.client.post(path, **kw)
        if response.status_code >= 400:
            raise AssertionError(f"POST {path} -> {response.status_code}: {response.text}")
        return response.json()

    def upload_slick(self) -> int:
        with self.slick_file.open("rb") as f:
            spill = self.post("/api/spills", files={"file": (self.slick_file.name, f, "application/geo+json")})
        return int(spill["id"])

    def approved_plan(self) -> int:
        """A slick, a plan and its approval through the API (as another operator would)."""
        spill_id = self.upload_slick()
        plan = self.post("/api/plans", {"spill_id": spill_id})
        self.post(f"/api/plans/{plan['id']}/approve", {})
        return int(plan["id"])

    def start_operation(self) -> int:
        """What an operator does before the demo screenshot: plan, approve, upload, start both."""
        plan_id = self.approved_plan()
        for vid in self.vehicle_ids:
            self.post(f"/api/vehicles/{vid}/commands", {"command": "upload", "plan_id": plan_id})
        for vid in self.vehicle_ids:
            self.post(f"/api/vehicles/{vid}/commands", {"command": "start"})
        return plan_id

    def refuse_uploads(self, vehicle_id: str) -> str:
        """Make the mock vehicle refuse mission uploads; returns the MAV_MISSION_RESULT it answers."""
        assert vehicle_id == "asv1", "only the ASV's refusal is wired here"
        self.loop.call_soon_threadsafe(setattr, self.asv.faults, "mission_reject", "NO_SPACE")
        return "NO_SPACE"


@contextlib.asynccontextmanager
async def _started(mock: Any) -> AsyncIterator[Any]:
    await mock.start()
    try:
        yield mock
    finally:
        await mock.stop()


def write_slick(path: Path, scenario: Path) -> Path:
    """A scenario (GeoJSON) as the operator's slick file."""
    path.write_text(json.dumps(json.loads(scenario.read_text())))
    return path
