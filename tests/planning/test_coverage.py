"""UAV coverage: the thesis' layers, the exact boustrophedon, and the acceptance figures of issue #2."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest
import shapely
from support import SCENARIO_NAMES, shared_path
from gallery import gallery
from shapely import affinity
from shapely.geometry import MultiPolygon, Polygon, box

from groundstation.errors import GeometryError, InputError
from groundstation.io.spill import read_spill
from groundstation.model import STORK_I, CoverageParams, Spill
from groundstation.geo import leixoes
from groundstation.planning.coverage import (LEAD_FRACTION, SprayLegs, band_legs, boustrophedon_cells,
                                             boustrophedon_coverage, boustrophedon_legs, check_coverage_inputs,
                                             layers_coverage, mission_time_objective, order_legs, plan_coverage,
                                             route_length_objective, sprayable_turns, swath_union, trim_legs,
                                             with_turns)
from groundstation.planning.metrics import (as_multipolygon, coverage_metrics, leg_lengths_m, spray_footprints,
                                            sprayed_union, strip_polygons)

L = CoverageParams().swath_m


def launch_below(geom: shapely.Geometry, gap_m: float = 100.0) -> tuple[float, float]:
    """A launch point ``gap_m`` south of the slick's bounding box, at its middle."""
    minx, miny, maxx, _ = geom.bounds
    return ((minx + maxx) / 2.0, miny - gap_m)


def spill_of(geom: shapely.Geometry, name: str = "test") -> Spill:
    return Spill(geometry=as_multipolygon(geom), frame=leixoes(), name=name)


def test_swath_follows_eq_4_1_and_4_2() -> None:
    params = CoverageParams(spray_height_m=10.0, nozzle_half_angle_deg=30.0)
    d = 2 * 10.0 * math.tan(math.radians(30.0))
    assert params.swath_m == pytest.approx(math.sqrt(d * d / 2))
    assert CoverageParams(swath_width_m=5.0).swath_m == 5.0


# ------------------------------------------------------------------ layers (thesis)

def test_layers_on_a_rectangle_zigzag_at_layer_centres() -> None:
    legs = layers_coverage(box(0, 0, 100, 40), 10.0, 12.0)
    xyz = np.array([leg.coords for leg in legs])
    assert xyz[:, :, 1].tolist() == [[5, 5], [15, 15], [25, 25], [35, 35], [45, 45]][: len(legs)]
    assert len(legs) == 5  # the top edge's points (y = 40) open a fifth layer, as the thesis' binning does
    assert xyz[0, :, 0].tolist() == [0, 100] and xyz[1, :, 0].tolist() == [100, 0]  # alternating
    assert (xyz[:, :, 2] == 12.0).all()


def test_layers_on_raw_vertices_skip_layers_without_contour_points() -> None:
    legs = layers_coverage(box(0, 0, 100, 40), 10.0, 10.0, contour_spacing_m=0.0)
    assert [leg.coords[0][1] for leg in legs] == [5, 45]


def test_layers_spray_across_the_gap_of_a_u() -> None:
    u = gallery()["u"]
    legs = layers_coverage(u, L, 10.0)
    water = shapely.union_all(legs).difference(u.buffer(L / 2 + 1e-6))
    assert water.length > 1000  # legs at arm height span the open-water bay


# ------------------------------------------------------------------ boustrophedon building blocks

def test_band_legs_cover_the_tips_of_a_diamond() -> None:
    diamond = Polygon([(0, -50), (50, 0), (0, 50), (-50, 0)])
    band, s, e = band_legs(diamond, 0.0, 10.0, 0.0)
    assert len(band) == 10
    covered = shapely.intersection(diamond, sprayed_union(strip_polygons(s, e, 10.0))).area
    assert covered == pytest.approx(diamond.area, rel=1e-9)
    centre_only = np.abs(s[:, 1])  # at the band centre the diamond is narrower than the band
    assert (np.hypot(*(e - s).T) > 2 * (50 - centre_only) + 1e-9).all()


def test_band_legs_split_at_a_hole_and_at_a_bay() -> None:
    holes = gallery()["holes"]
    band, _, _ = band_legs(holes, 0.0, L, 0.0)
    assert np.bincount(band).max() == 3  # a band through both holes has three legs
    cells = boustrophedon_cells(*_sweep(holes, 0.0))
    assert cells.max() + 1 >= 4


