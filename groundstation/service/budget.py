"""The work budget of a plan, checked before the planner starts (pure: numbers in, an error out).

The planner's cost grows with the legs it lays (the slick's extent over the swath), the vertices each
leg is clipped against, the sorties the product needs and the ASV's waypoints (the offset outline over
the spacing). Inside the API's bounds these can still reach hours and gigabytes (a 0.01 m swath took
39 s and 1.1 GB on the thesis blob, 0.0001 m ran out of memory), so each is estimated here from the
spill's outline, and a request above a budget is refused with the estimate and what to change.

Measured on this project's machine (2 cores, busy): the 2.7 km2 scenario slick with a 0.5 m swath
is 4,500 legs on 4,001 vertices, 1,185 sorties, planned in 12 s: the budgets sit just above it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import shapely
from shapely.geometry.base import BaseGeometry

from groundstation.errors import PlanningError

#: The narrowest swath planned (metres): below it the legs are thinner than any nozzle's pattern.
MIN_SWATH_M = 0.5
MAX_LEGS = 6_000
#: Legs x outline vertices: each leg is clipped against the outline.
MAX_CLIP_WORK = 30_000_000
MAX_SORTIES = 2_000
MAX_ASV_WAYPOINTS = 5_000


@dataclass(frozen=True)
class WorkEstimate:
    """Rough upper estimates of what a plan will hold (the planner lays fewer on a compact slick)."""

    legs: int
    vertices: int
    sorties: int
    asv_waypoints: int


def estimate_work(oil_enu: BaseGeometry, swath_m: float, product_kg: float, payloads_kg: Sequence[float],
                  border_offset_m: float, asv_spacing_m: float, n_asvs: int) -> WorkEstimate:
    """Legs: each part's longest extent over the swath (the worst sweep angle); sorties: the product
    over the UAVs' payloads; ASV waypoints: the offset outline's length over the spacing, per boat."""
    parts = getattr(oil_enu, "geoms", [oil_enu])
    legs = sum(math.ceil(_longest_extent_m(p) / swath_m) for p in parts)
    payload = sum(p for p in payloads_kg if math.isfinite(p) and p > 0)
    sorties = math.ceil(product_kg / payload) if payload > 0 else 1
    perimeter = oil_enu.length + 2.0 * math.pi * border_offset_m * len(parts)
    waypoints = math.ceil(perimeter / asv_spacing_m) if n_asvs else 0
    return WorkEstimate(legs, int(shapely.get_num_coordinates(oil_enu)), sorties, waypoints)


def _longest_extent_m(part: BaseGeometry) -> float:
    minx, miny, maxx, maxy = part.bounds
    return max(math.hypot(maxx - minx, maxy - miny), 1.0)


def check_swath(swath_m: float) -> None:
    """:class:`PlanningError` for a swath (given, or from height and nozzle angle) below :data:`MIN_SWATH_M`."""
    if not (math.isfinite(swath_m) and swath_m >= MIN_SWATH_M):
        raise PlanningError(f"the swath is {swath_m:.3g} m, narrower than the {MIN_SWATH_M} m planned; give "
                            "swath_width_m >= 0.5, or a spray height and nozzle angle that make one "
                            "(swath = sqrt(2) * height * tan(angle))")


def check_work(work: WorkEstimate) -> None:
    """:class:`PlanningError` naming the first budget the estimate is over and what to change."""
    if work.legs > MAX_LEGS:
        raise PlanningError(f"this plan would lay about {work.legs:,} spray legs, more than the {MAX_LEGS:,} "
                            "planned at once; widen the swath (or raise the spray height)")
    if work.legs * work.vertices > MAX_CLIP_WORK:
        raise PlanningError(f"this plan would clip about {work.legs:,} legs against a {work.vertices:,}-vertex "
                            f"outline, over the planner's budget of {MAX_CLIP_WORK:,}; simplify the outline "
                            "or widen the swath")
    if work.sorties > MAX_SORTIES:
        raise PlanningError(f"this plan needs about {work.sorties:,} UAV sorties for its product, more than "
                            f"{MAX_SORTIES:,}; lower application_rate_kg_per_ha or split the slick")
    if work.asv_waypoints > MAX_ASV_WAYPOINTS:
        raise PlanningError(f"the ASV loop would hold about {work.asv_waypoints:,} waypoints, more than "
                            f"{MAX_ASV_WAYPOINTS:,}; raise asv_spacing_m")
