"""Issue #17, "the service dies or lies": one truth per vehicle, and failsafes seen (mock vehicles, real UDP).

- re-uploading over a running mission was answered 409 *after* the boat got the mission again and restarted;
- another plan uploaded while one ran left the old one "running" for ever;
- two simultaneous uploads left the UAV with 0 items;
- GPS loss (the UAV lands and disarms) raised nothing, the mission stayed "running", and resume answered
  "resumed" to a disarmed UAV on the ground.
"""

from __future__ import annotations

import asyncio
from typing import Any

import pytest

from service_kit import Live, Mocks, all_connected, approved_plan, heard_on_websocket, wait_for

pytestmark = pytest.mark.timeout(300)


async def _command(live: Live, vehicle: str, command: str, plan_id: int | None = None, **extra: Any) -> Any:
    return await live.post(f"/api/vehicles/{vehicle}/commands",
                           json={"command": command, "plan_id": plan_id, **extra})


async def test_upload_over_a_running_mission_is_refused_before_the_vehicle_gets_it_and_replace_closes_it(
        make_service: Any, mocks: Mocks, blob_geojson: dict[str, Any]) -> None:
    async with make_service(vehicles=mocks.vehicles) as live:
        await wait_for(lambda: all_connected(live), 120)
        plan_id = await approved_plan(live, blob_geojson)
        assert (await _command(live, "asv1", "upload", plan_id)).status_code == 200
        assert (await _command(live, "asv1", "start")).status_code == 200
        await wait_for(lambda: mocks.asv.current_seq >= 3, 120, 0.1)
        uploads_before = len(live.services.store.missions.uploads())

        refused = await _command(live, "asv1", "upload", plan_id)
        seq_after = mocks.asv.current_seq
        assert refused.status_code == 409, refused.text
        assert "replace" in refused.json()["message"]
        assert len(live.services.store.missions.uploads()) == uploads_before      # the boat was never asked
        assert seq_after >= 3 and mocks.asv.current_seq >= seq_after               # and did not restart
        running = live.services.store.missions.list(plan_id=plan_id, vehicle_id="asv1")[0]
        assert running["status"] == "running"

        other = await approved_plan(live, blob_geojson)
        r = await _command(live, "asv1", "upload", other, replace=True)
        assert r.status_code == 200, r.text
        assert live.services.store.missions.get(running["id"])["status"] == "superseded"
        new = live.services.store.missions.list(plan_id=other, vehicle_id="asv1")[0]
        assert new["status"] in ("uploaded", "running") and live.services.fleet.get("asv1").mission_id == new["id"]
        # the boat, armed in AUTO, drives the new mission at once: stored as running, not "uploaded" while it runs
        await wait_for(lambda: live.services.store.missions.get(new["id"])["status"] == "running", 60, 0.2)
        assert mocks.asv.mode == "AUTO" and mocks.asv.armed
        events = [e["message"] for e in (await live.get("/api/events")).json() if e["kind"] == "mission"]
        assert any(f"mission {running['id']} superseded" in m for m in events)


async def test_two_simultaneous_uploads_leave_the_uav_with_one_whole_mission(
        make_service: Any, mocks: Mocks, blob_geojson: dict[str, Any]) -> None:
    async with make_service(vehicles=mocks.vehicles) as live:
        await wait_for(lambda: all_connected(live), 120)
        plan_id = await approved_plan(live, blob_geojson)
        answers = await asyncio.gather(*[_command(live, "uav1", "upload", plan_id) for _ in range(2)])
        assert sorted(r.status_code for r in answers) == [200, 200], [r.text for r in answers]
        row = live.services.store.missions.get(live.services.fleet.get("uav1").mission_id)
        held = await live.services.fleet.get("uav1").link.download_mission()
        assert len(held) == row["count"] > 0                                   # never 0 items, never half
        assert all(u["ok"] for u in live.services.store.missions.uploads())


async def test_gps_loss_is_an_alert_the_mission_interrupted_and_resume_refused_on_the_ground(
        make_service: Any, mocks: Mocks, blob_geojson: dict[str, Any]) -> None:
    async with make_service(vehicles=mocks.vehicles) as live:
        await wait_for(lambda: all_connected(live), 120)
        async with heard_on_websocket(live.server.ws_url, live.services.token) as seen:
            plan_id = await approved_plan(live, blob_geojson)
            assert (await _command(live, "uav1", "upload", plan_id)).status_code == 200
            assert (await _command(live, "uav1", "start")).status_code == 200
            mission_id = live.services.fleet.get("uav1").mission_id

            async def flying() -> bool:
                return live.services.store.missions.get(mission_id)["current"] >= 2
            await wait_for(flying, 120, 0.2)
            mocks.uav.faults.gps_lost = True                       # PX4: no global position -> lands by itself

            await wait_for(lambda: live.services.store.missions.get(mission_id)["status"] == "interrupted", 120, 0.2)
            await wait_for(lambda: not mocks.uav.armed, 120, 0.2)
            alerts = [e for e in (await live.get("/api/events")).json()
                      if e["kind"] == "alert" and (e["data"] or {}).get("failsafe")]
            assert alerts and alerts[0]["vehicle_id"] == "uav1" and "LAND" in alerts[0]["message"], alerts
            assert "interrupted" in alerts[0]["message"]
            await wait_for(lambda: any(m["type"] == "alert" and (m["data"].get("data") or {}).get("failsafe")
                                       for m in seen), 30, 0.1)
            await wait_for(lambda: live.services.fleet.get("uav1").state is not None
                           and not live.services.fleet.get("uav1").state.armed, 30, 0.2)

            r = await _command(live, "uav1", "resume")
            assert r.status_code == 409, r.text
            assert "disarmed on the ground" in r.json()["message"] and "interrupted" in r.json()["message"]
            assert live.services.store.missions.get(mission_id)["status"] == "interrupted"
