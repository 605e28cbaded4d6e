"""The ASV's rules hold by construction at scale: many separate patches, real multi-record outlines, item limit.

Every check is made again here from the waypoints with plain shapely (not from the plan's metrics):
consecutive waypoints (transits and the closing leg included) at least the spacing apart, every leg at
least 0.5 kappa from the oil.
"""

from __future__ import annotations

import numpy as np
import pytest
import shapely
from shapely import affinity
from shapely.geometry import MultiPolygon, Point, box

from support import shared_path
from groundstation.geo import leixoes
from groundstation.model import ROAZ_II, BorderParams, BorderPlan, Spill
from groundstation.planning.border import plan_asv_team
from groundstation.planning.border.plan import ITEM_MARGIN, mission_items
from groundstation.planning.metrics import as_multipolygon
from groundstation.planning.missions import MAX_MISSION_ITEMS, asv_mission, validate_mission

KAPPA = 10.0
SPACING = 30.0
PARAMS = BorderParams(border_offset_m=KAPPA, spacing_m=SPACING)


def spill_of(geom) -> Spill:
    return Spill(as_multipolygon(geom), leixoes(), "test")


def patches(seed: int, n: int = 20, extent_m: float = 1500.0) -> MultiPolygon:
    """``n`` separate random discs and star-ish polygons (seeded), none touching another."""
    rng = np.random.default_rng(seed)
    parts: list = []
    while len(parts) < n:
        centre = rng.uniform(-extent_m, extent_m, 2)
        radius = rng.uniform(8.0, 90.0)
        if rng.random() < 0.5:
            part = Point(*centre).buffer(radius, quad_segs=int(rng.integers(2, 16)))
        else:
            k = int(rng.integers(5, 14))
            angles = np.sort(rng.uniform(0, 2 * np.pi, k))
            radii = radius * rng.uniform(0.3, 1.0, k)
            part = shapely.Polygon(np.c_[centre[0] + radii * np.cos(angles), centre[1] + radii * np.sin(angles)])
            part = part.buffer(0)
        if part.area > 1.0 and all(part.distance(q) > 1.0 for q in parts):
            parts.append(part)
    return MultiPolygon(parts)


def flown_xy(plan: BorderPlan) -> np.ndarray:
    """The waypoints as the mission flies them (a single closed loop gets its first waypoint again)."""
    xy = np.array([[w.east_m, w.north_m] for w in plan.waypoints])
    return np.vstack([xy, xy[:1]]) if plan.path.is_closed and plan.metrics.get("loops_count", 1) == 1 else xy


def assert_rules(spill: Spill, plan: BorderPlan, spacing_m: float = SPACING) -> None:
    xy = flown_xy(plan)
    gaps = np.hypot(*np.diff(xy, axis=0).T)
    assert gaps.min() >= spacing_m - 1e-6, f"waypoints {int(np.argmin(gaps))}/{int(np.argmin(gaps)) + 1} " \
                                           f"are {gaps.min():.2f} m apart"
    legs = shapely.linestrings(np.stack([xy[:-1], xy[1:]], axis=1))
    clearance = shapely.distance(legs, spill.geometry)
    assert clearance.min() >= 0.5 * KAPPA, f"leg {int(np.argmin(clearance))} passes {clearance.min():.2f} m from oil"


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_twenty_separate_patches_keep_spacing_and_clearance(seed: int) -> None:
    # before #13, seed 3's flight crossed a patch on a transit (0.0 m) and the ring of patches below
    # had a 16.9 m transit
    spill = spill_of(patches(seed))
    plan = plan_asv_team(spill, [ROAZ_II], PARAMS, [(0.0, -3000.0)])[0]
    assert plan.metrics["loops_count"] > 1
    assert_rules(spill, plan)


def ring_of_patches() -> MultiPolygon:
    """A patch in the middle of eight others (its straight transits to the far ones cross oil)."""
    centre = box(-40, -40, 40, 40)
    around = [affinity.translate(box(-60, -25, 60, 25), 220 * np.cos(a), 220 * np.sin(a))
              for a in np.linspace(0, 2 * np.pi, 8, endpoint=False)]
    return MultiPolygon([centre, *around])


def comb() -> MultiPolygon:
    """Ten long thin teeth with 52 m of water between: separate loops (> 2 (kappa + r)), 32 m apart."""
    return MultiPolygon([box(x, 0, x + 6, 600) for x in np.arange(0, 580, 58.0)])


