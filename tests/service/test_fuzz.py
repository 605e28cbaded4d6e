"""A bounded schemathesis run against the real app on a real uvicorn (loopback, real SQLite).

Every operation of the OpenAPI schema gets generated requests, valid and invalid (both generation
modes), all sent with the token so they reach the routes, with the mock UAV and ASV connected (the
planner and the vehicle commands run for real): the run must find no 5xx and no answer outside the
declared statuses, content types, headers and response schemas. Bounded for CI: ``FUZZ_EXAMPLES``
per operation and mode (default 6; raise it for a longer hunt), no shrinking.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import os
import threading
import time
from collections.abc import AsyncIterator, Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest

schemathesis = pytest.importorskip("schemathesis", reason="schemathesis is a test dependency (pip install .[test])")
from hypothesis import HealthCheck, Phase, given, settings  # noqa: E402
from hypothesis.errors import Unsatisfiable  # noqa: E402
from schemathesis import checks as st_checks  # noqa: E402
from schemathesis.generation.modes import GenerationMode  # noqa: E402
from schemathesis.specs.openapi import checks as oas_checks  # noqa: E402

from service_kit import TOKEN  # noqa: E402

from groundstation.service.app import build_services, create_app  # noqa: E402
from groundstation.service.config import config_from_mapping  # noqa: E402
from groundstation.service.server import running  # noqa: E402

pytestmark = pytest.mark.timeout(600)   # 10 examples: 5.4 min with the machine at load 15
EXAMPLES = int(os.environ.get("FUZZ_EXAMPLES", "6"))
AUTH = {"Authorization": f"Bearer {TOKEN}"}
SCENARIO = Path(__file__).resolve().parents[3] / "shared" / "scenarios" / "thesis-blob.geojson"


class ServiceThread:
    """The service in a thread of its own (its own event loop), so the synchronous fuzzer can call it."""

    def __init__(self, data_dir: Path) -> None:
        self.data_dir = data_dir
        self.url = ""
        self._ready = threading.Event()
        self._stop: asyncio.Event | None = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._run, name="fuzzed-service", daemon=True)

    def __enter__(self) -> ServiceThread:
        self._thread.start()
        if not self._ready.wait(60) or self._error is not None:
            raise RuntimeError(f"the service did not start: {self._error}")
        return self

    def __exit__(self, *_: Any) -> None:
        if self._loop is not None and self._stop is not None:
            self._loop.call_soon_threadsafe(self._stop.set)
        self._thread.join(60)

    def _run(self) -> None:
        try:
            asyncio.run(self._serve())
        except BaseException as exc:  # reported to the test through __enter__
            self._error = exc
            self._ready.set()

    async def _serve(self) -> None:
        self._loop = asyncio.get_running_loop()
        self._stop = asyncio.Event()
        async with contextlib.AsyncExitStack() as stack:
            vehicles = await stack.enter_async_context(mock_vehicles())
            config = config_from_mapping({"data_dir": self.data_dir, "token": TOKEN, "static_dir": None,
                                          "vehicles": vehicles})
            server = await stack.enter_async_context(running(create_app(build_services(config, env={}))))
            self.url = server.url
            self._ready.set()
            await self._stop.wait()


@contextlib.asynccontextmanager
async def mock_vehicles() -> AsyncIterator[list[dict[str, Any]]]:
    """The project's mock PX4 UAV and mock ArduPilot ASV on loopback UDP: the planner and the
    vehicle commands are fuzzed against real links, not only the input checks before them."""
    from dataclasses import replace

    from support import free_udp_port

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
        yield [{"vehicle_id": "uav1", "kind": "uav", "url": f"udpin://127.0.0.1:{uav_port}"},
               {"vehicle_id": "asv1", "kind": "asv", "url": f"udpin:127.0.0.1:{asv_port}"}]
    finally:
        await asv.stop()
        await uav.stop()


@pytest.fixture(scope="module")
def service(tmp_path_factory: pytest.TempPathFactory) -> Iterator[ServiceThread]:
    with ServiceThread(tmp_path_factory.mktemp("fuzz") / "data") as svc:
        if SCENARIO.exists():   # a real spill and plan, so the generated ids meet records now and then
            r = httpx.post(svc.url + "/api/spills", json=json.loads(SCENARIO.read_text()), headers=AUTH, timeout=30)
            assert r.status_code == 201, r.text
            r = httpx.post(svc.url + "/api/plans", json={"spill_id": r.json()["id"]}, headers=AUTH, timeout=120)
            assert r.status_code == 201, r.text
        yield svc


#: No 5xx; only declared statuses, content types and headers; bodies that match their schemas.
CHECKS = [st_checks.not_a_server_error, oas_checks.status_code_conformance, oas_checks.content_type_conformance,
          oas_checks.response_headers_conformance, oas_checks.response_schema_conformance]


def _expected_5xx(case: Any, response: Any) -> list[Any]:
    """The one 5xx that is the truth: the MJPEG stream of a service without a camera (503, saying so)."""
    if case.operation.path == "/api/camera/stream.mjpg" and response.status_code == 503 \
            and "no camera is configured" in response.text:
        return [st_checks.not_a_server_error]
    return []


def _fuzz(operation: Any, mode: Any, url: str) -> None:
    """``EXAMPLES`` generated requests to one operation in one mode; the first failing one raises."""
    @given(case=operation.as_strategy(generation_mode=mode))
    @settings(max_examples=EXAMPLES, deadline=None, derandomize=True, database=None,
              phases=[Phase.explicit, Phase.generate], suppress_health_check=list(HealthCheck))
    def run(case: Any) -> None:
        response = case.call(base_url=url, headers=AUTH, timeout=15)
        case.validate_response(response, checks=CHECKS, excluded_checks=_expected_5xx(case, response))

    run()


def test_no_5xx_and_no_schema_violation(service: ServiceThread) -> None:
    # (schemathesis' own pytest loader, from_fixture, fails on pytest 9: '_nodeid'; the operations are
    # driven with Hypothesis directly instead, as its docs show for as_strategy)
    schema = schemathesis.openapi.from_url(service.url + "/openapi.json")
    failures: list[str] = []
    tried = 0
    for result in schema.get_all_operations():
        operation = result.ok()
        for mode in (GenerationMode.POSITIVE, GenerationMode.NEGATIVE):
            started = time.monotonic()
            try:
                _fuzz(operation, mode, service.url)
                tried += 1
            except Unsatisfiable:
                pass   # negative mode of an operation without parameters: nothing to break
            except Exception as exc:  # every operation is tried; all failures are reported together
                failures.append(f"{operation.method.upper()} {operation.path} ({mode.value}): {exc!r}")
            print(f"{operation.method.upper()} {operation.path} {mode.value}: {time.monotonic() - started:.1f} s")
    assert tried >= 20, f"only {tried} operation x mode runs: the schema lost its operations?"
    assert not failures, "\n\n".join(failures)
