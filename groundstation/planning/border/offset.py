"""The exact offset planner (pure): one loop per group of slicks at kappa, waypoints placed, plan assembled.

Loops that admit no placement at kappa are pushed out by the least that will do.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence

import numpy as np
import shapely
from shapely.geometry import LineString, Polygon
from shapely.geometry.base import BaseGeometry

from groundstation.errors import GeometryError, PlanningError
from groundstation.model import BorderParams, BorderPlan, Spill, VehicleProfile
from groundstation.planning.border.aim import aim_angles_deg, border_waypoints
from groundstation.planning.border.oil import (SIMPLIFY_FRACTION, OilIndex, densify_ring, offset_loops, offset_region,
                                               oil_outline, region_rings)
from groundstation.planning.border.placement import place_loop_waypoints
from groundstation.planning.metrics import border_metrics


#: The offset ring is sampled this densely (fraction of kappa, at most 1 m) to place waypoints.
RING_STEP_FRACTION = 0.1
#: Legs must keep this factor times 0.5 kappa from oil (a small margin over the acceptance rule).
LEG_CLEARANCE_MARGIN = 1.02
#: When no placement at kappa exists (slicks too small for the spacing), the whole loop is pushed
#: out by these fractions of kappa and of the spacing, smallest push first.
PUSH_OUT_FRACTIONS = (0.05, 0.1, 0.2, 0.3, 0.5, 0.75, 1.0, 1.5, 2.0)


def nearest_index(ring_xy: np.ndarray, xy: tuple[float, float]) -> int:
    """Index of the ring point nearest ``xy``."""
    return int(np.argmin(np.hypot(ring_xy[:, 0] - xy[0], ring_xy[:, 1] - xy[1])))


def _ring_waypoints(ring_xy: np.ndarray, oil: OilIndex, offset_m: float, params: BorderParams,
                    near_xy: tuple[float, float]) -> np.ndarray | None:
    """Waypoints on one offset ring at ``offset_m`` from the oil, or None."""
    ring = densify_ring(ring_xy, min(1.0, RING_STEP_FRACTION * params.border_offset_m))
    return place_loop_waypoints(ring, oil, nearest_index(ring, near_xy), params.spacing_m,
                                0.5 * params.border_offset_m * LEG_CLEARANCE_MARGIN, offset_m)


def _loop_waypoints(group: BaseGeometry, ring_xy: np.ndarray, oil: OilIndex, params: BorderParams,
                    turn_radius_m: float, near_xy: tuple[float, float]) -> tuple[np.ndarray, float]:
    """The loop round one group of slicks on its kappa ring, pushed outward only when no placement exists."""
    kappa = params.border_offset_m
    wps = _ring_waypoints(ring_xy, oil, kappa, params, near_xy)
    if wps is not None:
        return wps, 0.0
    pushes_m = sorted({round(f * size, 3) for f in PUSH_OUT_FRACTIONS for size in (kappa, params.spacing_m)})
    for push_m in pushes_m:
        rings = offset_loops(group, kappa + push_m, turn_radius_m, params.clockwise, simplify_m=0.0)
        wps = _ring_waypoints(rings[0], oil, kappa + push_m, params, near_xy) if len(rings) == 1 else None
        if wps is not None:
            return wps, push_m
    raise PlanningError(f"no ASV loop with waypoints >= {params.spacing_m:g} m apart keeps "
                        f"{0.5 * kappa:g} m from this slick even {pushes_m[-1]:g} m further out; "
                        "lower --asv-spacing-m or raise --border-offset-m")


def _groups(simple: BaseGeometry, params: BorderParams,
            turn_radius_m: float) -> list[tuple[BaseGeometry, np.ndarray]]:
    """The (simplified) slicks grouped by offset loop: (the group's slicks, its kappa ring) per loop."""
    region = offset_region(simple, params.border_offset_m, turn_radius_m, simplify_m=0.0)
    rings = region_rings(region, params.clockwise)
    parts = np.asarray(shapely.get_parts(simple))
    reps = shapely.point_on_surface(parts)
    return [(shapely.union_all(parts[shapely.contains(Polygon(r), reps)]), r) for r in rings]


def _order_groups(groups: list[tuple[BaseGeometry, np.ndarray]],
                  start_xy: tuple[float, float]) -> list[tuple[BaseGeometry, np.ndarray]]:
    """Visit order: nearest group to the start first, then nearest to the previous one."""
    todo = list(groups)
    order: list[tuple[BaseGeometry, np.ndarray]] = []
    here = shapely.Point(start_xy)
    while todo:
        k = int(np.argmin([g.distance(here) for g, _ in todo]))
        order.append(todo.pop(k))
        here = order[-1][0].centroid
    return order


def offset_waypoints(oil: BaseGeometry, params: BorderParams, turn_radius_m: float,
                     start_enu: tuple[float, float]) -> tuple[list[np.ndarray], float]:
    """The offset plan's loops (one (n, 2) array per separate group of slicks) and the largest push-out in m."""
    loops, pushed, _ = offset_loops_indexed(oil, params, turn_radius_m, start_enu)
    return loops, pushed


def offset_loops_indexed(oil: BaseGeometry, params: BorderParams, turn_radius_m: float,
                         start_enu: tuple[float, float]) -> tuple[list[np.ndarray], float, OilIndex]:
    """``offset_waypoints`` plus the index of the simplified outline it used."""
    check_border_params(params)
    tolerance_m = SIMPLIFY_FRACTION * params.border_offset_m
    simple = oil_outline(oil).simplify(tolerance_m, preserve_topology=True)
    index = OilIndex.build(simple, tolerance_m)
    loops: list[np.ndarray] = []
    pushed = 0.0
    here = start_enu
    for group, ring in _order_groups(_groups(simple, params, turn_radius_m), start_enu):
        wps, extra = _loop_waypoints(group, ring, index, params, turn_radius_m, here)
        loops.append(wps)
        pushed = max(pushed, extra)
        here = (float(wps[0, 0]), float(wps[0, 1]))
    return loops, pushed, index


def check_border_params(params: BorderParams) -> None:
    """An error saying what to change when the border offset or the waypoint spacing is not > 0."""
    if not (params.border_offset_m > 0 and math.isfinite(params.border_offset_m)):
        raise GeometryError(f"border offset {params.border_offset_m} m must be > 0; give --border-offset-m > 0")
    if not (params.spacing_m > 0 and math.isfinite(params.spacing_m)):
        raise GeometryError(f"waypoint spacing {params.spacing_m} m must be > 0; give --asv-spacing-m > 0")


def _loops_metrics(oil: BaseGeometry, loops: Sequence[np.ndarray], kappa: float) -> dict:
    """border_metrics of the loop (single loop) or of every loop with the worst / summed figures."""
    per_loop = [border_metrics(oil_part, loop, kappa, closed=True) for oil_part, loop in
                zip(_oil_per_loop(oil, loops), loops)]
    if len(per_loop) == 1:
        return per_loop[0]
    merged = {
        "clearance_min_m": min(m["clearance_min_m"] for m in per_loop),
        "clearance_mean_m": float(np.mean([m["clearance_mean_m"] for m in per_loop])),
        "clearance_max_m": max(m["clearance_max_m"] for m in per_loop),
        "leg_clearance_min_m": [d for m in per_loop for d in m["leg_clearance_min_m"]],
        "waypoint_offset_error_mean_m": float(np.average(
            [m["waypoint_offset_error_mean_m"] for m in per_loop], weights=[len(lp) for lp in loops])),
        "waypoint_offset_error_max_m": max(m["waypoint_offset_error_max_m"] for m in per_loop),
        "encloses_oil": all(m["encloses_oil"] for m in per_loop),
        "crosses_oil": any(m["crosses_oil"] for m in per_loop),
        "spacing_min_m": min(m["spacing_min_m"] for m in per_loop),
        "length_m": float(sum(m["length_m"] for m in per_loop)),
    }
    merged["loops"] = per_loop
    return merged


def _oil_per_loop(oil: BaseGeometry, loops: Sequence[np.ndarray]) -> list[BaseGeometry]:
    """The oil each loop is meant to enclose (the parts whose representative point it contains)."""
    parts = np.asarray(shapely.get_parts(oil))
    reps = shapely.point_on_surface(parts)
    out = []
    for loop in loops:
        inside = shapely.contains(Polygon(loop) if len(loop) >= 3 else Polygon(), reps)
        out.append(shapely.union_all(parts[inside]) if inside.any() else oil)
    return out


def flight_sequence(loops: Sequence[np.ndarray], oil: OilIndex,
                    min_clearance_m: float) -> tuple[np.ndarray, np.ndarray]:
    """All waypoints in flight order, and per waypoint whether the leg leaving it is sprayed.

    A single loop is returned as is (closed implicitly: its last leg returns to the first
    waypoint). With several loops each one is closed explicitly (its first waypoint repeated)
    before the transit; when the straight transit would pass closer than ``min_clearance_m``
    to oil, the ASV first carries on round the loop it has just finished to the waypoint
    nearest the next loop, and the next loop is entered at its waypoint nearest that one.
    Transit legs (and that second pass) are not sprayed.
    """
    if len(loops) == 1:
        return np.asarray(loops[0]), np.ones(len(loops[0]), dtype=bool)
    runs: list[np.ndarray] = []
    spray: list[np.ndarray] = []
    current = np.asarray(loops[0])
    for nxt in loops[1:]:
        nxt = np.asarray(nxt)
        runs.append(np.vstack([current, current[:1]]))
        spray.append(np.r_[np.ones(len(current), dtype=bool), False])
        if not oil.legs_clear(current[0], nxt[:1], min_clearance_m)[0]:
            gap = np.hypot(*(current[:, None, :] - nxt[None, :, :]).T).T.min(axis=1)
            exit_i = int(np.argmin(gap))
            runs.append(current[1:exit_i + 1])
            spray.append(np.zeros(exit_i, dtype=bool))
            nxt = np.roll(nxt, -int(np.argmin(np.hypot(*(nxt - current[exit_i]).T))), axis=0)
        current = nxt
    runs.append(np.vstack([current, current[:1]]))
    spray.append(np.r_[np.ones(len(current), dtype=bool), False])
    return np.vstack(runs), np.concatenate(spray)


def plan_offset(spill: Spill, asv: VehicleProfile, params: BorderParams,
                start_enu: tuple[float, float]) -> BorderPlan:
    """One ASV's offset loop(s) round the spill, from ``start_enu``."""
    t0 = time.perf_counter()
    loops, pushed_m, index = offset_loops_indexed(spill.geometry, params, asv.turn_radius_m, start_enu)
    return offset_plan(spill, asv, params, loops, index, pushed_m, t0)


def offset_plan(spill: Spill, asv: VehicleProfile, params: BorderParams, loops: Sequence[np.ndarray],
                index: OilIndex, pushed_m: float, t0: float, closed: bool = True) -> BorderPlan:
    """Assemble the BorderPlan of offset loops (or, ``closed`` False, of one open arc)."""
    if closed:
        sequence, spray = flight_sequence(loops, index, 0.5 * params.border_offset_m)
    else:
        sequence = np.asarray(loops[0])
        spray = np.r_[np.ones(len(sequence) - 1, dtype=bool), False]
    wps = border_waypoints(sequence, aim_angles_deg(sequence, index, closed=closed and len(loops) == 1), spray)
    note = f"{len(loops)} loop(s), {len(wps)} waypoints" if closed else f"arc of {len(wps)} waypoints"
    if pushed_m > 0:
        note += f"; loop pushed {pushed_m:.1f} m beyond kappa where the slick is too small for the spacing"
    if closed:
        metrics = _loops_metrics(spill.geometry, loops, params.border_offset_m)
        metrics["loops_count"] = len(loops)
    else:
        metrics = border_metrics(spill.geometry, sequence, params.border_offset_m, closed=False)
    path_xy = np.vstack([sequence, sequence[:1]]) if closed and len(loops) == 1 else sequence
    return BorderPlan(asv.vehicle_id, "offset", wps, LineString(path_xy), completed=True,
                      compute_time_s=time.perf_counter() - t0, note=note, metrics=metrics)
