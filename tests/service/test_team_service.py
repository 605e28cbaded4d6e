"""The service with a team: two mock PX4 UAVs and two mock ArduPilot ASVs over real UDP (issue #13).

Coverage is measured from the waypoints each mock vehicle holds after the upload (the sprayed legs, buffered by
half the swath, in a pyproj metric frame), not from the plan's metrics.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import pytest
import shapely
from shapely.geometry import LineString, shape

from plan_measure import DO_SET_ACTUATOR, NAV_RTL, NAV_TAKEOFF, NAV_WAYPOINT, Metric, swath_union
from service_kit import Live, TeamMocks, all_connected, heard_on_websocket, team_mocks, wait_for

pytestmark = pytest.mark.timeout(300)

SWATH_M = 12.0
#: The repository's copy of the thesis' slick (missions/ ships with the package).
BLOB = Path(__file__).resolve().parents[2] / "missions" / "thesis-blob.geojson"
TEAM = ("uav1", "uav2", "asv1", "asv2")
MISSION_MODES = ("MISSION", "AUTO")     # PX4's and ArduPilot's, as the links report them


@pytest.fixture
def blob_geojson() -> dict[str, Any]:
    return json.loads(BLOB.read_text())      # part of the repository: missing, the test fails


def held_sprayed_legs(mock: Any, metric: Metric) -> list[LineString]:
    """The legs a mock PX4 holds with its sprayer on (DO_SET_ACTUATOR 1 until 0), in metres."""
    legs, on, last = [], False, None
    for item in mock.mission.mission:
        if item.command == DO_SET_ACTUATOR:
            on = item.param1 >= 0.5
        elif item.command == NAV_WAYPOINT:
            here = metric.xy([item.y], [item.x])[0]
            if on and last is not None:
                legs.append(LineString([last, here]))
            last = here
        elif item.command in (NAV_RTL, NAV_TAKEOFF):
            last, on = None, False if item.command == NAV_RTL else on
    return legs


def bearings_deg(points: list[tuple[float, float]], metric: Metric) -> list[float]:
    """Each (lat, lon) point's bearing from the metric frame's centre, in degrees [0, 360)."""
    xy = metric.xy([p[1] for p in points], [p[0] for p in points])
    return [math.degrees(math.atan2(x, y)) % 360.0 for x, y in xy]


def sailed_degrees(bearings: list[float]) -> set[int]:
    """The whole degrees of bearing (from the slick's centre) swept by an ASV sailing its waypoints in order."""
    swept: set[int] = set()
    for a, b in zip(bearings, bearings[1:]):
        step = (b - a + 180.0) % 360.0 - 180.0          # the short way round
        n = max(int(abs(step)), 1)
        swept.update(int((a + step * k / n) % 360.0) for k in range(n + 1))
    return swept


async def team_plan(live: Live, slick: dict[str, Any], **extra: Any) -> dict[str, Any]:
    spill = (await live.post("/api/spills", json=slick)).json()
    r = await live.post("/api/plans", json={"spill_id": spill["id"], "swath_width_m": SWATH_M, **extra})
    assert r.status_code == 201, r.text
    return r.json()


async def test_a_team_of_two_uavs_and_two_asvs_plans_uploads_and_starts_per_vehicle(
        make_service: Any, blob_geojson: dict[str, Any]) -> None:
    async with team_mocks(2, 2) as team, make_service(vehicles=team.vehicles) as live:
        await wait_for(lambda: all_connected(live), 90)
        # 2 kg/ha: each UAV's share fits one sortie (at 5 kg/ha each needs two), so one mission per vehicle
        plan = await team_plan(live, blob_geojson, application_rate_kg_per_ha=2.0)
        missions = {m["vehicle_id"]: m for m in plan["missions"]}
        assert len(plan["missions"]) == 4 and set(missions) == set(TEAM), plan["missions"]
        launch = plan["report"]["launch_points"]
        assert len({(p["lat_deg"], p["lon_deg"]) for p in launch.values()}) == 4, launch   # each its own start
        assert (await live.post(f"/api/plans/{plan['id']}/approve")).status_code == 200

        for vid in TEAM:
            r = await live.post(f"/api/vehicles/{vid}/commands", json={"command": "upload", "plan_id": plan["id"]})
            assert r.status_code == 200, r.text
            assert f"mission {missions[vid]['id']} " in r.json()["result"]
        await check_each_mock_holds_its_own(live, team, plan, blob_geojson)

        async with heard_on_websocket(live.server.ws_url, live.services.token) as heard:
            for vid in TEAM:
                r = await live.post(f"/api/vehicles/{vid}/commands", json={"command": "start"})
                assert r.status_code == 200, r.text

            def every_state_and_status() -> bool:
                states = {m["data"].get("vehicle_id") for m in heard if m["type"] == "vehicle"}
                running = {m["data"]["mission_id"] for m in heard if m["type"] == "mission"
                           and m["data"].get("status") == "running"}
                return states >= set(TEAM) and running >= {missions[v]["id"] for v in TEAM}
            await wait_for(every_state_and_status, 60)     # the WebSocket: each vehicle's state, each start

        armed_in: dict[str, str] = {}      # vehicle -> its mode when first seen armed in its mission mode

        async def all_went() -> list[dict[str, Any]] | None:
            vehicles = (await live.get("/api/vehicles")).json()
            armed_in.update({v["vehicle_id"]: v["mode"] for v in vehicles if v["armed"] and v["mode"] in MISSION_MODES})
            listed = (await live.get("/api/missions", params={"plan_id": plan["id"]})).json()
            going = all(m["status"] in ("running", "completed") for m in listed)
            return vehicles if going and set(armed_in) == set(TEAM) else None
        vehicles = await wait_for(all_went, 90)
        assert [v["vehicle_id"] for v in vehicles] == list(TEAM)
        for v in vehicles:
            assert v["link"] == "connected" and v["mission_id"] == missions[v["vehicle_id"]]["id"], v
            assert v["mode"] and math.isfinite(v["lat_deg"]) and math.isfinite(v["lon_deg"]), v
        # each vehicle's events name it: four uploads and four starts, none mixed up
        events = (await live.get("/api/events")).json()
        for vid in TEAM:
            done = [e["message"] for e in events if e["kind"] == "command" and e["message"].startswith(f"{vid}: ")]
            assert any(f"mission {missions[vid]['id']} " in m and "uploaded" in m for m in done), done
            assert any(f"mission {missions[vid]['id']} started" in m for m in done), done


async def check_each_mock_holds_its_own(live: Live, team: TeamMocks, plan: dict[str, Any],
                                        slick_geojson: dict[str, Any]) -> None:
    """Each mock holds exactly the mission stored for it (its own positions); the UAVs' sprayed legs differ and
    cover the slick together; each ASV sails an arc of its own around it."""
    mocks = team.by_id()
    slick_wgs84 = shapely.union_all([shape(f["geometry"]) for f in slick_geojson["features"]])
    centre = slick_wgs84.centroid
    metric = Metric(centre.y, centre.x)
    slick = metric.geom(slick_wgs84)
    stored = {m["vehicle_id"]: m for m in (await live.get("/api/missions", params={"plan_id": plan["id"]})).json()}
    held: dict[str, list[tuple[float, float]]] = {}
    for vid, mock in mocks.items():
        if vid.startswith("uav"):
            held[vid] = [(i.x, i.y) for i in mock.mission.mission if i.command == NAV_WAYPOINT]
        else:
            held[vid] = [(lat, lon) for lat, lon in mock.mission_positions()]
        mission = live.services.store.missions.get(stored[vid]["id"])
        ours = [(i["param5"], i["param6"]) for i in mission["mission"]["items"] if i["command"] == NAV_WAYPOINT]
        assert len(held[vid]) == len(ours) > 0, (vid, len(held[vid]), len(ours))
        assert all(abs(a[0] - b[0]) < 1e-6 and abs(a[1] - b[1]) < 1e-6 for a, b in zip(held[vid], ours)), vid
    assert len({tuple(p) for p in held.values()}) == 4, "two vehicles hold the same mission"

    swaths = {vid: swath_union(held_sprayed_legs(mocks[vid], metric), SWATH_M) for vid in ("uav1", "uav2")}
    together = shapely.union_all(list(swaths.values()))
    covered = together.intersection(slick).area / slick.area
    assert covered >= 0.99, f"the UAVs cover {covered:.4f} of the slick"
    shares = {vid: s.intersection(slick).area / slick.area for vid, s in swaths.items()}
    overlap = swaths["uav1"].intersection(swaths["uav2"]).area / slick.area
    assert all(share > 0.2 for share in shares.values()) and overlap <= 0.05, (shares, overlap)

    sectors = {vid: sailed_degrees(bearings_deg(held[vid], metric)) for vid in ("asv1", "asv2")}
    shared, around = sectors["asv1"] & sectors["asv2"], sectors["asv1"] | sectors["asv2"]
    assert all(len(s) >= 90 for s in sectors.values()), {k: len(s) for k, s in sectors.items()}
    assert len(shared) <= 20 and len(around) >= 330, (len(shared), len(around))   # two arcs, all round


def team_config(ports: list[int]) -> list[dict[str, Any]]:
    """Two UAVs and two ASVs with configured homes (south of the blob), their links pointed at silent ports."""
    homes = [(41.1778, -8.7160), (41.1778, -8.7140), (41.1776, -8.7154), (41.1776, -8.7146)]
    return [{"vehicle_id": vid, "kind": vid[:3], "home_lat_deg": lat, "home_lon_deg": lon,
             "url": f"udpin://127.0.0.1:{port}" if vid.startswith("uav") else f"udpin:127.0.0.1:{port}"}
            for vid, (lat, lon), port in zip(TEAM, homes, ports)]


async def test_the_plan_answer_carries_the_teams_capacity(make_service: Any, blob_geojson: dict[str, Any]) -> None:
    from support import free_udp_port

    async with make_service(vehicles=team_config([free_udp_port() for _ in TEAM])) as live:
        spill = (await live.post("/api/spills", json=blob_geojson)).json()
        for hours in (0, 24.5):
            r = await live.post("/api/plans", json={"spill_id": spill["id"], "operating_hours_per_day": hours})
            assert r.status_code == 422 and "operating_hours_per_day" in r.text, r.text

        day = await team_plan(live, blob_geojson)                       # 5 kg/ha: two sorties each
        short = await team_plan(live, blob_geojson, operating_hours_per_day=6)
        for plan, hours in ((day, 10.0), (short, 6.0)):
            report = plan["report"]
            capacity = report["capacity"]
            assert report["launch_points"]["uav2"]["source"] == "configured home"
            sorties = {u["vehicle_id"]: u["sorties"] for u in report["uav"]}
            assert sorties == {"uav1": 2, "uav2": 2} and capacity["sorties"] == 4, (sorties, capacity)
            # the slowest vehicle: a UAV's flights plus a 600 s refill between two, or an ASV's loop
            busy = [u["duration_s"] + 600.0 * (u["sorties"] - 1) for u in report["uav"]] + \
                [a["metrics"]["mission_time_s"] for a in report["asv"]]
            assert all(b > 0 for b in busy), busy
            assert capacity["time_to_treat_h"] == pytest.approx(max(busy) / 3600.0, rel=1e-9)
            assert capacity["refill_h"] == pytest.approx(2 * 600.0 / 3600.0)
            assert capacity["operating_hours_per_day"] == hours
            assert capacity["area_ha"] == pytest.approx(report["spill_area_m2"] / 1e4)
            assert capacity["hectares_per_day"] == pytest.approx(
                capacity["area_ha"] / (capacity["time_to_treat_h"] / hours))
            assert capacity["product_kg"] == pytest.approx(report["product_kg"])
            assert {v["vehicle_id"] for v in capacity["vehicles"]} == set(TEAM)
        # the stored plan answers the same
        stored = (await live.get(f"/api/plans/{short['id']}")).json()
        assert stored["report"]["capacity"] == short["report"]["capacity"]
        assert stored["params"]["operating_hours_per_day"] == 6
