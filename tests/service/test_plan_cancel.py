"""Issue #17: "two such plans block every other plan (the worker pool is full; work goes on after the client
gave up)". Cancelling a plan used to drop its result while the planner thread ran on; now each plan runs in a
process of its own (service/plan_worker.py), killed when the plan is cancelled.

Real service, the mock vehicles over UDP: two long plans (the large slick at a 1 m swath, within the work
budget) whose clients give up after a second; their processes must be gone within seconds, and a small plan
right after must answer at once (with the old threads it queued behind both).
"""

from __future__ import annotations

import asyncio
import json
import time
from typing import Any

import httpx
import pytest

from service_kit import Live, Mocks, wait_for
from support import shared_path

pytestmark = pytest.mark.timeout(240)

#: Seconds for a killed planner process to be gone, on a busy machine.
GONE_S = 10.0


def _alive(pid: int) -> bool:
    """Running (not gone, not a zombie waiting to be reaped)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except FileNotFoundError:
        return False


async def _give_up_on(live: Live, body: dict[str, Any]) -> None:
    with pytest.raises(httpx.ReadTimeout):
        await live.post("/api/plans", json=body, timeout=httpx.Timeout(30.0, read=1.5))


async def test_plans_whose_clients_left_are_killed_and_a_small_plan_answers_at_once(
        make_service: Any, mocks: Mocks, blob_geojson: dict[str, Any]) -> None:
    large = json.loads(shared_path("scenarios", "large-slick.geojson").read_text())
    async with make_service(vehicles=mocks.vehicles) as live:
        planner = live.services.plans.planner
        big = (await live.post("/api/spills", files={"file": ("large.geojson", json.dumps(large).encode())})).json()
        small = (await live.post("/api/spills", json=blob_geojson)).json()
        heavy = {"spill_id": big["id"], "swath_width_m": 1.0}

        leaving = [asyncio.create_task(_give_up_on(live, heavy)) for _ in range(2)]
        pids = await wait_for(lambda: len(planner.running) == 2 and list(planner.running), 60, 0.05)
        assert all(_alive(pid) for pid in pids)
        await asyncio.gather(*leaving)                  # both clients gave up; both plans still running
        left = time.monotonic()
        await wait_for(lambda: not any(_alive(pid) for pid in pids), GONE_S, 0.1)
        gone_s = time.monotonic() - left
        assert not planner.running and planner.killed == 2       # killed, not finished on their own

        started = time.monotonic()
        r = await live.post("/api/plans", json={"spill_id": small["id"], "swath_width_m": 12}, timeout=60)
        small_s = time.monotonic() - started
        assert r.status_code == 201, r.text
        assert small_s < 20.0, small_s                  # not queued behind the abandoned ones
        assert [p["id"] for p in (await live.get("/api/plans")).json()] == [r.json()["id"]]   # nothing else stored
        print(f"\nabandoned plans' processes gone {gone_s:.1f} s after their clients left; a small plan then "
              f"answered in {small_s:.1f} s")
