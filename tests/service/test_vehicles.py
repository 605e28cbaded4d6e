"""The service against the project's mock UAV (MAVSDK link) and mock ASV (pymavlink link) over real UDP."""

from __future__ import annotations

import json
from typing import Any

import pytest

from service_kit import Live, Mocks, all_connected, wait_for

pytestmark = pytest.mark.timeout(240)


async def _plan(live: Live, blob_geojson: dict[str, Any]) -> dict[str, Any]:
    spill = (await live.post("/api/spills", json=blob_geojson)).json()
    r = await live.post("/api/plans", json={"spill_id": spill["id"], "spray_height_m": 10, "swath_width_m": 12})
    assert r.status_code == 201, r.text
    return r.json()


async def test_plan_upload_start_pause_resume_and_progress(make_service: Any, mocks: Mocks,
                                                           blob_geojson: dict[str, Any]) -> None:
    async with make_service(vehicles=mocks.vehicles) as live:
        await wait_for(lambda: all_connected(live), 60)
        vehicles = (await live.get("/api/vehicles")).json()
        assert {v["vehicle_id"] for v in vehicles} == {"uav1", "asv1"}
        assert all(v["link"] == "connected" and v["lat_deg"] is not None for v in vehicles)

        plan = await _plan(live, blob_geojson)
        assert plan["status"] == "draft"
        assert {m["vehicle_id"] for m in plan["missions"]} == {"uav1", "asv1"}
        assert plan["report"]["uav"][0]["sorties"] >= 1 and plan["report"]["safety"] == {"uav1": [], "asv1": []}
        # the UAV's launch point is the home the connected vehicle reports (where its RTL lands), in WGS84
        launch = plan["report"]["launch_points"]["uav1"]
        home = mocks.uav.config.home
        assert launch["source"] == "vehicle home"
        assert abs(launch["lat_deg"] - home.lat_deg) < 1e-5 and abs(launch["lon_deg"] - home.lon_deg) < 1e-5
        first = live.services.store.missions.list(plan_id=plan["id"], vehicle_id="uav1")[0]["mission"]["home"]
        assert abs(first["lat_deg"] - home.lat_deg) < 1e-5
        layers = {f["properties"]["layer"] for f in plan["geojson"]["features"]}
        assert {"slick", "uav_path", "asv_path"} <= layers

        refused = await live.post("/api/vehicles/uav1/commands", json={"command": "upload", "plan_id": plan["id"]})
        assert refused.status_code == 400 and "approve" in refused.json()["message"]
        assert (await live.post(f"/api/plans/{plan['id']}/approve")).json()["status"] == "approved"

        for vid in ("uav1", "asv1"):
            r = await live.post(f"/api/vehicles/{vid}/commands", json={"command": "upload", "plan_id": plan["id"]})
            assert r.status_code == 200, r.text
        assert len(mocks.asv.mission) >= 3
        for vid in ("uav1", "asv1"):
            r = await live.post(f"/api/vehicles/{vid}/commands", json={"command": "start"})
            assert r.status_code == 200, r.text

        async def asv_progressing() -> bool:
            missions = (await live.get("/api/missions", params={"vehicle_id": "asv1"})).json()
            return missions[-1]["status"] == "running" and missions[-1]["current"] >= 1
        await wait_for(asv_progressing, 90)
        r = await live.post("/api/vehicles/asv1/commands", json={"command": "pause"})
        assert r.status_code == 200, r.text
        assert (await live.get("/api/missions", params={"vehicle_id": "asv1"})).json()[-1]["status"] == "paused"
        assert (await live.post("/api/vehicles/asv1/commands", json={"command": "resume"})).status_code == 200

        events = (await live.get("/api/events")).json()
        commands = [e for e in events if e["kind"] == "command"]
        assert any(e["who"] and "upload" in e["message"] for e in commands)
        assert live.services.store.missions.uploads()[0]["who"].startswith("operator@127.0.0.1")

        for fmt in ("plan", "waypoints", "geojson", "kml"):
            r = await live.get(f"/api/plans/{plan['id']}/export", params={"format": fmt, "vehicle_id": "asv1"})
            assert r.status_code == 200 and r.content, fmt
        assert json.loads((await live.get(f"/api/plans/{plan['id']}/export",
                                          params={"format": "plan"})).text)["fileType"] == "Plan"


