"""kill -9 mid-mission loses nothing acknowledged; on restart the service re-syncs with the vehicles.

The service runs as a real process (``python -m groundstation serve --config ...``); the mock
UAV and ASV run in this test's loop and keep flying while the service is dead.
"""

from __future__ import annotations

import asyncio
import json
import os
import signal
import subprocess
import sys
from pathlib import Path
from typing import Any

import httpx
import pytest

from service_kit import Mocks, wait_for

pytestmark = pytest.mark.timeout(300)
ROOT = Path(__file__).resolve().parents[2]
TOKEN = "durability-token-0123456789"
from support import free_tcp_port


def _toml(config: dict[str, Any], vehicles: list[dict[str, Any]]) -> str:
    lines = [f"{k} = {json.dumps(v)}" for k, v in config.items()]
    for v in vehicles:
        lines += ["", "[[vehicles]]", *[f"{k} = {json.dumps(x)}" for k, x in v.items()]]
    return "\n".join(lines) + "\n"


class ServiceProcess:
    def __init__(self, config_path: Path, url: str, log_path: Path) -> None:
        self.config_path, self.url, self.log_path = config_path, url, log_path
        self.proc: subprocess.Popen[bytes] | None = None

    def start(self) -> None:
        log = self.log_path.open("ab")
        self.proc = subprocess.Popen([sys.executable, "-m", "groundstation", "serve", "--config", str(self.config_path)],
                                     cwd=ROOT, stdout=log, stderr=log, env={**os.environ, "PYTHONUNBUFFERED": "1"})

    def kill9(self) -> None:
        assert self.proc is not None
        os.kill(self.proc.pid, signal.SIGKILL)
        self.proc.wait(10)

    def stop(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(15)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(5)


async def _connected(client: httpx.AsyncClient) -> bool:
    try:
        links = (await client.get("/api/health")).json()["vehicles"]
    except httpx.HTTPError:
        return False
    return bool(links) and all(v == "connected" for v in links.values())


async def test_kill_9_mid_mission_loses_nothing_acknowledged(tmp_path: Path, mocks: Mocks,
                                                            blob_geojson: dict[str, Any]) -> None:
    port = free_tcp_port()
    config_path = tmp_path / "groundstation.toml"
    config_path.write_text(_toml({"port": port, "data_dir": str(tmp_path / "data"), "token": TOKEN,
                                  "link_lost_after_s": 3.0}, mocks.vehicles))
    service = ServiceProcess(config_path, f"http://127.0.0.1:{port}", tmp_path / "service.log")
    headers = {"Authorization": f"Bearer {TOKEN}"}
    acked_spills: list[int] = []
    try:
        service.start()
        async with httpx.AsyncClient(base_url=service.url, headers=headers, timeout=30.0) as client:
            await wait_for(lambda: _connected(client), 90, 0.3)
            spill = (await client.post("/api/spills", json=blob_geojson)).json()
            acked_spills.append(spill["id"])
            plan = (await client.post("/api/plans", json={"spill_id": spill["id"], "swath_width_m": 12})).json()
            assert (await client.post(f"/api/plans/{plan['id']}/approve")).status_code == 200
            for vid in ("uav1", "asv1"):
                r = await client.post(f"/api/vehicles/{vid}/commands", json={"command": "upload", "plan_id": plan["id"]})
                assert r.status_code == 200, r.text
            for vid in ("uav1", "asv1"):
                assert (await client.post(f"/api/vehicles/{vid}/commands", json={"command": "start"})).status_code == 200

            async def asv_underway() -> bool:
                rows = (await client.get("/api/missions", params={"vehicle_id": "asv1"})).json()
                return rows[-1]["current"] >= 2
            await wait_for(asv_underway, 120, 0.3)
            missions_before = {m["id"]: m for m in (await client.get("/api/missions")).json()}
            events_before = (await client.get("/api/events")).json()

            # writes in flight when the process dies: every one that was answered must survive
            small = {"type": "Feature", "properties": {}, "geometry": {"type": "Polygon", "coordinates": [[
                [-8.7160, 41.1780], [-8.7150, 41.1780], [-8.7150, 41.1786], [-8.7160, 41.1786], [-8.7160, 41.1780]]]}}

            async def writer() -> None:
                while True:
                    try:
                        r = await client.post("/api/spills", json=small)
                    except httpx.HTTPError:
                        return
                    if r.status_code == 201:
                        acked_spills.append(r.json()["id"])
            writers = [asyncio.create_task(writer()) for _ in range(4)]
            await wait_for(lambda: len(acked_spills) > 8, 60, 0.05)   # writes flowing (however busy the machine)
            service.kill9()
            await asyncio.gather(*writers)
        assert len(acked_spills) > 5

        await asyncio.sleep(2.0)                       # the vehicles fly on without us
        asv_seq_while_dead = mocks.asv.current_seq
        service.start()
        async with httpx.AsyncClient(base_url=service.url, headers=headers, timeout=30.0) as client:
            await wait_for(lambda: _connected(client), 90, 0.3)
            spills = {s["id"] for s in (await client.get("/api/spills")).json()}
            assert set(acked_spills) <= spills
            got_plan = (await client.get(f"/api/plans/{plan['id']}")).json()
            assert got_plan["status"] == "uploaded" and got_plan["geojson"] == plan["geojson"]
            missions_after = {m["id"]: m for m in (await client.get("/api/missions")).json()}
            assert set(missions_before) <= set(missions_after)
            for mid, before in missions_before.items():
                expected = ("running", "completed") if before["status"] == "running" else (before["status"],)
                assert missions_after[mid]["status"] in expected, (before, missions_after[mid])
                assert missions_after[mid]["current"] >= before["current"]
            events_after = {e["id"]: e for e in (await client.get("/api/events", params={"limit": 10000})).json()}
            for e in events_before:
                assert events_after[e["id"]]["message"] == e["message"]

            async def resynced() -> list[dict[str, Any]]:
                evs = (await client.get("/api/events", params={"since": max(e["id"] for e in events_before),
                                                                "limit": 10000})).json()  # past every spill written
                found = [e for e in evs if e["kind"] == "resync" and "as uploaded" in e["message"]]
                return found if {e["vehicle_id"] for e in found} >= {"asv1", "uav1"} else []
            found = await wait_for(resynced, 60, 0.3)
            assert {e["vehicle_id"] for e in found} >= {"asv1", "uav1"}

            async def progress_followed() -> bool:            # telemetry drives the stored mission again
                rows = (await client.get("/api/missions", params={"vehicle_id": "asv1"})).json()
                return rows[-1]["current"] >= max(asv_seq_while_dead, 1) or rows[-1]["status"] == "completed"
            await wait_for(progress_followed, 60, 0.3)
            vehicles = {v["vehicle_id"]: v for v in (await client.get("/api/vehicles")).json()}
            assert vehicles["asv1"]["mission_id"] == missions_before[max(m for m, r in missions_before.items()
                                                                         if r["vehicle_id"] == "asv1")]["id"]
    finally:
        service.stop()
