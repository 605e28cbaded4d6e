"""The operation state machine through the API: from a stored spill, operator approval, start, replan."""

from __future__ import annotations

import asyncio
from pathlib import Path
from typing import Any

import httpx
import pytest

from service_kit import TOKEN, Live, Mocks, wait_for
from groundstation.service.app import build_services, create_app
from groundstation.service.config import config_from_mapping
from groundstation.service.server import running
from groundstation.service.pipeline import OperationSettings, attach_pipeline

pytestmark = pytest.mark.timeout(240)


async def _state(live: Live) -> str:
    return str((await live.get("/api/operation")).json()["state"])


async def test_operator_approval_starts_both_vehicles_and_replan_makes_a_new_plan(
        tmp_path: Path, mocks: Mocks, blob_geojson: dict[str, Any]) -> None:
    config = config_from_mapping({"data_dir": str(tmp_path / "data"), "token": TOKEN, "vehicles": mocks.vehicles,
                                  "static_dir": None})
    services = build_services(config, env={})
    operation = attach_pipeline(services, OperationSettings(auto=False))
    async with running(create_app(services)) as server, \
            httpx.AsyncClient(base_url=server.url, timeout=30.0) as client:
        live = Live(server, services, client)
        assert await _state(live) == "idle"
        refused = await live.post("/api/operation/survey", json={"lat_deg": 41.18, "lon_deg": -8.71})
        assert refused.status_code == 409 and "camera" in refused.json()["message"]

        async def connected() -> bool:
            return all(v == "connected" for v in (await live.get("/api/health")).json()["vehicles"].values())
        await wait_for(connected, 60)
        spill = (await live.post("/api/spills", json=blob_geojson)).json()
        r = await live.post("/api/operation/plan", json={"spill_id": spill["id"]})
        assert r.status_code == 200, r.text
        await wait_for(lambda: _awaiting(live), 60)
        plan_id = (await live.get("/api/operation")).json()["plan_id"]
        await asyncio.sleep(1.0)
        assert await _state(live) == "awaiting_approval"           # nothing moves without the operator
        assert (await live.get(f"/api/plans/{plan_id}")).json()["status"] == "draft"
        assert (await live.post(f"/api/plans/{plan_id}/approve")).status_code == 200
        await wait_for(lambda: _is(live, "running"), 60)
        missions = (await live.get("/api/missions", params={"plan_id": plan_id})).json()
        assert {m["status"] for m in missions if m["vehicle_id"] == "asv1"} == {"running"}
        assert len(mocks.asv.mission) >= 3

        r = await live.post("/api/operation/replan")
        assert r.status_code == 200, r.text
        await wait_for(lambda: _awaiting(live), 60)
        new_plan = (await live.get("/api/operation")).json()["plan_id"]
        assert new_plan != plan_id
        kinds = [e["message"] for e in (await live.get("/api/events")).json() if e["kind"] == "operation"]
        assert any("replanning" in k for k in kinds)
    assert operation.state.value == "awaiting_approval"


async def _awaiting(live: Live) -> bool:
    return await _state(live) == "awaiting_approval"


async def _is(live: Live, state: str) -> bool:
    return await _state(live) == state
