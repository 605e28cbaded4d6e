"""kill -9 mid-mission loses nothing acknowledged; on restart the service re-syncs with the vehicles.

The service runs as a real process (``python -m groundstation serve --config ...``); the mock
UAV and ASV run in this test's loop and keep flying while the service is dead.
"""

from __future__ import annotations

import asyncio
import json
from pathlib import Path
from typing import Any

import httpx
import pytest

from service_kit import Mocks, ServiceProcess, toml_config, wait_for

pytestmark = pytest.mark.timeout(300)
ROOT = Path(__file__).resolve().parents[2]
TOKEN = "durability-token-0123456789"
from support import free_tcp_port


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
    config_path.write_text(toml_config({"port": port, "data_dir": str(tmp_path / "data"), "token": TOKEN,
                                  "link_lost_after_s": 3.0}, mocks.vehicles))
    service = ServiceProcess(config_path, f"http://127.0.0.1:{port}", tmp_path / "service.log")
    headers = {"Authorization": f"Bearer {TOKEN}"}
    acked_spills: list[int] = []
    try:
        service.start()
        async with httpx.AsyncClient(base_url=service.url, headers=headers, timeout=30.0) as client:
            await wait_for(lambda: _connected(client), 180, 0.3)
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
            await wait_for(lambda: _connected(client), 180, 0.3)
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


@pytest.mark.timeout(600)
async def test_kill_9_mid_operation_continues_it_and_catches_up_the_sortie_flown_meanwhile(
        tmp_path: Path, mocks: Mocks, blob_geojson: dict[str, Any]) -> None:
    """Issue #17: after a restart the operation was idle, the next sortie forgotten, a mission that ended while
    the service was down marked late or never, and a spurious 'lost: no telemetry' was raised."""
    port = free_tcp_port()
    config_path = tmp_path / "groundstation.toml"
    config_path.write_text(toml_config({"port": port, "data_dir": str(tmp_path / "data"), "token": TOKEN,
                                        "link_lost_after_s": 3.0, "auto": True}, mocks.vehicles))
    service = ServiceProcess(config_path, f"http://127.0.0.1:{port}", tmp_path / "service.log")
    headers = {"Authorization": f"Bearer {TOKEN}"}
    try:
        service.start()
        async with httpx.AsyncClient(base_url=service.url, headers=headers, timeout=30.0) as client:
            await wait_for(lambda: _connected(client), 180, 0.3)
            spill = (await client.post("/api/spills", json=blob_geojson)).json()
            assert (await client.post("/api/operation/plan", json={"spill_id": spill["id"]})).status_code == 200

            async def first_sortie_flying() -> dict[str, Any] | None:
                op = (await client.get("/api/operation")).json()
                rows = (await client.get("/api/missions", params={"vehicle_id": "uav1"})).json()
                return op if op["state"] == "running" and rows and rows[0]["current"] >= 2 else None
            op = await wait_for(first_sortie_flying, 120, 0.3)
            sorties = (await client.get("/api/missions", params={"vehicle_id": "uav1"})).json()
            assert len(sorties) >= 2 and [m["status"] for m in sorties[:2]] == ["running", "planned"]
            last_event = max(e["id"] for e in (await client.get("/api/events", params={"limit": 10000})).json())
        service.kill9()

        # the UAV flies sortie 1 to its end while nobody watches: lands and disarms at its RTL item
        await wait_for(lambda: not mocks.uav.armed, 180, 0.2)
        service.start()
        async with httpx.AsyncClient(base_url=service.url, headers=headers, timeout=30.0) as client:
            await wait_for(lambda: _connected(client), 180, 0.3)
            restored = (await client.get("/api/operation")).json()
            assert restored["state"] == "running" and restored["plan_id"] == op["plan_id"], restored

            async def caught_up() -> list[dict[str, Any]]:
                rows = (await client.get("/api/missions", params={"vehicle_id": "uav1"})).json()
                return rows if rows[0]["status"] == "completed" and rows[1]["status"] in ("uploaded", "running",
                                                                                         "completed") else []
            rows = await wait_for(caught_up, 90, 0.3)
            assert rows[0]["progress"] == 1.0
            events = (await client.get("/api/events", params={"since": last_event, "limit": 10000})).json()
            story = [f"{e['kind']}: {e['message']}" for e in events]
            assert any("operation restored" in line for line in story), story
            done = [e for e in events if e["kind"] == "mission" and (e["data"] or {}).get("caught_up")]
            assert done and "while the service was down" in done[0]["message"], story
            assert not [e for e in events if e["kind"] == "lost"], story            # no spurious 'lost'
            # the next sortie follows automatically, and is not counted as flown before the UAV flies it
            await wait_for(lambda: mocks.uav.armed, 60, 0.2)
            second = (await client.get(f"/api/missions/{rows[1]['id']}")).json()
            assert second["status"] == "running" and second["progress"] < 1.0, second
    finally:
        service.stop()