def _sweep(geom: shapely.Geometry, angle_deg: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    band, s, e = band_legs(geom, angle_deg, L, 0.0)
    d = np.array([math.cos(math.radians(angle_deg)), math.sin(math.radians(angle_deg))])
    return band, s @ d, e @ d


def test_one_cell_for_a_convex_blob() -> None:
    cells = boustrophedon_cells(*_sweep(gallery()["blob"], 30.0))
    assert cells.max() == 0


def test_sweep_follows_a_long_thin_rectangle() -> None:
    strip = affinity.rotate(box(-300, -20, 300, 20), 30.0, origin=(0, 0))
    legs = boustrophedon_legs(strip, L, (0.0, -200.0))
    assert abs(((legs.sweep_angle_deg - 30.0 + 90) % 180) - 90) < 2.0


def test_swath_union_matches_the_generic_union() -> None:
    for name in ("blob", "holes", "multipart_holes", "large"):
        legs = boustrophedon_legs(gallery()[name], L, (0.0, -3000.0))
        fast = swath_union(legs, L)
        generic = sprayed_union(strip_polygons(legs.starts, legs.ends, L))
        assert fast.symmetric_difference(generic).area < 1e-6 * generic.area, name


def test_objective_is_passed_in() -> None:
    u = gallery()["u"]
    launch = np.array(launch_below(u))
    by_time = boustrophedon_legs(u, L, tuple(launch), objective=mission_time_objective)
    by_length = boustrophedon_legs(u, L, tuple(launch), objective=route_length_objective)
    assert (route_length_objective(by_length.path_xy(), launch, STORK_I)
            <= route_length_objective(by_time.path_xy(), launch, STORK_I) + 1e-6)
    assert (mission_time_objective(by_time.path_xy(), launch, STORK_I)
            <= mission_time_objective(by_length.path_xy(), launch, STORK_I) + 1e-6)


def test_route_starts_at_the_end_nearest_launch() -> None:
    square = box(0, 0, 200, 200)
    for launch in [(-50.0, -50.0), (250.0, 250.0), (250.0, -50.0)]:
        legs = boustrophedon_legs(square, L, launch)
        first = np.hypot(*(legs.starts[0] - launch))
        assert first <= np.hypot(*(legs.ends[-1] - launch)) + 1e-9
        corner = min(math.dist(launch, c) for c in square.exterior.coords)
        assert first < corner + L, launch


def test_coverage_lines_carry_the_altitude() -> None:
    lines = boustrophedon_coverage(gallery()["star"], L, 15.0, (0.0, -300.0))
    assert {c[2] for line in lines for c in line.coords} == {15.0}


# ------------------------------------------------------------------ input errors

def _nan_triangle() -> Polygon:
    return shapely.polygons(np.array([[0, 0], [math.nan, 10], [10, 0], [0, 0]]))


@pytest.mark.parametrize("make, swath, error, words", [
    (Polygon, 8.0, GeometryError, "empty"),
    (lambda: Polygon([(0, 0), (10, 10), (10, 0), (0, 10)]), 8.0, GeometryError, "invalid"),
    (_nan_triangle, 8.0, GeometryError, "NaN"),
    (lambda: box(0, 0, 100, 100), 0.0, InputError, "positive"),
    (lambda: box(0, 0, 100, 100), math.nan, InputError, "positive"),
], ids=["empty", "bowtie", "nan", "zero-swath", "nan-swath"])
@pytest.mark.filterwarnings("ignore:invalid value encountered")
def test_bad_inputs_say_what_is_wrong(make: Callable[[], Polygon], swath: float, error: type, words: str) -> None:
    with pytest.raises(error, match=words):
        check_coverage_inputs(make(), swath)


@pytest.mark.parametrize("method", ["boustrophedon", "layers"])
def test_a_slick_narrower_than_the_swath_gets_one_pass(method: str) -> None:
    """7.99 m across, tilted, under an 8.16 m swath: one pass covers it (it used to be refused)."""
    geom = affinity.rotate(Polygon([(0, 0), (7.99, 0), (7.0, 3.0), (1.0, 3.5)]), 33.0, origin=(0, 0))
    plan = plan_coverage(spill_of(geom), STORK_I, CoverageParams(method=method), launch_below(geom))
    assert len(plan.spray_legs) == 1 and len(plan.sorties) == 1
    swath = shapely.buffer(plan.spray_legs[0], plan.swath_width_m / 2, cap_style="flat")
    assert geom.difference(swath).area <= 0.01 * geom.area  # measured here, not taken from the plan's metrics


def test_unknown_method_is_refused() -> None:
    with pytest.raises(InputError, match="layers"):
        plan_coverage(spill_of(box(0, 0, 100, 100)), STORK_I, CoverageParams(method="zigzag"),  # type: ignore[arg-type]
                      (0.0, 0.0))


# ------------------------------------------------------------------ gallery rules

#: Farthest a spray leg may pass from oil: half a swath across, plus the lead along the leg.
REACH_M = math.hypot(L / 2, LEAD_FRACTION * L) + 0.05  # + the chord error of shapely's round buffer


@pytest.mark.parametrize("name", sorted(gallery()))
def test_gallery_coverage_and_no_spray_over_open_water(name: str) -> None:
    geom = gallery()[name]
    launch = tuple(np.array(geom.centroid.coords)[0]) if name == "large" else launch_below(geom)
    plan = plan_coverage(spill_of(geom, name), STORK_I, CoverageParams(), launch)
    assert plan.metrics["coverage"] >= 0.995, name
    legs = shapely.union_all(np.asarray(plan.spray_legs, dtype=object))
    assert legs.difference(geom.buffer(REACH_M)).length < 1e-6, name


# ------------------------------------------------------------------ acceptance on the shared scenarios

def _scenario(name: str) -> Spill:
    return read_spill(shared_path("scenarios", f"{name}.geojson"))


def _both(spill: Spill) -> tuple[dict, dict]:
    launch = launch_below(spill.geometry)
    layers = plan_coverage(spill, STORK_I, CoverageParams(method="layers"), launch)
    bous = plan_coverage(spill, STORK_I, CoverageParams(method="boustrophedon"), launch)
    return layers.metrics, bous.metrics


@pytest.fixture(scope="module")
def scenario_metrics() -> dict[str, tuple[dict, dict]]:
    return {name: _both(_scenario(name)) for name in SCENARIO_NAMES}


@pytest.mark.parametrize("name", SCENARIO_NAMES)
def test_boustrophedon_covers_and_is_no_slower_than_layers(name: str,
                                                           scenario_metrics: dict[str, tuple[dict, dict]]) -> None:
    layers, bous = scenario_metrics[name]
    assert bous["coverage"] >= 0.995
    assert bous["mission_time_s"] <= layers["mission_time_s"]


@pytest.mark.parametrize("name", ["u-shape", "slick-with-hole"])
def test_overspray_at_least_30_percent_lower_than_layers(name: str,
                                                         scenario_metrics: dict[str, tuple[dict, dict]]) -> None:
    layers, bous = scenario_metrics[name]
    assert bous["overspray"] <= 0.7 * layers["overspray"]


def test_no_spray_over_the_hole() -> None:
    spill = _scenario("slick-with-hole")
    plan = plan_coverage(spill, STORK_I, CoverageParams(), launch_below(spill.geometry))
    hole = Polygon(spill.polygons[0].interiors[0])
    legs = shapely.union_all(np.asarray(plan.spray_legs, dtype=object))
    assert legs.intersection(hole.buffer(-REACH_M)).length == 0.0
    layers = plan_coverage(spill, STORK_I, CoverageParams(method="layers"), launch_below(spill.geometry))
    layer_legs = shapely.union_all(np.asarray(layers.spray_legs, dtype=object))
    assert layer_legs.intersection(hole.buffer(-REACH_M)).length > 100.0


REAL_SLICKS = [("noaa-nesdis", "20160516_0013d.shp"), ("noaa-nesdis", "20190417_2351.shp"),
               ("noaa-nesdis", "Overflight1050_May14.shp"), ("ksat", "RS2_20151116_Oil.gml")]


@pytest.mark.parametrize("folder, filename", REAL_SLICKS)
def test_real_outlines_are_covered(folder: str, filename: str) -> None:
    spill = read_spill(shared_path("data", "slicks", folder, filename))
    legs = boustrophedon_legs(spill.geometry, L, tuple(np.array(spill.geometry.centroid.coords)[0]))
    covered = shapely.intersection(spill.geometry, swath_union(legs, L), grid_size=1e-6).area
    assert covered / spill.area_m2 >= 0.995


def test_gallery_multipolygon_touching_parts_is_planned() -> None:
    geom = gallery()["touching"]
    assert isinstance(geom, MultiPolygon)
    plan = plan_coverage(spill_of(geom), STORK_I, CoverageParams(), (0.0, -50.0))
    assert plan.metrics["coverage"] >= 0.995
    assert leg_lengths_m(np.asarray(plan.path.coords)[:, :2]).sum() == pytest.approx(plan.metrics["path_length_m"])


F2C_ROUTE_M = {"a_ellipse": 10_200.0, "b_U_concave": 16_995.0, "c_hole": 12_519.0}
#: Route / Fields2Cover route of the coverage-target mode (99.5 %), as measured (docs/coverage.md), + 0.2 %.
#: Issue #2 asks for <= 1.0: met on b_U_concave only.



def _f2c_slick(name: str) -> shapely.Geometry:
    import json

    from shapely.geometry import shape

    data = json.loads(shared_path("scenarios", "reference", f"{name}.geojson").read_text())
    return shape(data["features"][0]["properties"]["local_enu_m"])


def _strip_coverage(geom: shapely.Geometry, legs: SprayLegs, swath_m: float) -> float:
    """Coverage as the plan metrics measure it: strips of width L around every spray leg, turn wedges."""
    path = legs.path_xy()
    return coverage_metrics(geom, spray_footprints(legs.starts, legs.ends, swath_m), path, legs.spray_on(),
                            STORK_I)["coverage"]


@pytest.mark.parametrize("name", sorted(F2C_ROUTE_M))
def test_fields2cover_reference_slicks(name: str) -> None:
    """Full coverage on Fields2Cover's slicks at swath 8 m; route (first to last swath, transits,
    no launch) within 5 % of its straight-transit figure."""
    geom = _f2c_slick(name)
    legs = boustrophedon_legs(geom, 8.0, launch_below(geom), objective=route_length_objective, lead_m=0.0)
    covered = shapely.intersection(geom, swath_union(legs, 8.0), grid_size=1e-6).area
    assert covered / geom.area >= 0.995
    assert leg_lengths_m(legs.path_xy()).sum() <= 1.05 * F2C_ROUTE_M[name]


@pytest.mark.parametrize("name", sorted(F2C_ROUTE_M))
def test_fields2cover_comparison_at_coverage_target(name: str) -> None:
    """Issue #2's comparison: coverage >= 99.5 % (metrics.coverage_metrics on metrics.spray_footprints:
    strips of width L, turn wedges where the sprayer stays on) with the coverage-target mode (route
    objective, no lead) and a route no longer than Fields2Cover's straight-transit figure."""
    geom = _f2c_slick(name)
    legs = boustrophedon_legs(geom, 8.0, launch_below(geom), objective=route_length_objective, lead_m=0.0,
                              coverage_target=0.995)
    assert _strip_coverage(geom, legs, 8.0) >= 0.995
    ratio = leg_lengths_m(legs.path_xy()).sum() / F2C_ROUTE_M[name]
    assert ratio <= 1.0
    full = boustrophedon_legs(geom, 8.0, launch_below(geom), objective=route_length_objective, lead_m=0.0)
    assert ratio < leg_lengths_m(full.path_xy()).sum() / F2C_ROUTE_M[name] - 0.01  # >= 1 % shorter than 100 %


def test_trim_legs_reaches_the_target_exactly_and_says_so() -> None:
    """Trimmed legs cover at least the target; the fraction returned is the measured one."""
    geom = gallery()["star"]
    launch = np.array(launch_below(geom))
    band, s, e = band_legs(geom, 20.0, L, 0.0)
    a, b, _ = order_legs(band, s, e, 20.0, launch, STORK_I, route_length_objective)
    legs = SprayLegs(a, b, 20.0)
    for target in (0.999, 0.99, 0.97):
        trimmed, covered = trim_legs(geom, legs, L, target)
        measured = _strip_coverage(geom, trimmed, L)
        assert measured >= target and covered == pytest.approx(measured, abs=1e-7)  # metrics snap to 1e-6 m
        assert leg_lengths_m(trimmed.path_xy()).sum() < leg_lengths_m(legs.path_xy()).sum()
    assert trim_legs(geom, legs, L, 1.0)[0] is legs  # nothing to give up


def test_coverage_target_plan_keeps_the_target_and_its_lead() -> None:
    """plan_coverage with CoverageParams.coverage_target: the plan's own coverage metric holds it, it sprays
    less and flies no longer than at 100 %, and no spray leg reaches farther from oil than the default rule."""
    geom = gallery()["holes"]
    launch = launch_below(geom)
    full = plan_coverage(spill_of(geom), STORK_I, CoverageParams(), launch)
    part = plan_coverage(spill_of(geom), STORK_I, CoverageParams(coverage_target=0.99), launch)
    assert part.metrics["coverage"] >= 0.99
    assert part.metrics["spray_length_m"] < full.metrics["spray_length_m"]
    assert part.metrics["mission_time_s"] <= full.metrics["mission_time_s"] + 1e-6  # 100 % plans compete too
    legs = shapely.union_all(np.asarray(part.spray_legs, dtype=object))
    assert legs.difference(geom.buffer(REACH_M)).length < 1e-6


@pytest.mark.parametrize("target", [0.0, 1.5, math.nan])
def test_coverage_target_must_be_a_fraction(target: float) -> None:
    with pytest.raises(InputError, match="coverage target"):
        boustrophedon_legs(box(0, 0, 100, 100), L, (0.0, 0.0), coverage_target=target)


def _sprayed_chains(legs: SprayLegs) -> list[list[np.ndarray]]:
    """The flown path cut where the sprayer switches: one polyline per continuously sprayed stretch."""
    chains: list[list[np.ndarray]] = []
    for i in range(len(legs)):
        if chains and np.allclose(chains[-1][-1], legs.starts[i], atol=1e-6):
            chains[-1].append(legs.ends[i])
        else:
            chains.append([legs.starts[i], legs.ends[i]])
    return chains


@pytest.mark.parametrize("name", sorted(F2C_ROUTE_M))
def test_sprayed_turns_footprint_is_the_flown_polyline_buffered(name: str) -> None:
    """The footprint the coverage-target mode counts (strips + turn wedges) is, independently, shapely's
    buffer of every continuously sprayed polyline with flat ends and round joins (the UAV turning over the
    joint with the sprayer on); the mission switches the sprayer only at the ends of those polylines; no
    sprayed transit strays farther than L/2 from oil (never across the hole or open water)."""
    geom = _f2c_slick(name)
    legs = boustrophedon_legs(geom, 8.0, launch_below(geom), objective=route_length_objective, lead_m=0.0,
                              coverage_target=0.995)
    chains = _sprayed_chains(legs)
    assert len(chains) < len(legs)  # the mode did keep the sprayer on through turns
    flown = shapely.union_all([shapely.LineString(c).buffer(4.0, cap_style="flat", join_style="round", quad_segs=16)
                               for c in chains])
    ours = swath_union(legs, 8.0)
    assert abs(flown.intersection(geom).area - ours.intersection(geom).area) <= 1e-4 * geom.area
    assert shapely.symmetric_difference(flown, ours).area <= 1e-3 * geom.area
    d = legs.ends - legs.starts
    along = np.array([math.cos(math.radians(legs.sweep_angle_deg)), math.sin(math.radians(legs.sweep_angle_deg))])
    transit = np.abs(d @ np.array([-along[1], along[0]])) > 1e-6  # sprayed transits cross the bands
    near = geom.buffer(4.0 + 1e-6)
    assert transit.any() and all(near.covers(shapely.LineString([a, b]))
                                 for a, b in zip(legs.starts[transit], legs.ends[transit]))


def test_sprayable_turns_are_tip_turns_only() -> None:
    """A transit between adjacent bands at a tip may be sprayed; one across open water (or between bands
    two apart) may not; with_turns makes exactly the flagged transits spray legs, on the same path."""
    oil = shapely.union(box(0, 0, 100, 24), box(300, 0, 400, 24))
    legs = SprayLegs(np.array([[0.0, 4.0], [100.0, 12.0], [300.0, 20.0], [400.0, 4.0]]),
                     np.array([[100.0, 4.0], [0.0, 12.0], [400.0, 20.0], [300.0, 12.0]]), 0.0)
    # leg 0 -> 1: a tip turn (100, 4) -> (100, 12); 1 -> 2: across 200 m of water; 2 -> 3: two bands apart
    assert sprayable_turns(oil, legs, 8.0).tolist() == [True, False, False]
    both = with_turns(legs, np.array([True, False, False]))
    assert len(both) == 5 and np.allclose(both.starts[1], [100.0, 4.0]) and np.allclose(both.ends[1], [100.0, 12.0])
    assert leg_lengths_m(both.path_xy()).sum() == pytest.approx(leg_lengths_m(legs.path_xy()).sum())
