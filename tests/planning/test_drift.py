"""The slick's drift (planning/drift.py): velocity from forcing or observations, missions moved onto it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from groundstation.errors import InputError, PlanningError, SpacingError
from groundstation.geo import LEIXOES_LAT, LEIXOES_LON, LocalFrame
from groundstation.model import NAN, ROAZ_II, STORK_I, GeoPoint, MavCmd, MavFrame, Mission, MissionItem
from groundstation.planning.drift import (
    Drift, compensate_mission, drift_spacing_m, estimate_drift, forcing_drift,
)
from groundstation.planning.metrics import leg_times_s

FRAME = LocalFrame(LEIXOES_LAT, LEIXOES_LON)
HOME = GeoPoint(LEIXOES_LAT, LEIXOES_LON, 0.0)


def mission_of(points_en: list[tuple[float, float]], kind: str = "uav", alt_m: float = 10.0) -> Mission:
    lon, lat = FRAME.to_wgs84([p[0] for p in points_en], [p[1] for p in points_en])
    items: list[MissionItem] = []
    for k, (la, lo) in enumerate(zip(lat, lon)):
        items.append(MissionItem(MavCmd.NAV_WAYPOINT, MavFrame.GLOBAL_RELATIVE_ALT_INT, 0.0, 0.0, 0.0, NAN,
                                 float(la), float(lo), alt_m))
        if k == 0:
            items.append(MissionItem(MavCmd.DO_SET_ACTUATOR, MavFrame.MISSION, param1=1.0))
    items.append(MissionItem(MavCmd.NAV_RETURN_TO_LAUNCH, MavFrame.MISSION))
    return Mission("uav1" if kind == "uav" else "asv1", kind, HOME, tuple(items))  # type: ignore[arg-type]


def nav_en(mission: Mission) -> np.ndarray:
    nav = [i for i in mission.items if i.command == MavCmd.NAV_WAYPOINT]
    e, n = FRAME.to_enu([i.lon_deg for i in nav], [i.lat_deg for i in nav])
    return np.column_stack([e, n])


ZIGZAG = [(x, y) for k, y in enumerate(range(40, 120, 8)) for x in ((-50, 50) if k % 2 == 0 else (50, -50))]


def test_forcing_is_current_plus_three_percent_of_the_wind_deflected_clockwise() -> None:
    assert forcing_drift((0.0, 0.0), (10.0, 0.0)).east_mps == pytest.approx(0.3)
    turned = forcing_drift((0.0, 0.0), (0.0, 10.0), deflection_deg=90.0)   # wind toward north, deflected east
    assert turned.east_mps == pytest.approx(0.3) and turned.north_mps == pytest.approx(0.0, abs=1e-12)
    assert forcing_drift((0.1, -0.2), (0.0, 0.0)).bearing_deg == pytest.approx(math.degrees(math.atan2(0.1, -0.2)) % 360)
    with pytest.raises(InputError, match="windage"):
        forcing_drift((0, 0), (5, 0), windage=0.5)
    with pytest.raises(InputError, match="not finite"):
        Drift(math.nan, 0.0)


def test_estimate_recovers_a_drift_within_its_own_error_bars() -> None:
    rng = np.random.default_rng(7)
    t = np.linspace(0.0, 60.0, 25)
    truth = np.array([0.17, -0.08])
    xy = np.outer(t, truth) + rng.normal(0.0, 0.5, (len(t), 2)) + (12.0, -3.0)
    est = estimate_drift(t, xy)
    error = math.hypot(est.drift.east_mps - truth[0], est.drift.north_mps - truth[1])
    assert error <= 3 * est.sigma_mps and 0.003 < est.sigma_mps < 0.05
    assert est.observations == 25 and est.span_s == pytest.approx(60.0) and 0.3 < est.residual_m < 1.0
    assert est.drift.source == "estimated"


def test_a_wild_first_sighting_is_set_aside() -> None:
    """What the demo's camera gave once (seed 6): the first frame "with the whole slick" at the bottom of
    the climb showed only part of it, 25 m off; 16 good sightings follow. Plain least squares made that
    0.25 +- 0.08 m/s toward 359 deg; the truth is 0.10 toward 45."""
    rng = np.random.default_rng(6)
    t = np.r_[64.5, np.linspace(72.0, 109.5, 16)]
    xy = (5.5, 4.8) + np.outer(t - 72.0, (0.0707, 0.0707)) + rng.normal(0.0, 0.05, (len(t), 2))
    xy[0] = (13.8, -15.4)
    est = estimate_drift(t, xy)
    assert est.outliers == 1 and est.observations == 16
    assert math.hypot(est.drift.east_mps - 0.0707, est.drift.north_mps - 0.0707) < 0.01
    assert est.sigma_mps < 0.005 and est.drift.bearing_deg == pytest.approx(45.0, abs=5.0)


def test_estimate_refuses_too_little_evidence_and_skips_non_finite_points() -> None:
    with pytest.raises(InputError, match="at least 3"):
        estimate_drift([0.0, 10.0], [(0, 0), (1, 1)])
    with pytest.raises(InputError, match="span 2.0 s"):
        estimate_drift([0.0, 1.0, 2.0], [(0, 0), (1, 1), (2, 2)])
    with pytest.raises(InputError, match="3 times but 2"):
        estimate_drift([0.0, 1.0, 2.0], [(0, 0), (1, 1)])
    est = estimate_drift([0.0, 10.0, 20.0, math.nan, 30.0], [(0, 0), (1, 0), (2, 0), (9, 9), (math.nan, 0)])
    assert est.observations == 3 and est.drift.east_mps == pytest.approx(0.1)


def test_zero_drift_leaves_the_mission_as_it_is() -> None:
    mission = mission_of(ZIGZAG)
    comp = compensate_mission(mission, FRAME, Drift(), 120.0, STORK_I)
    assert comp.mission == mission and set(comp.shift_m) == {0.0}


def test_moved_waypoints_meet_the_drifting_plan_at_their_own_eta() -> None:
    """The fixed point, checked independently: recompute the ETAs on the moved path with the planner's time
    model; each moved waypoint minus the drift over (elapsed + ETA) is the planned waypoint, to a millimetre."""
    mission = mission_of(ZIGZAG)
    drift, elapsed = Drift(0.25, 0.15), 40.0
    comp = compensate_mission(mission, FRAME, drift, elapsed, STORK_I)
    planned, moved = nav_en(mission), nav_en(comp.mission)
    home = np.array([[0.0, 0.0]])
    eta = 10.0 / STORK_I.climb_rate_mps + np.cumsum(
        leg_times_s(np.vstack([home, moved]), STORK_I.cruise_speed_mps, STORK_I.accel_mps2))
    back = moved - np.outer(elapsed + eta, [drift.east_mps, drift.north_mps])
    assert np.abs(back - planned).max() < 1e-3
    assert np.allclose(comp.eta_s, eta, atol=1e-3)
    assert comp.shift_m[0] == pytest.approx(math.hypot(0.25, 0.15) * (elapsed + eta[0]), rel=1e-6)
    assert comp.shift_m[-1] > comp.shift_m[0] + 0.29 * (eta[-1] - eta[0])
    # only the waypoints moved; DO items and RTL are as they were, in the same order
    assert [i.command for i in comp.mission.items] == [i.command for i in mission.items]
    assert all(a == b for a, b in zip(comp.mission.items, mission.items) if a.command != MavCmd.NAV_WAYPOINT)
    assert "first waypoint" in comp.summary()


def test_eta_counts_from_where_the_vehicle_is() -> None:
    """A UAV already hovering at the spray height next to the first waypoint gets there much sooner."""
    mission = mission_of(ZIGZAG)
    lon, lat = FRAME.to_wgs84(-50.0, 35.0)
    near = compensate_mission(mission, FRAME, Drift(0.2, 0.0), 0.0, STORK_I, start=GeoPoint(float(lat), float(lon), 10.0))
    far = compensate_mission(mission, FRAME, Drift(0.2, 0.0), 0.0, STORK_I)
    assert near.eta_s[0] < 4.0 < far.eta_s[0]


def test_a_vehicle_too_slow_for_the_drift_is_refused() -> None:
    with pytest.raises(PlanningError, match="cannot follow the slick"):
        compensate_mission(mission_of(ZIGZAG), FRAME, Drift(2.0, 0.0), 0.0, STORK_I)


def test_asv_spacing_is_checked_after_moving_and_the_advice_is_enough() -> None:
    """Waypoints 30 m apart sailed against a 0.3 m/s drift come closer than 30 m; the spacing the error
    advises keeps them >= 30 m."""
    def loop(spacing: float) -> list[tuple[float, float]]:
        return [(-spacing * k, 0.0) for k in range(8)]            # sailing west, the drift goes east

    drift = Drift(0.3, 0.0)
    with pytest.raises(SpacingError, match="less than 30 m") as err:
        compensate_mission(mission_of(loop(30.0), "asv", 0.0), FRAME, drift, 0.0, ROAZ_II, min_spacing_m=30.0)
    wider = drift_spacing_m(30.0, drift, ROAZ_II)
    assert f"at least {wider:.0f} m" in str(err.value)
    comp = compensate_mission(mission_of(loop(wider), "asv", 0.0), FRAME, drift, 0.0, ROAZ_II, min_spacing_m=30.0)
    assert np.hypot(*np.diff(nav_en(comp.mission), axis=0).T).min() >= 30.0
