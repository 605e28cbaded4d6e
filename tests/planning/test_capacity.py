"""Team capacity from planned sorties (groundstation.planning.capacity), worked out by hand."""

from __future__ import annotations

import pytest
from shapely.geometry import LineString, MultiPolygon

from groundstation.errors import InputError
from groundstation.model import STORK_I, BorderPlan, CoveragePlan, Sortie, Waypoint
from groundstation.planning.capacity import asv_work, calendar_h, capacity_line, team_capacity, uav_work


def _uav(sorties: list[tuple[float, tuple[float, float] | None]], sprayed_m: float) -> CoveragePlan:
    wp = (Waypoint(0.0, 0.0, 10.0, spray_on=True), Waypoint(sprayed_m, 0.0, 10.0))
    return CoveragePlan("uav1", "boustrophedon", 8.0, 0.0,
                        tuple(Sortie(wp, 4.9, d, 1000.0, launch) for d, launch in sorties),
                        (LineString([(0, 0), (sprayed_m, 0)]),), MultiPolygon(), LineString())


def test_sorties_back_to_back_with_refills_and_the_vessel_when_it_is_slower() -> None:
    # three 1200 s sorties, the third from a station 3 km away: at 4 m/s the move takes 750 s > the 600 s refill
    plan = _uav([(1200.0, None), (1200.0, None), (1200.0, (3000.0, 0.0))], sprayed_m=1000.0)
    work = uav_work(plan, STORK_I, refill_s=600.0, vessel_speed_mps=4.0, launch_enu=(0.0, 0.0))
    assert work.refill_s == 1200.0 and work.vessel_wait_s == pytest.approx(150.0)
    assert work.busy_s == pytest.approx(3 * 1200.0 + 1200.0 + 150.0)
    assert work.spraying_s == pytest.approx(1000.0 / STORK_I.cruise_speed_mps)
    assert work.transit_s == pytest.approx(3600.0 - 200.0 - 3 * 2 * 10.0 / STORK_I.climb_rate_mps)
    assert work.sorties == 3 and work.product_kg == pytest.approx(14.7)


def test_the_team_needs_what_its_slowest_vehicle_needs() -> None:
    uav = uav_work(_uav([(3600.0, None)] * 10, 100.0), STORK_I, 600.0, 4.0, (0.0, 0.0))  # 10 h + 9 x 10 min
    boat = asv_work(BorderPlan("asv1", "offset", (), LineString(), True, metrics={"mission_time_s": 7200.0}))
    cap = team_capacity(20 * 10_000.0, [uav], [boat], operating_hours_per_day=10.0)
    assert cap.time_to_treat_h == pytest.approx(11.5)
    assert cap.days == pytest.approx(1.15) and cap.hectares_per_day == pytest.approx(20 / 1.15)
    assert cap.sorties == 10 and cap.refill_h == pytest.approx(1.5)
    assert "the team treats it in 11.5 h of work (1.1 days at 10 h a day), 17.4 ha a day, 10 sorties" in \
        capacity_line(cap, (41.0, -8.7))


def test_a_drift_says_whether_the_team_finishes_before_the_slick_moves_the_limit() -> None:
    uav = uav_work(_uav([(3600.0, None)] * 12, 100.0), STORK_I, 0.0, 4.0, (0.0, 0.0))  # 12 h of work
    cap = team_capacity(10_000.0, [uav], [], 10.0, drift_speed_mps=0.1, drift_limit_m=5000.0)
    # 10 h the first day, a night, 2 h the next: 26 h of calendar time, 9.36 km of drift
    assert cap.drift["calendar_h"] == pytest.approx(26.0) and cap.drift["moved_m"] == pytest.approx(9360.0)
    assert cap.drift["finishes_within_limit"] is False
    assert "more than the 5 km limit: replan as it moves" in capacity_line(cap, (0.0, 0.0))
    assert calendar_h(9.0, 10.0) == pytest.approx(9.0) and calendar_h(20.0, 10.0) == pytest.approx(34.0)
    with pytest.raises(InputError, match="operating hours per day 0"):
        team_capacity(1.0, [uav], [], 0.0)
