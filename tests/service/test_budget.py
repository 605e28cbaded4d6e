"""Issue #17, "resource exhaustion within the schema": the work budget (legs, clipping, sorties, ASV waypoints)
was checked for POST /api/plans only; POST /api/operation/plan and the operation's replan planned whatever they
were given (a 0.5 m swath over the 2.7 km2 slick: 4,500 legs). Now every path answers 422 before planning,
saying what is too big and what to change. A real service (uvicorn, SQLite), restarted on the same data.
"""

from __future__ import annotations

import json
import time
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from dataclasses import replace
from pathlib import Path
from typing import Any

import httpx
import pytest

from service_kit import TOKEN, Live, wait_for
from support import shared_path

from groundstation.service.app import build_services, create_app
from groundstation.service.config import config_from_mapping
from groundstation.service.pipeline import OperationSettings, attach_pipeline
from groundstation.service.plans import PlanRequest
from groundstation.service.server import running

pytestmark = pytest.mark.timeout(120)

#: The operation's plan settings of the second start: a 0.5 m swath across the large slick, about 4,500 legs.
NARROW = PlanRequest(spill_id=0, swath_width_m=0.5, sweep_angle_deg=0.0)


@asynccontextmanager
async def _service(data_dir: Path, settings: OperationSettings) -> AsyncIterator[Live]:
    config = config_from_mapping({"data_dir": str(data_dir), "token": TOKEN, "static_dir": None})
    services = build_services(config, env={})
    attach_pipeline(services, settings)
    async with running(create_app(services)) as server, httpx.AsyncClient(base_url=server.url, timeout=30.0) as client:
        yield Live(server, services, client)


async def _operation(live: Live) -> dict[str, Any]:
    return dict((await live.get("/api/operation")).json())


async def test_operation_plan_and_replan_are_refused_over_the_work_budget_before_planning(tmp_path: Path) -> None:
    large = json.loads(shared_path("scenarios", "large-slick.geojson").read_text())
    data = tmp_path / "data"
    async with _service(data, OperationSettings()) as live:
        spill = (await live.post("/api/spills", files={"file": ("large.geojson", json.dumps(large).encode())})).json()
        r = await live.post("/api/operation/plan", json={"spill_id": spill["id"]})
        assert r.status_code == 200, r.text          # the default swath (8 m) is within the budget
        # no vehicle is configured: the planning itself fails, the operation keeps its spill
        await wait_for(lambda: _is_failed(live), 30)

    async with _service(data, OperationSettings(plan=NARROW)) as live:
        assert (await _operation(live))["state"] == "failed"
        started = time.monotonic()
        r = await live.post("/api/operation/plan", json={"spill_id": spill["id"]})
        assert r.status_code == 422, r.text
        assert "spray legs" in r.json()["message"] and "widen the swath" in r.json()["message"], r.text
        r = await live.post("/api/operation/replan")
        assert r.status_code == 422, r.text
        assert "spray legs" in r.json()["message"] and "widen the swath" in r.json()["message"], r.text
        assert time.monotonic() - started < 10        # refused from the estimate, not after planning
        op = await _operation(live)
        assert op["state"] == "failed" and op["spill_id"] == spill["id"]       # nothing moved
        assert (await live.get("/api/plans")).json() == []

        # the planner's own entry checks it too, whoever calls it (the operation's planning step does)
        from groundstation.errors import PlanningError

        with pytest.raises(PlanningError, match="spray legs"):
            await live.services.plans.create(replace(NARROW, spill_id=spill["id"]))


async def _is_failed(live: Live) -> bool:
    return (await _operation(live))["state"] == "failed"
