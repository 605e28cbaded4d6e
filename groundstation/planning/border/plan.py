"""One ASV's border plan (pure): the method of ``BorderParams`` picked, offset or potential field; the fit
to the autopilot's mission size.

:func:`within_item_limit` plans a loop whose mission would exceed
:data:`~groundstation.planning.missions.MAX_MISSION_ITEMS` again at a wider spacing, saying so in
``metrics["warnings"]`` (``plan_asv_team`` applies it).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import shapely

from groundstation.errors import InputError, PlanningError
from groundstation.model import BorderParams, BorderPlan, Spill, VehicleProfile
from groundstation.planning.border.offset import check_border_params, plan_offset
from groundstation.planning.border.potential_fields import plan_field
from groundstation.planning.missions import MAX_MISSION_ITEMS

#: Items kept spare under the autopilot's limit besides those :func:`mission_items` counts.
ITEM_MARGIN = 10
#: Wider spacings tried in turn before giving up (each from the last one's overshoot).
MAX_WIDENINGS = 4


def plan_border(spill: Spill, asv: VehicleProfile, params: BorderParams,
                start_enu: tuple[float, float]) -> BorderPlan:
    """One ASV's loop around the spill with ``params.method`` (I, II, III or offset), at ``params.spacing_m``.

    Not fitted to the item limit: :func:`~groundstation.planning.border.asv_team.plan_asv_team` does that.
    """
    check_border_params(params)
    if params.method == "offset":
        return plan_offset(spill, asv, params, start_enu)
    if params.method in ("I", "II", "III"):
        if shapely.intersects(spill.geometry, shapely.Point(start_enu)):
            raise InputError(f"the ASV start E{start_enu[0]:.0f} N{start_enu[1]:.0f} m is inside the slick; "
                             "give a start position (--asv-start) in clean water")
        return plan_field(spill, asv, params, start_enu)
    raise InputError(f"unknown ASV method {params.method!r}; use I, II, III or offset")


def mission_items(plan: BorderPlan, params: BorderParams) -> int:
    """At most how many items ``planning.missions.asv_mission`` writes for ``plan``.

    One NAV_WAYPOINT per waypoint plus the first again (closing the loop); with a sprinkler servo a
    DO_SET_SERVO after each of those at most (only where the aim's PWM changes); pump on and off.
    """
    per_waypoint = 2 if params.sprinkler_servo is not None else 1
    return per_waypoint * (len(plan.waypoints) + 1) + 2


def within_item_limit(plan_at: Callable[[BorderParams], tuple[BorderPlan, ...]],
                      params: BorderParams, max_items: int = MAX_MISSION_ITEMS) -> tuple[BorderPlan, ...]:
    """``plan_at(params)``, or planned again at a wider spacing until every plan's mission fits ``max_items``.

    The spacing grows by the overshoot (whole metres, 2 % over); the plans then carry a warning
    sentence in ``metrics["warnings"]``. Spacing and clearance rules hold as at any spacing.
    """
    plans = first = plan_at(params)
    budget = max_items - ITEM_MARGIN
    spacing_m = params.spacing_m
    for _ in range(MAX_WIDENINGS):
        items = max(mission_items(p, params) for p in plans)
        if items <= budget:
            break
        spacing_m = float(math.ceil(spacing_m * items / budget * 1.02))
        plans = plan_at(dataclasses.replace(params, spacing_m=spacing_m))
    items = max(mission_items(p, params) for p in plans)
    if items > budget:
        worst = max(first, key=lambda p: mission_items(p, params))
        raise PlanningError(f"{worst.vehicle_id}: the {worst.path.length / 1000:.1f} km of loops need {items} mission "
                            f"items even at {spacing_m:g} m spacing, more than the autopilot's {max_items}; share the "
                            "border between several ASVs or plan the slicks separately")
    if spacing_m == params.spacing_m:
        return plans
    return tuple(_warned(p, was, params, spacing_m, max_items) for p, was in zip(plans, first))


def _warned(plan: BorderPlan, was: BorderPlan, params: BorderParams, spacing_m: float, max_items: int) -> BorderPlan:
    """``plan`` with the sentence saying its spacing was widened in ``metrics["warnings"]``."""
    count = was.metrics.get("loops_count", 1)
    what = "loop needs" if count == 1 else f"path round {count} loops needs"
    warning = (f"{plan.vehicle_id}: the {was.path.length / 1000:.1f} km {what} {mission_items(was, params)} mission "
               f"items at {params.spacing_m:g} m; spacing widened to {spacing_m:g} m so it fits the autopilot's "
               f"{max_items} items")
    return dataclasses.replace(plan, metrics={**plan.metrics, "warnings": [*plan.metrics.get("warnings", []), warning],
                                              "spacing_m": spacing_m})