async def test_unsafe_plan_is_refused_before_upload(make_service: Any, mocks: Mocks,
                                                    blob_geojson: dict[str, Any]) -> None:
    # an operating area far from the slick: every waypoint is outside
    area = [[-8.80, 41.00], [-8.79, 41.00], [-8.79, 41.01], [-8.80, 41.01]]
    async with make_service(vehicles=mocks.vehicles, safety={"operating_area": area, "max_altitude_m": 5}) as live:
        await wait_for(lambda: all_connected(live), 60)
        plan = await _plan(live, blob_geojson)
        assert plan["report"]["safety"]["uav1"]
        await live.post(f"/api/plans/{plan['id']}/approve")
        r = await live.post("/api/vehicles/uav1/commands", json={"command": "upload", "plan_id": plan["id"]})
        assert r.status_code == 422
        body = r.json()
        assert body["error"] == "unsafe" and "operating area" in body["message"] and "altitude" in body["message"]
        assert not mocks.uav.mission.items if hasattr(mocks.uav.mission, "items") else True


async def test_vehicle_that_drops_out_is_reported_and_reattached(make_service: Any, mocks: Mocks) -> None:
    import websockets

    async with make_service(vehicles=mocks.vehicles, link_lost_after_s=1.5) as live:
        await wait_for(lambda: all_connected(live), 60)
        ws = await websockets.connect(f"{live.server.ws_url}/api/ws")
        await ws.send(json.dumps({"token": live.services.token}))   # never in the URL (it would be logged)
        seen: list[dict[str, Any]] = []

        async def listen() -> None:
            async for text in ws:
                seen.append(json.loads(text))
        import asyncio
        listener = asyncio.create_task(listen())
        await wait_for(lambda: any(m["type"] == "vehicle" and m["data"]["vehicle_id"] == "asv1" for m in seen), 10)
        mocks.asv.drop_link(4.0)
        await wait_for(lambda: live.services.fleet.get("asv1").status.value == "lost", 10, 0.1)
        assert (await live.get("/api/health")).json()["vehicles"]["asv1"] == "lost"
        await wait_for(lambda: live.services.fleet.get("asv1").status.value == "connected", 20, 0.1)
        kinds = [(e["kind"], e["vehicle_id"]) for e in (await live.get("/api/events")).json()]
        assert ("lost", "asv1") in kinds
        assert any("re-attached" in e["message"] for e in (await live.get("/api/events")).json())
        alerts = [m for m in seen if m["type"] == "alert"]
        assert any(m["data"]["vehicle_id"] == "asv1" and m["data"]["kind"] == "lost" for m in alerts)
        listener.cancel()
        await ws.close()


async def test_plan_with_a_coverage_target_is_shorter_and_holds_it(make_service: Any, mocks: Mocks,
                                                                   blob_geojson: dict[str, Any]) -> None:
    """POST /api/plans with coverage_target: the UAV report keeps the target, flies less than the 100 % plan;
    a target outside (0, 1] is a 422 that names the field."""
    async with make_service(vehicles=mocks.vehicles) as live:
        await wait_for(lambda: all_connected(live), 60)
        spill = (await live.post("/api/spills", json=blob_geojson)).json()
        plans = {}
        for target in (1.0, 0.99):
            r = await live.post("/api/plans", json={"spill_id": spill["id"], "coverage_target": target})
            assert r.status_code == 201, r.text
            plans[target] = r.json()["report"]["uav"][0]["metrics"]
        assert plans[0.99]["coverage"] >= 0.99 and plans[1.0]["coverage"] >= 0.999
        assert plans[0.99]["path_length_m"] < plans[1.0]["path_length_m"]
        bad = await live.post("/api/plans", json={"spill_id": spill["id"], "coverage_target": 1.5})
        assert bad.status_code == 422 and "coverage_target" in bad.text
