"""groundstation.planning.metrics against areas, lengths and times worked out by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from shapely.geometry import Point, box

from groundstation.errors import InputError
from groundstation.model import STORK_I
from groundstation.planning.metrics import (border_metrics, clearance_m, coverage_metrics, double_sprayed_m2,
                                            leg_lengths_m, mission_time_s, rest_to_rest_time_s, turn_angles_deg)
from groundstation.planning.flight_times import flight_times_s

OIL = box(0, 0, 100, 100)
SQUARE_PATH = np.array([[0, 0], [100, 0], [100, 100], [0, 100]], float)


def test_coverage_of_a_square_by_two_overlapping_strips() -> None:
    strips = [box(-10, 0, 60, 100), box(50, 0, 100, 100)]  # union 110 x 100, overlap 10 x 100
    m = coverage_metrics(OIL, strips, SQUARE_PATH, [True, False, True], STORK_I)
    assert m["coverage"] == pytest.approx(1.0)
    assert m["overspray"] == pytest.approx(1000 / 11000)
    assert m["double_sprayed_m2"] == pytest.approx(1000)
    assert m["sprayed_m2"] == pytest.approx(11000)
    assert m["oil_m2"] == pytest.approx(10000)


def test_partial_coverage_and_path_measures() -> None:
    strips = [box(0, 0, 50, 100), box(50, 0, 90, 100)]
    m = coverage_metrics(OIL, strips, SQUARE_PATH, [True, False, True], STORK_I)
    assert m["coverage"] == pytest.approx(0.9)
    assert m["overspray"] == pytest.approx(0.0)
    assert m["double_sprayed_m2"] == pytest.approx(0.0)
    assert m["path_length_m"] == pytest.approx(300)
    assert m["spray_length_m"] == pytest.approx(200)
    assert m["turns"] == 2


def test_double_sprayed_counts_every_extra_pass() -> None:
    strips = [box(0, 0, 20, 10), box(10, 0, 30, 10), box(15, 0, 40, 10)]
    # x in [10, 15] and [20, 30] sprayed twice, [15, 20] three times (two extra passes)
    assert double_sprayed_m2(strips) == pytest.approx(5 * 10 + 2 * 5 * 10 + 10 * 10)
    assert double_sprayed_m2([box(0, 0, 10, 10), box(10, 0, 20, 10)]) == 0.0


def test_spray_on_must_have_one_entry_per_leg() -> None:
    with pytest.raises(InputError, match="one per leg"):
        coverage_metrics(OIL, [], SQUARE_PATH, [True], STORK_I)


def test_bad_profile_and_loop_are_refused() -> None:
    with pytest.raises(InputError, match="vehicle profile"):
        mission_time_s(SQUARE_PATH, 0.0, 1.0)
    with pytest.raises(InputError, match="at least 2 waypoints"):
        border_metrics(OIL, np.array([[0.0, 0.0]]), 10.0)


def test_turn_angles_ignore_repeated_points() -> None:
    path = np.array([[0, 0], [10, 0], [10, 0], [20, 5], [20, 5]], float)
    assert turn_angles_deg(path) == pytest.approx([math.degrees(math.atan2(5, 10))])


def _straight_time(d_m: float, v: float, a: float) -> float:
    """Rest to rest on one leg, worked out by hand: triangular when d < v^2 / a."""
    if d_m < v * v / a:
        return 2.0 * math.sqrt(d_m / a)
    return 2 * v / a + (d_m - v * v / a) / v


@pytest.mark.parametrize("d_m", [2.0, 25.0, 100.0, 1000.0])
def test_mission_time_of_one_leg_is_trapezoidal(d_m: float) -> None:
    assert mission_time_s(np.array([[0, 0], [d_m, 0]]), 5.0, 1.0) == pytest.approx(_straight_time(d_m, 5, 1))


def test_mission_time_stops_at_right_angles_and_keeps_speed_when_straight() -> None:
    right = mission_time_s(np.array([[0, 0], [100, 0], [100, 100]]), 5.0, 1.0)
    assert right == pytest.approx(2 * _straight_time(100, 5, 1))
    straight = mission_time_s(np.array([[0, 0], [100, 0], [200, 0]]), 5.0, 1.0)
    assert straight == pytest.approx(_straight_time(200, 5, 1))
    shallow = mission_time_s(np.array([[0, 0], [100, 0], [200, 50]]), 5.0, 1.0)
    length = 100 + math.hypot(100, 50)
    assert _straight_time(length, 5, 1) < shallow < _straight_time(100, 5, 1) + _straight_time(length - 100, 5, 1)


def test_mission_time_adds_climb() -> None:
    path = np.array([[0, 0], [100, 0]])
    assert mission_time_s(path, 5, 1, climb_m=30, climb_rate_mps=3) == pytest.approx(25 + 10)


def test_mission_time_on_short_zigzag_respects_braking() -> None:
    """Corners 1 m apart: the vehicle never reaches cruise; slower than the no-corner bound."""
    zig = np.column_stack([np.arange(11.0), np.tile([0.0, 1.0], 6)[:11]])
    t = mission_time_s(zig, 5.0, 1.0)
    lengths = np.hypot(*np.diff(zig, axis=0).T)
    assert t <= sum(_straight_time(d, 5, 1) for d in lengths) + 1e-9
    assert t > _straight_time(lengths.sum(), 5, 1)


CIRCLE = Point(0, 0).buffer(100, quad_segs=64)


def _ring(radius_m: float, n: int) -> np.ndarray:
    t = np.linspace(0, 2 * math.pi, n, endpoint=False)
    return np.column_stack([radius_m * np.cos(t), radius_m * np.sin(t)])


def test_border_metrics_of_a_loop_around_a_circle() -> None:
    m = border_metrics(CIRCLE, _ring(110, 36), border_offset_m=10.0)
    chord_m = 2 * 110 * math.sin(math.pi / 36)
    assert m["clearance_min_m"] == pytest.approx(110 * math.cos(math.pi / 36) - 100, abs=0.05)
    assert m["clearance_max_m"] == pytest.approx(10.0, abs=0.05)
    assert 110 * math.cos(math.pi / 36) - 100 < m["clearance_mean_m"] < 10.0
    assert m["waypoint_offset_error_max_m"] == pytest.approx(0.0, abs=0.05)
    assert m["spacing_min_m"] == pytest.approx(chord_m)
    assert m["length_m"] == pytest.approx(36 * chord_m)
    assert len(m["leg_clearance_min_m"]) == 36
    assert m["encloses_oil"] and not m["crosses_oil"]


def test_border_metrics_of_a_path_through_the_oil() -> None:
    loop = np.array([[-150, -10], [150, -10], [150, 10], [-150, 10]], float)
    m = border_metrics(CIRCLE, loop, border_offset_m=10.0)
    assert m["crosses_oil"]
    assert m["clearance_min_m"] == 0.0
    assert not m["encloses_oil"]
    assert m["leg_clearance_min_m"][1] == pytest.approx(50.0, abs=0.1)  # the leg at x = 150


def test_border_offset_error_of_a_loop_too_far_out() -> None:
    m = border_metrics(CIRCLE, _ring(130, 72), border_offset_m=10.0)
    assert m["waypoint_offset_error_mean_m"] == pytest.approx(20.0, abs=0.05)


def test_clearance_matches_shapely_distance_with_holes() -> None:
    oil = box(0, 0, 100, 100).difference(box(40, 40, 60, 60))
    xy = np.random.default_rng(1).uniform(-50, 150, (500, 2))
    expected = shapely.distance(shapely.points(xy), oil)
    assert clearance_m(oil, xy) == pytest.approx(expected, abs=1e-9)


def test_open_path_is_not_a_loop() -> None:
    m = border_metrics(CIRCLE, np.array([[-120, 0], [-120, 50]], float), 10.0, closed=False)
    assert m["length_m"] == pytest.approx(50)
    assert not m["encloses_oil"]
    assert m["clearance_min_m"] == pytest.approx(20, abs=0.05)


# ------------------------------------------------------------------ properties

PATHS = arrays(np.float64, st.tuples(st.integers(2, 40), st.just(2)), elements=st.floats(-500, 500))


@settings(max_examples=60, deadline=None)
@given(PATHS, st.floats(0.5, 15.0), st.floats(0.2, 5.0))
def test_mission_time_lies_between_cruising_and_stopping_everywhere(path: np.ndarray, speed: float,
                                                                     accel: float) -> None:
    t = mission_time_s(path, speed, accel)
    lengths = leg_lengths_m(path)
    assert lengths.sum() / speed - 1e-9 <= t <= rest_to_rest_time_s(lengths, speed, accel).sum() + 1e-6


@settings(max_examples=40, deadline=None)
@given(st.floats(-30, 30), st.integers(8, 80), st.floats(0, 6.3))
def test_border_metrics_rules_on_rings(offset_m: float, n: int, phase: float) -> None:
    """A ring of n waypoints at radius 100 + d around the 100 m circle: its chords pass
    (100 + d) cos(pi / n) from the centre, so they cross the oil exactly when that is below 100 m."""
    inner_m = (100 + offset_m) * math.cos(math.pi / n)
    assume(abs(inner_m - 100) > 0.5)  # the oil circle is a polygon: leave its facets alone
    t = np.linspace(0, 2 * math.pi, n, endpoint=False) + phase
    loop = (100 + offset_m) * np.column_stack([np.cos(t), np.sin(t)])
    m = border_metrics(CIRCLE, loop, border_offset_m=10.0)
    assert m["clearance_min_m"] <= m["clearance_mean_m"] + 1e-9 <= m["clearance_max_m"] + 2e-9
    assert min(m["leg_clearance_min_m"]) == pytest.approx(m["clearance_min_m"])
    assert m["crosses_oil"] == (inner_m < 100)
    assert m["encloses_oil"] == (inner_m > 100)
    assert m["clearance_min_m"] == pytest.approx(max(inner_m - 100, 0.0), abs=0.05)


# ------------------------------------------------------------------ border_metrics against a plain reference

def _reference_border_metrics(oil, loop_xy: np.ndarray, kappa: float, closed: bool) -> dict:
    """border_metrics written the straightforward way: shapely distance of every leg and every sample."""
    pts = np.asarray(loop_xy, float)
    if closed and not np.allclose(pts[0], pts[-1]):
        pts = np.vstack([pts, pts[:1]])
    legs = shapely.linestrings(np.stack([pts[:-1], pts[1:]], axis=1))
    leg_min = shapely.distance(legs, oil)
    samples = []
    for a, b in zip(pts[:-1], pts[1:]):
        n = max(math.ceil(math.hypot(*(b - a)) / 1.0), 1)
        samples.append(a + (b - a) * (np.arange(n + 1) / n)[:, None])
    sampled = shapely.distance(shapely.points(np.vstack(samples)), oil)
    wps = pts[:-1] if closed else pts
    error = np.abs(shapely.distance(shapely.points(wps), oil) - kappa)
    return {"leg_clearance_min_m": leg_min, "clearance_min_m": leg_min.min(), "clearance_mean_m": sampled.mean(),
            "clearance_max_m": max(sampled.max(), leg_min.max()), "waypoint_offset_error_mean_m": error.mean(),
            "waypoint_offset_error_max_m": error.max(), "crosses_oil": bool(shapely.intersects(legs, oil).any())}


def _test_loops(oil) -> list[tuple[str, np.ndarray, bool]]:
    """Loops round, through and inside a slick: its kappa offset walked every ~30 m, a ring cutting
    its corners, a wide zigzag across it, and an open path."""
    outline = shapely.union_all([shapely.Polygon(p.exterior) for p in shapely.get_parts(oil)])
    loops = []
    for name, dist_m, step_m in (("offset", 10.0, 30.0), ("tight", 2.0, 45.0), ("inner", -1.0, 20.0)):
        region = outline.buffer(dist_m)
        for k, part in enumerate(shapely.get_parts(region)):
            ring = part.exterior
            if ring.length < 4 * step_m:
                continue
            d = np.linspace(0.0, ring.length, max(int(ring.length / step_m), 4), endpoint=False)
            loops.append((f"{name}{k}", shapely.get_coordinates(shapely.line_interpolate_point(ring, d)), True))
    minx, miny, maxx, maxy = outline.bounds
    x = np.linspace(minx - 20, maxx + 20, 9)
    zig = np.column_stack([x, np.where(np.arange(9) % 2, maxy + 20, miny - 20)])
    loops.append(("zigzag", zig, False))
    loops.append(("zigzag-closed", zig, True))
    return loops


def _reference_cases():
    from support import SCENARIO_NAMES, SCENARIOS
    from gallery import gallery

    cases = list(gallery().items())
    if SCENARIOS.exists():
        from groundstation.geo import leixoes
        from groundstation.io.spill import read_spill

        cases += [(n, read_spill(SCENARIOS / f"{n}.geojson", leixoes()).geometry) for n in SCENARIO_NAMES]
    return cases


@pytest.mark.parametrize("name, oil", _reference_cases(), ids=[n for n, _ in _reference_cases()])
def test_border_metrics_equal_the_plain_reference(name: str, oil) -> None:
    """Same per-leg exact minimum (1e-6 m), sampled mean / max and waypoint errors as shapely distance."""
    for label, loop, closed in _test_loops(oil):
        got = border_metrics(oil, loop, 10.0, closed=closed)
        ref = _reference_border_metrics(oil, loop, 10.0, closed)
        assert got["leg_clearance_min_m"] == pytest.approx(ref["leg_clearance_min_m"], abs=1e-6), label
        for key in ("clearance_min_m", "clearance_mean_m", "clearance_max_m", "waypoint_offset_error_mean_m",
                    "waypoint_offset_error_max_m"):
            assert got[key] == pytest.approx(ref[key], abs=1e-6), (label, key)
        assert got["crosses_oil"] == ref["crosses_oil"], label


def test_dense_outline_takes_the_nearest_query_path_with_the_same_values() -> None:
    """A 20,000-vertex circle: too many candidate segments per sample for the numpy pass."""
    oil = Point(0, 0).buffer(100, quad_segs=5000)
    loop = _ring(110, 24)
    ref = _reference_border_metrics(oil, loop, 10.0, True)
    got = border_metrics(oil, loop, 10.0)
    assert got["leg_clearance_min_m"] == pytest.approx(ref["leg_clearance_min_m"], abs=1e-6)
    assert got["clearance_mean_m"] == pytest.approx(ref["clearance_mean_m"], abs=1e-6)
    assert got["clearance_max_m"] == pytest.approx(ref["clearance_max_m"], abs=1e-6)


@settings(max_examples=30, deadline=None)
@given(st.data())
def test_border_metrics_equal_the_reference_on_random_slicks(data: st.DataObject) -> None:
    from gallery import multipart_with_holes, random_blobs, slivers, stars

    oil = data.draw(st.one_of(random_blobs(), stars(), slivers(), multipart_with_holes()))
    for label, loop, closed in _test_loops(oil):
        got = border_metrics(oil, loop, 10.0, closed=closed)
        ref = _reference_border_metrics(oil, loop, 10.0, closed)
        assert got["leg_clearance_min_m"] == pytest.approx(ref["leg_clearance_min_m"], abs=1e-6), label
        assert got["clearance_mean_m"] == pytest.approx(ref["clearance_mean_m"], abs=1e-6), label
        assert got["clearance_max_m"] == pytest.approx(ref["clearance_max_m"], abs=1e-6), label
        assert got["waypoint_offset_error_max_m"] == pytest.approx(ref["waypoint_offset_error_max_m"], abs=1e-6)
        assert got["crosses_oil"] == ref["crosses_oil"], label


@settings(max_examples=60, deadline=None)
@given(st.lists(arrays(np.float64, st.tuples(st.integers(2, 7), st.just(2)),
                       elements=st.floats(-300, 300, allow_nan=False).map(lambda v: round(v, 1))),
                min_size=1, max_size=6))
def test_flight_times_in_one_pass_equal_each_flight_timed_alone(flights: list[np.ndarray]) -> None:
    """Sortie times of a big plan come from one scan; each must equal that flight's own mission time
    (repeated points, shared take-off and landing spots, U-turns and all)."""
    together = flight_times_s(flights, STORK_I.cruise_speed_mps, STORK_I.accel_mps2)
    alone = [mission_time_s(f, STORK_I.cruise_speed_mps, STORK_I.accel_mps2) for f in flights]
    assert together.shape == (len(flights),)
    assert together == pytest.approx(alone, rel=1e-9, abs=1e-9)


def test_flight_times_need_two_points_a_flight() -> None:
    with pytest.raises(InputError, match="at least two points"):
        flight_times_s([np.array([[0.0, 0.0], [1.0, 0.0]]), np.array([[5.0, 5.0]])], 5.0, 1.0)


def _reference_mission_time_s(path: np.ndarray, v: float, a: float) -> float:
    """The mission-time model written out plainly: corner limits, then a forward and a backward pass as loops."""
    pts = [tuple(path[0])]
    for p in path[1:]:
        if math.dist(p, pts[-1]) > 1e-9:
            pts.append(tuple(p))
    if len(pts) < 2:
        return 0.0
    d = [math.dist(p, q) for p, q in zip(pts, pts[1:])]
    limit = [0.0]
    for p, q, r in zip(pts, pts[1:], pts[2:]):
        u, w = np.subtract(q, p), np.subtract(r, q)
        cos = float(np.dot(u, w) / (np.linalg.norm(u) * np.linalg.norm(w)))
        limit.append(v * min(max(cos, 0.0), 1.0))
    limit.append(0.0)
    s = list(limit)
    for i in range(1, len(s)):
        s[i] = min(s[i], math.sqrt(s[i - 1] ** 2 + 2 * a * d[i - 1]))
    for i in range(len(s) - 2, -1, -1):
        s[i] = min(s[i], math.sqrt(s[i + 1] ** 2 + 2 * a * d[i]))
    total = 0.0
    for length, v0, v1 in zip(d, s, s[1:]):
        peak = min(v, math.sqrt((2 * a * length + v0 ** 2 + v1 ** 2) / 2))
        ramp = (2 * peak ** 2 - v0 ** 2 - v1 ** 2) / (2 * a)
        total += (2 * peak - v0 - v1) / a + max(length - ramp, 0.0) / peak
    return total


@settings(max_examples=80, deadline=None)
@given(arrays(np.float64, st.tuples(st.integers(2, 9), st.just(2)),
              elements=st.floats(-200, 200, allow_nan=False).map(lambda v: round(v, 1))))
def test_mission_time_matches_the_model_written_as_loops(path: np.ndarray) -> None:
    """The vectorised speed passes (a min-plus scan each way) equal plain loops on any path; an earlier
    backward scan was misaligned and stopped the UAV where it need not (found by the flight-times test)."""
    got = mission_time_s(path, STORK_I.cruise_speed_mps, STORK_I.accel_mps2)
    assert got == pytest.approx(_reference_mission_time_s(path, STORK_I.cruise_speed_mps, STORK_I.accel_mps2),
                                rel=1e-9, abs=1e-9)