@pytest.mark.parametrize("shape", [ring_of_patches, comb], ids=["ring-of-patches", "comb"])
@pytest.mark.parametrize("n_asvs", [1, 2])
def test_unseen_multi_part_shapes(shape, n_asvs: int) -> None:
    spill = spill_of(shape())
    starts = [(0.0, -800.0), (500.0, -800.0)][:n_asvs]
    plans = plan_asv_team(spill, [ROAZ_II] * n_asvs, PARAMS, starts)
    assert sum(p.metrics["loops_count"] for p in plans) >= 9
    for plan in plans:
        assert_rules(spill, plan)


def test_a_loop_over_the_item_limit_is_widened_to_fit_and_says_so() -> None:
    spill = spill_of(box(0, 0, 40_000, 2_000))  # 84 km loop: about 2800 waypoints at 30 m
    plan = plan_asv_team(spill, [ROAZ_II], PARAMS, [(0.0, -500.0)])[0]
    (warning,) = plan.metrics["warnings"]
    assert warning.startswith("asv1: the 84.") and "spacing widened to" in warning
    assert plan.metrics["spacing_m"] > SPACING
    assert mission_items(plan, PARAMS) <= MAX_MISSION_ITEMS - ITEM_MARGIN
    assert_rules(spill, plan, plan.metrics["spacing_m"])
    mission = asv_mission(plan, spill.frame, _home(spill), acceptance_radius_m=2.0)
    validate_mission(mission, min_spacing_m=SPACING * 0.999)


def test_with_a_sprinkler_servo_the_budget_counts_its_items() -> None:
    spill = spill_of(box(0, 0, 20_000, 2_000))  # 44 km: fits without a servo, not with one item per waypoint
    plain = plan_asv_team(spill, [ROAZ_II], PARAMS, [(0.0, -500.0)])[0]
    served = plan_asv_team(spill, [ROAZ_II], BorderParams(KAPPA, SPACING, sprinkler_servo=9), [(0.0, -500.0)])[0]
    assert "warnings" not in plain.metrics
    assert served.metrics["warnings"]
    assert mission_items(served, BorderParams(KAPPA, SPACING, sprinkler_servo=9)) <= MAX_MISSION_ITEMS - ITEM_MARGIN
    mission = asv_mission(served, spill.frame, _home(spill), sprinkler_servo=9)
    validate_mission(mission, min_spacing_m=SPACING * 0.999)


def test_a_plan_within_the_limit_is_left_as_it_is() -> None:
    spill = spill_of(Point(0, 0).buffer(300))
    plan = plan_asv_team(spill, [ROAZ_II], PARAMS, [(0.0, -800.0)])[0]
    assert "warnings" not in plan.metrics and "spacing_m" not in plan.metrics


def _home(spill: Spill):
    from groundstation.model import GeoPoint

    lon, lat = spill.frame.to_wgs84(0.0, -500.0)
    return GeoPoint(float(lat), float(lon), 0.0)


@pytest.mark.cpu_heavy
def test_shell_glider_eleven_records_keep_the_rules_on_every_leg() -> None:
    from groundstation.io.spill import read_spill

    spill = read_spill(shared_path("data", "slicks", "noaa-nesdis", "20160516_0013d.shp"))
    start = (float(spill.geometry.centroid.x), float(spill.geometry.bounds[1] - 500.0))
    plan = plan_asv_team(spill, [ROAZ_II], PARAMS, [start])[0]
    assert "spacing widened to" in plan.metrics["warnings"][0]
    assert_rules(spill, plan, plan.metrics["spacing_m"])


def test_the_repair_of_many_overlapping_records_equals_one_union() -> None:
    import warnings

    from shapely.geometry import Polygon

    from groundstation.io.spill_checks import validate_wgs84

    rng = np.random.default_rng(7)
    polygons = []
    for _ in range(120):
        c, r = rng.uniform([-9.0, 41.0], [-8.9, 41.1]), rng.uniform(0.001, 0.01)
        a = np.sort(rng.uniform(0, 2 * np.pi, 40))
        ring = np.c_[c[0] + r * np.cos(a), c[1] + r * np.sin(a)]
        ring[[1, 2]] = ring[[2, 1]]  # a bow-tie: invalid
        polygons.append(Polygon(ring))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        repaired = validate_wgs84(polygons, "test")
    assert "repaired" in str(caught[0].message)
    reference = shapely.union_all([shapely.make_valid(p) for p in polygons])
    assert repaired.is_valid
    assert abs(repaired.area - reference.area) <= 1e-9 * reference.area
    assert shapely.symmetric_difference(repaired, reference).area <= 1e-9 * reference.area
