"""What the two whole-operation acceptance runs share: the slick and the launch points, the ``serve``
process with ``auto = true``, and the operation driven through the REST API. The fixed ports' lock is the
``the_fixed_ports`` fixture of this folder's conftest.

The homes are those the issues name: PX4 200 m south of the slick, the boat 60 m south and 80 m east.
"""

from __future__ import annotations

import asyncio
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import httpx
import pytest
from shapely.geometry import shape

from service_kit import ServiceProcess, toml_config, wait_for
from support import SCENARIOS, free_tcp_port

#: metres per degree of latitude (for "200 m south")
M_PER_DEG = 111_320.0
SLICK = SCENARIOS / "thesis-blob.geojson"
#: How long both links may take to connect (s): PX4's EKF and ArduRover's GPS lock come first.
CONNECT_S = 300.0


@dataclass
class Scene:
    slick_fc: dict[str, Any]
    slick: Any                              # shapely, WGS84
    uav_home: tuple[float, float]           # lat, lon
    asv_home: tuple[float, float]


def scene() -> Scene:
    if not SLICK.exists():
        pytest.skip(f"shared scenario not found: {SLICK}")
    slick_fc = json.loads(SLICK.read_text())
    slick = shape(slick_fc["features"][0]["geometry"])
    minx, miny, maxx, _ = slick.bounds
    lon_c = (minx + maxx) / 2.0
    return Scene(slick_fc, slick, uav_home=(miny - 200.0 / M_PER_DEG, lon_c),
                 asv_home=(miny - 60.0 / M_PER_DEG, lon_c + 80.0 / (M_PER_DEG * math.cos(math.radians(miny)))))


def serve(tmp_path: Path, token: str, vehicles: list[dict[str, Any]]) -> ServiceProcess:
    """``groundstation serve`` with ``auto = true`` on a free port, started."""
    port = free_tcp_port()
    config_path = tmp_path / "groundstation.toml"
    config_path.write_text(toml_config({"port": port, "data_dir": str(tmp_path / "data"), "token": token,
                                        "auto": True}, vehicles))
    service = ServiceProcess(config_path, f"http://127.0.0.1:{port}", tmp_path / "service.log")
    service.start()
    return service


async def connected(client: httpx.AsyncClient) -> bool:
    try:
        links = (await client.get("/api/health")).json()["vehicles"]
    except httpx.HTTPError:
        return False
    return bool(links) and all(v == "connected" for v in links.values())


@dataclass
class Outcome:
    op: dict[str, Any]
    story: str                              # the events, one line each
    plan: dict[str, Any]
    missions: list[dict[str, Any]]
    details: dict[int, dict[str, Any]]      # mission id -> GET /api/missions/{id}


async def run_operation(service: ServiceProcess, token: str, slick_fc: dict[str, Any], wait_s: float) -> Outcome:
    """Post the slick, plan the operation, wait until it ends (or ``wait_s``), and read what the service says."""
    async with httpx.AsyncClient(base_url=service.url, headers={"Authorization": f"Bearer {token}"},
                                 timeout=30.0) as client:
        try:            # generous: both autopilots and the UAV link's own process start on a busy machine
            await wait_for(lambda: connected(client), CONNECT_S, 0.5)
        except asyncio.TimeoutError:
            try:
                health = (await client.get("/api/health")).json()
            except httpx.HTTPError as exc:
                health = f"no answer ({exc!r})"
            raise AssertionError(f"the service's links were not all connected within {CONNECT_S:.0f} s: health "
                                 f"{health}\n{service.log_tail(60)}") from None
        r = await client.post("/api/spills", json=slick_fc)
        assert r.status_code == 201, r.text
        r = await client.post("/api/operation/plan", json={"spill_id": r.json()["id"]})
        assert r.status_code == 200, r.text

        async def ended() -> dict[str, Any] | None:
            assert service.proc.poll() is None, f"the service exited:\n{service.log_tail(60)}"
            try:
                op = (await client.get("/api/operation")).json()
            except httpx.HTTPError:
                return None                  # a busy machine: ask again
            return op if op["state"] in ("completed", "failed") or op.get("held") else None
        try:
            op = await wait_for(ended, wait_s, 1.0)
        except asyncio.TimeoutError:
            op = (await client.get("/api/operation")).json()
        events = (await client.get("/api/events", params={"limit": 10000})).json()
        story = "\n".join(f"{e['kind']}: {e['message']}" for e in events if e["kind"] != "resync")
        plan, missions, details = {}, [], {}
        if op.get("plan_id") is not None:
            plan = (await client.get(f"/api/plans/{op['plan_id']}")).json()
            missions = (await client.get("/api/missions", params={"plan_id": op["plan_id"]})).json()
            for m in missions:
                details[m["id"]] = (await client.get(f"/api/missions/{m['id']}")).json()
    return Outcome(op, story, plan, missions, details)
