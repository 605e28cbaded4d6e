"""The exact offset planner (pure): one loop per group of slicks at kappa, waypoints placed, plan assembled.

Loops that admit no placement at kappa are pushed out by the least that will do. Several loops
are flown in turn (:func:`flight_sequence`): every transit is at least the spacing long and keeps
the clearance, by construction (nearest waypoints from a scipy k-d tree: n log n, not n^2).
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
from groundstation.planning import progress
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
                    near_xy: tuple[float, float], stage: str = "ASV loop") -> np.ndarray | None:
    """Waypoints on one offset ring at ``offset_m`` from the oil, or None."""
    ring = densify_ring(ring_xy, min(1.0, RING_STEP_FRACTION * params.border_offset_m))
    return place_loop_waypoints(ring, oil, nearest_index(ring, near_xy), params.spacing_m,
                                0.5 * params.border_offset_m * LEG_CLEARANCE_MARGIN, offset_m, stage)


def _loop_waypoints(group: BaseGeometry, ring_xy: np.ndarray, oil: OilIndex, params: BorderParams,
                    turn_radius_m: float, near_xy: tuple[float, float],
                    stage: str = "ASV loop") -> tuple[np.ndarray, float]:
    """The loop round one group of slicks on its kappa ring, pushed outward only when no placement exists."""
    kappa = params.border_offset_m
    wps = _ring_waypoints(ring_xy, oil, kappa, params, near_xy, stage)
    if wps is not None:
        return wps, 0.0
    pushes_m = sorted({round(f * size, 3) for f in PUSH_OUT_FRACTIONS for size in (kappa, params.spacing_m)})
    for push_m in pushes_m:
        rings = offset_loops(group, kappa + push_m, turn_radius_m, params.clockwise, simplify_m=0.0)
        wps = (_ring_waypoints(rings[0], oil, kappa + push_m, params, near_xy, f"{stage} pushed {push_m:g} m")
               if len(rings) == 1 else None)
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
    groups = _order_groups(_groups(simple, params, turn_radius_m), start_enu)
    for k, (group, ring) in enumerate(groups):
        wps, extra = _loop_waypoints(group, ring, index, params, turn_radius_m, here,
                                     f"ASV loop {k + 1}/{len(groups)}" if len(groups) > 1 else "ASV loop")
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


# ----------------------------------------------------------------------------- several loops in flight order

#: Entry candidates per exit waypoint tried first (the nearest ones); all of them if none of these will do.
NEAREST_ENTRIES = 16
#: Then this many; all only while the exits x entries table stays under MAX_PAIRS entries (memory).
MORE_ENTRIES = 256
MAX_PAIRS = 4_000_000
#: Candidate transits whose clearance is checked in one index query, and at most per tier (cheapest first):
#: a long transit over a big slick costs much to check, and a loop pair with none clear among the
#: cheapest few thousand is left for a way round through other loops.
CLEARANCE_BATCH = 512
MAX_CHECKED = 2048


def flight_sequence(loops: Sequence[np.ndarray], oil: OilIndex, min_clearance_m: float,
                    spacing_m: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """All waypoints in flight order, and per waypoint whether the leg leaving it is sprayed.

    A single loop is returned as is (closed implicitly: its last leg returns to the first
    waypoint). With several loops the first is flown first, each one closed explicitly (its
    first waypoint repeated), and the others are visited depth first: next comes the nearest
    loop not yet flown that a transit reaches from the loop the ASV is on - the cheapest
    (carry-on distance round that loop, the shorter way, + transit length) leg at least
    ``spacing_m`` long keeping ``min_clearance_m`` from oil - entered at that transit's end.
    Where no such loop is left, the ASV goes back the way it came (along the transit it arrived
    by, after carrying on round the loop, the shorter way, to where it entered it) and looks
    again from there. Transits,
    carry-on passes and the way back are not sprayed.
    """
    if len(loops) == 1:
        return np.asarray(loops[0]), np.ones(len(loops[0]), dtype=bool)
    flight = _Flight([np.asarray(lp) for lp in loops], oil, min_clearance_m, spacing_m)
    return flight.fly()


class _Flight:
    """The depth-first visit of the loops (local working state of :func:`flight_sequence`)."""

    def __init__(self, loops: list[np.ndarray], oil: OilIndex, clear_m: float, spacing_m: float) -> None:
        self.loops, self.oil, self.clear_m, self.spacing_m = loops, oil, clear_m, spacing_m
        self.runs: list[np.ndarray] = []
        self.spray: list[np.ndarray] = []
        self.entry: dict[int, int] = {0: 0}
        #: per loop reached by a transit: (the loop it came from, the waypoint it left that loop at)
        self.came_from: dict[int, tuple[int, int]] = {}

    def fly(self) -> tuple[np.ndarray, np.ndarray]:
        self._circuit(0)
        path, here = [0], 0  # the loops from the first to the one the ASV is on; its waypoint index there
        while len(self.entry) < len(self.loops):
            progress.report("ASV transits", len(self.entry) - 1, len(self.loops) - 1)
            hop = self._next_hop(path[-1], here)
            if hop is not None:
                target, exit_i, entry_j = hop
                self._carry(path[-1], here, exit_i)
                self.came_from[target] = (path[-1], exit_i)
                self.entry[target] = entry_j
                self._circuit(target)
                path.append(target)
                here = entry_j
                continue
            if len(path) == 1:
                raise PlanningError(
                    f"no transit between some of the ASV's loops is at least {self.spacing_m:g} m long and keeps "
                    f"{self.clear_m:.1f} m from the oil; plan those slicks separately or raise --border-offset-m")
            loop = path.pop()
            self._carry(loop, here, self.entry[loop])
            parent, parent_i = self.came_from[loop]
            self._append(self.loops[parent][parent_i:parent_i + 1], sprayed=False)
            here = parent_i
        return np.vstack(self.runs), np.concatenate(self.spray)

    def _append(self, xy: np.ndarray, sprayed: bool) -> None:
        if len(xy):
            self.runs.append(xy)
            self.spray.append(np.full(len(xy), sprayed))

    def _circuit(self, k: int) -> None:
        """Loop k flown once round from its entry, closed (entry repeated), sprayed except the closing point."""
        loop = np.roll(self.loops[k], -self.entry[k], axis=0)
        self._append(loop, sprayed=True)
        self._append(loop[:1], sprayed=False)

    def _carry(self, k: int, start_i: int, end_i: int) -> None:
        """Round loop k (unsprayed) from waypoint ``start_i`` (where the ASV is) to ``end_i``, the shorter way."""
        loop = self.loops[k]
        n = len(loop)
        ahead = (start_i + 1 + np.arange((end_i - start_i) % n)) % n
        back = (start_i - 1 - np.arange((start_i - end_i) % n)) % n
        way = min((ahead, back), key=lambda idx: _run_m(loop, start_i, idx))
        self._append(loop[way], sprayed=False)

    def _next_hop(self, k: int, here: int) -> tuple[int, int, int] | None:
        """(loop, exit index on loop k, entry index on it) of the nearest unvisited loop reachable, or None."""
        from scipy.spatial import cKDTree

        current = np.roll(self.loops[k], -here, axis=0)
        todo = [m for m in range(len(self.loops)) if m not in self.entry]
        gaps = [float(cKDTree(self.loops[m]).query(current, k=1)[0].min()) for m in todo]
        for m in np.argsort(gaps, kind="stable"):
            found = transit(current, self.loops[todo[int(m)]], self.oil, self.clear_m, self.spacing_m)
            if found is not None:
                return todo[int(m)], (found[0] + here) % len(current), found[1]
        return None


def transit(current: np.ndarray, nxt: np.ndarray, oil: OilIndex, min_clearance_m: float,
            spacing_m: float) -> tuple[int, int] | None:
    """(exit index in ``current``, entry index in ``nxt``) of a cheap clear transit >= the spacing, or None.

    Candidates (each exit waypoint with its nearest entries) are checked shortest first, a batch at
    a time; of the first batch holding clear ones, the cheapest (carry-on from ``current[0]`` +
    transit) is taken.
    """
    from scipy.spatial import cKDTree

    tree = cKDTree(nxt)
    for k in _entry_tiers(len(current), len(nxt)):
        dist, entry = tree.query(current, k=k)
        dist, entry = np.asarray(dist).reshape(len(current), -1), np.asarray(entry).reshape(len(current), -1)
        carried = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(current, axis=0).T))])
        loop_m = carried[-1] + float(np.hypot(*(current[-1] - current[0])))
        carried = np.minimum(carried, loop_m - carried)  # carried on either way round
        exits = np.repeat(np.arange(len(current)), dist.shape[1])
        cost = (carried[:, None] + dist).ravel()
        usable = dist.ravel() >= spacing_m
        # shortest transits first (cheap to check, and most likely clear); the cheapest clear one of a batch wins
        order = np.flatnonzero(usable)[np.argsort(dist.ravel()[usable], kind="stable")]
        for batch in range(0, min(len(order), MAX_CHECKED), CLEARANCE_BATCH):
            pick = order[batch:batch + CLEARANCE_BATCH]
            i, j = exits[pick], entry.ravel()[pick]
            clear = ~oil.surely_near(current[i], nxt[j], min_clearance_m)
            if clear.any():
                clear[clear] = oil.legs_clear(current[i[clear]], nxt[j[clear]], min_clearance_m)
            if clear.any():
                best = int(np.flatnonzero(clear)[np.argmin(cost[pick][clear])])
                return int(i[best]), int(j[best])
    return None


def _run_m(loop: np.ndarray, start_i: int, idx: np.ndarray) -> float:
    """Length of the run from ``loop[start_i]`` through ``loop[idx]`` in turn."""
    pts = np.vstack([loop[start_i:start_i + 1], loop[idx]])
    return float(np.hypot(*np.diff(pts, axis=0).T).sum())


def _entry_tiers(n_exits: int, n_entries: int) -> list[int]:
    """How many nearest entries per exit to try, in turn."""
    tiers = {min(NEAREST_ENTRIES, n_entries), min(MORE_ENTRIES, n_entries)}
    if n_exits * n_entries <= MAX_PAIRS:
        tiers.add(n_entries)
    return sorted(tiers)


# ----------------------------------------------------------------------------- the plan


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
        sequence, spray = flight_sequence(loops, index, 0.5 * params.border_offset_m * LEG_CLEARANCE_MARGIN,
                                          params.spacing_m)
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
