"""Sorties from a support vessel that moves (CoverageParams.launch = vessel / auto) and the work-size refusal."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import shapely
from shapely.geometry import box

from groundstation.errors import PlanningError
from groundstation.geo import leixoes
from groundstation.model import STORK_I, CoverageParams, GeoPoint, MavCmd, Spill
from groundstation.planning.coverage.sorties import ENDURANCE_RESERVE_FRACTION, check_work_size, vertical_time_s
from groundstation.planning.metrics import as_multipolygon, mission_time_s
from groundstation.planning.missions import uav_mission
from groundstation.planning.team import plan_operation, plan_uav_team
from groundstation.model import BorderParams

FRAME = leixoes()
#: 300 m wide, 4 km long, from 100 m north of the launch point: most of it is out of a 25 min sortie's reach
LONG = Spill(geometry=as_multipolygon(box(-150.0, 0.0, 150.0, 4000.0)), frame=FRAME, name="long")
LAUNCH = (0.0, -100.0)


def _covered(plan, oil) -> float:
    """The oil under flat swaths along the sprayed legs, measured here (not the plan's own metric)."""
    strips = [shapely.buffer(shapely.force_2d(leg), plan.swath_width_m / 2, cap_style="flat") for leg in plan.spray_legs]
    return float(oil.intersection(shapely.union_all(strips)).area / oil.area)


def test_a_slick_out_of_reach_plans_from_a_vessel_every_sortie_within_its_endurance() -> None:
    plan = plan_uav_team(LONG, [STORK_I], CoverageParams(launch="vessel"), [LAUNCH])[0]
    assert _covered(plan, LONG.geometry) >= 0.99
    budget_s = STORK_I.endurance_s * (1 - ENDURANCE_RESERVE_FRACTION)
    far = 0.0
    for sortie in plan.sorties:
        home = sortie.launch_enu or LAUNCH
        xy = np.array([home, *((w.east_m, w.north_m) for w in sortie.waypoints), home])
        flown_s = mission_time_s(xy, STORK_I.cruise_speed_mps, STORK_I.accel_mps2) + vertical_time_s(STORK_I, 10.0)
        assert flown_s <= budget_s + 1e-6
        far = max(far, math.dist(home, LAUNCH))
        # the vessel waits 50 m from the oil (the buffer is polygonal: a metre of slack), never in it here
        assert LONG.geometry.distance(shapely.Point(home)) >= 49.0
    assert far > 2000.0  # it did move up the slick
    m = plan.metrics
    assert m["launch"] == "vessel" and m["vessel_stations"] >= 2 and m["vessel_stations_in_oil"] == 0
    stations = [LAUNCH] + [s.launch_enu or LAUNCH for s in plan.sorties]
    assert m["vessel_transit_m"] == pytest.approx(sum(math.dist(a, b) for a, b in zip(stations, stations[1:])))


def test_fixed_refuses_and_auto_takes_the_vessel_only_when_needed() -> None:
    from groundstation.errors import UnreachableError

    with pytest.raises(UnreachableError):
        plan_uav_team(LONG, [STORK_I], CoverageParams(launch="fixed"), [LAUNCH])
    assert plan_uav_team(LONG, [STORK_I], CoverageParams(launch="auto"), [LAUNCH])[0].metrics["launch"] == "vessel"
    near = Spill(geometry=as_multipolygon(box(-100.0, 0.0, 100.0, 300.0)), frame=FRAME, name="near")
    auto = plan_uav_team(near, [STORK_I], CoverageParams(launch="auto"), [LAUNCH])[0]
    fixed = plan_uav_team(near, [STORK_I], CoverageParams(launch="fixed"), [LAUNCH])[0]
    assert auto.metrics["launch"] == "fixed" and all(s.launch_enu is None for s in auto.sorties)
    assert auto.sorties == fixed.sorties


def test_a_vessel_sortie_takes_off_and_returns_at_its_station() -> None:
    plan = plan_uav_team(LONG, [STORK_I], CoverageParams(launch="vessel"), [LAUNCH])[0]
    k = next(i for i, s in enumerate(plan.sorties) if s.launch_enu is not None)
    lon0, lat0 = FRAME.to_wgs84(*LAUNCH)
    mission = uav_mission(plan, FRAME, GeoPoint(float(lat0), float(lon0)), sortie=k, takeoff_alt_m=10.0)
    lon, lat = map(float, FRAME.to_wgs84(*plan.sorties[k].launch_enu))
    assert (mission.home.lat_deg, mission.home.lon_deg) == pytest.approx((lat, lon), abs=1e-9)
    takeoff = mission.items[0]
    assert takeoff.command == MavCmd.NAV_TAKEOFF and (takeoff.param5, takeoff.param6) == pytest.approx((lat, lon))
    assert mission.items[-1].command == MavCmd.NAV_RETURN_TO_LAUNCH


def test_a_slick_too_big_for_one_plan_is_refused_before_any_work_saying_what_it_needs() -> None:
    square_m2 = 50_000.0 ** 2
    with pytest.raises(PlanningError, match=r"2,500\.0 km2\) needs 1,250\.0 t of product at 5 kg/ha: at least "
                                            r"255,103 sorties each for a UAV carrying 4\.9 kg, more than the 10,000"):
        check_work_size(square_m2, [STORK_I], CoverageParams())
    check_work_size(40e6, [STORK_I], CoverageParams())  # 40 km2: 4,082 sorties, planned
    huge = Spill(geometry=as_multipolygon(box(0.0, 0.0, 50_000.0, 50_000.0)), frame=FRAME, name="huge")
    with pytest.raises(PlanningError, match="with at least 26 UAVs"):
        plan_operation(huge, [STORK_I], [], CoverageParams(), BorderParams(), [LAUNCH], [])
    two = [STORK_I, dataclasses.replace(STORK_I, vehicle_id="uav2")]
    with pytest.raises(PlanningError, match="each for 2 UAVs carrying 9.8 kg a round"):
        check_work_size(square_m2, two, CoverageParams())


def test_plan_geojson_marks_each_vessel_station_with_its_sorties() -> None:
    from groundstation.io.geojson import plan_to_geojson

    plan = plan_operation(LONG, [STORK_I], [], CoverageParams(launch="vessel"), BorderParams(), [LAUNCH], [])
    stations = [f for f in plan_to_geojson(plan)["features"] if f["properties"]["kind"] == "vessel_station"]
    launched = sorted(k for f in stations for k in f["properties"]["sorties"])
    moved = [k + 1 for k, s in enumerate(plan.uav[0].sorties) if s.launch_enu is not None]
    assert moved and launched == moved
    assert len(stations) == len({s.launch_enu for s in plan.uav[0].sorties if s.launch_enu is not None})
    for f in stations:
        lon, lat = f["geometry"]["coordinates"]
        east, north = FRAME.to_enu(lon, lat)
        k = f["properties"]["sorties"][0] - 1
        assert math.dist((float(east), float(north)), plan.uav[0].sorties[k].launch_enu) < 0.5
