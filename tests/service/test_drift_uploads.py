"""The service moves every mission onto the drifting slick at upload ([drift] in the configuration),
against the mock vehicles over real UDP, on the simulator's clock."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from shapely.geometry import Point, mapping, shape

from service_kit import Live, Mocks, all_connected, wait_for
from groundstation.geo import LEIXOES_LAT, LEIXOES_LON, LocalFrame
from groundstation.planning.missions import nav_positions
from groundstation.service.codec import mission_from_json
from groundstation.sim.world import Vector2

pytestmark = pytest.mark.timeout(240)
FRAME = LocalFrame(LEIXOES_LAT, LEIXOES_LON)
CURRENT = (0.25, 0.10)   # m/s toward east, north
WIND = (0.0, 5.0)        # 5 m/s toward north: +0.15 m/s of drift


def _slick_feature() -> dict[str, Any]:
    ring = np.array(Point(0.0, 0.0).buffer(40.0, quad_segs=16).exterior.coords) * (1.0, 0.5)
    lon, lat = FRAME.to_wgs84(ring[:, 0], ring[:, 1])
    from shapely.geometry import Polygon

    return {"type": "Feature", "properties": {"name": "drifting"}, "geometry": mapping(Polygon(zip(lon, lat)))}


def _en(positions: list[tuple[float, float]]) -> np.ndarray:
    e, n = FRAME.to_enu([p[1] for p in positions], [p[0] for p in positions])
    return np.column_stack([e, n])


async def _approved_plan(live: Live) -> dict[str, Any]:
    spill = (await live.post("/api/spills", json=_slick_feature())).json()
    r = await live.post("/api/plans", json={"spill_id": spill["id"], "swath_width_m": 12, "outline_age_s": 20})
    assert r.status_code == 201, r.text
    plan = r.json()
    assert (await live.post(f"/api/plans/{plan['id']}/approve")).status_code == 200
    return plan


async def _command(live: Live, vid: str, command: str, plan_id: int | None = None) -> Any:
    return await live.post(f"/api/vehicles/{vid}/commands", json={"command": command, "plan_id": plan_id})


async def test_uploads_are_moved_with_the_drift_and_a_stale_one_is_not_started(make_service: Any,
                                                                                 mocks: Mocks) -> None:
    mocks.world.current = Vector2(*CURRENT)
    drift = (CURRENT[0], CURRENT[1] + 0.03 * WIND[1])
    clock = mocks.world.clock.now
    async with make_service(vehicles=mocks.vehicles, clock=clock,
                            drift={"current_mps": list(CURRENT), "wind_mps": list(WIND), "max_start_delay_s": 60}) as live:
        await wait_for(lambda: all_connected(live), 60)
        before = clock()
        plan = await _approved_plan(live)
        report = plan["report"]["drift"]
        assert report["east_mps"] == pytest.approx(drift[0]) and report["north_mps"] == pytest.approx(drift[1])
        assert report["source"] == "forcing" and report["asv_spacing_m"] > 30.0   # planned wider for the drift
        seen = report["seen_s"]
        assert before - 20.0 <= seen <= clock() - 20.0      # outline_age_s = 20 (simulated seconds)

        for vid in ("uav1", "asv1"):
            uploaded_at = clock()
            r = await _command(live, vid, "upload", plan["id"])
            assert r.status_code == 200, r.text
            row = live.services.store.missions.for_plan_vehicle(plan["id"], vid)
            planned = _en(nav_positions(mission_from_json(row["mission"]).items))
            flown = _en(nav_positions(mission_from_json(row["flown"]).items))
            shift = flown - planned
            speed = math.hypot(*drift)
            # every waypoint moved along the drift, by the drift over (time since seen + its ETA), later ones further
            assert np.allclose(np.arctan2(shift[:, 0], shift[:, 1]), math.atan2(*drift), atol=1e-3)
            size = np.hypot(*shift.T)
            assert size[0] >= speed * (uploaded_at - seen) - 0.01 and np.all(np.diff(size) >= -1e-6)
            assert size[-1] <= speed * (clock() - seen + 3600.0)
            shown = (await live.get(f"/api/missions/{row['id']}")).json()
            assert shown["moved_with_drift"] is True
            assert np.abs(_en([tuple(p) for p in shown["flown_waypoints"]]) - flown).max() < 0.01
            assert np.abs(_en([tuple(p) for p in shown["planned_waypoints"]]) - planned).max() < 0.01
            if vid == "asv1":   # what the vehicle holds is the moved mission, and still 30 m apart
                held = _en(mocks.asv.mission_positions())
                assert np.abs(held - flown).max() < 0.05
                assert np.hypot(*np.diff(held, axis=0).T).min() >= 30.0
        # the slick where the drift has taken it by now: the outline moved by the drift over its age
        asked = clock()
        predicted = (await live.get(f"/api/plans/{plan['id']}/predicted")).json()["features"][0]
        age = predicted["properties"]["age_s"]
        assert asked - seen - 0.2 <= age <= clock() - seen + 0.2
        seen_centre = FRAME.geom_to_enu(shape(_slick_feature()["geometry"])).centroid
        now_centre = FRAME.geom_to_enu(shape(predicted["geometry"])).centroid
        assert now_centre.x - seen_centre.x == pytest.approx(drift[0] * age, abs=0.05)
        assert now_centre.y - seen_centre.y == pytest.approx(drift[1] * age, abs=0.05)
        assert predicted["properties"]["layer"] == "predicted_slick"
        events = [e for e in (await live.get("/api/events")).json() if e["kind"] == "drift"]
        assert {e["vehicle_id"] for e in events} == {"uav1", "asv1"}
        assert "moved with the slick's drift" in events[0]["message"]
        assert "moved with the slick's drift" in live.services.store.missions.uploads()[-1]["message"]

        # an upload that waited too long is not started: the slick has moved on
        late = live.services.fleet.get("uav1")
        late.moved_at = clock() - 61.0
        r = await _command(live, "uav1", "start")
        assert r.status_code == 409 and "upload it again" in r.json()["message"]
        assert (await _command(live, "uav1", "upload", plan["id"])).status_code == 200
        r = await _command(live, "uav1", "start")
        assert r.status_code == 200, r.text
        # a pause: the slick does not wait, and the operator is told how far behind the mission now is
        assert (await _command(live, "uav1", "pause")).status_code == 200
        live.services.fleet.get("uav1").paused_at = clock() - 100.0
        assert (await _command(live, "uav1", "resume")).status_code == 200
        alerts = [e for e in (await live.get("/api/events")).json() if e["kind"] == "alert" and "pause" in e["message"]]
        assert alerts and alerts[-1]["data"]["behind_m"] == pytest.approx(math.hypot(*drift) * 100.0, rel=0.05)


async def test_no_drift_configured_uploads_the_plan_as_it_is(make_service: Any, mocks: Mocks) -> None:
    async with make_service(vehicles=mocks.vehicles, clock=mocks.world.clock.now) as live:
        await wait_for(lambda: all_connected(live), 60)
        plan = await _approved_plan(live)
        assert plan["report"]["drift"]["speed_mps"] == 0.0 and plan["report"]["drift"]["asv_spacing_m"] == 30.0
        assert (await _command(live, "asv1", "upload", plan["id"])).status_code == 200
        row = live.services.store.missions.for_plan_vehicle(plan["id"], "asv1")
        assert row["flown"] is None
        shown = (await live.get(f"/api/missions/{row['id']}")).json()
        assert shown["moved_with_drift"] is False and shown["flown_waypoints"] is None
        predicted = (await live.get(f"/api/plans/{plan['id']}/predicted")).json()["features"][0]
        assert predicted["properties"]["moved_m"] == 0.0
        assert (await live.get("/api/plans/999/predicted")).status_code == 404
        held = _en(mocks.asv.mission_positions())
        assert np.abs(held - _en(nav_positions(mission_from_json(row["mission"]).items))).max() < 0.05


async def test_bad_drift_configuration_is_refused_with_its_reason(make_service: Any) -> None:
    from groundstation.errors import InputError
    from groundstation.service.config import config_from_mapping

    for bad, words in (({"current_mps": [0.1]}, "two finite numbers"), ({"wind_mps": "north"}, "two numbers"),
                       ({"windage": 0.4}, "windage"), ({"max_start_delay_s": 0}, "max_start_delay_s"),
                       ({"tide": 1}, "unknown keys")):
        with pytest.raises(InputError, match=words):
            config_from_mapping({"drift": bad})
