"""Several ASVs sharing the border (pure): whole loops, or loops cut into arcs of equal length, one per ASV."""

from __future__ import annotations

import time
from collections.abc import Sequence

import numpy as np

from groundstation.errors import InputError
from groundstation.model import BorderParams, BorderPlan, Spill, VehicleProfile
from groundstation.planning.border.oil import OilIndex
from groundstation.planning.border.offset import nearest_index, offset_loops_indexed, offset_plan
from groundstation.planning.border.plan import plan_border, within_item_limit


def split_arcs(loop_xy: np.ndarray, n_arcs: int) -> list[np.ndarray]:
    """A closed loop of waypoints cut into ``n_arcs`` open arcs of about equal length.

    Consecutive arcs share their boundary waypoint, so together they fly every leg once.

    >>> sq = np.array([[0.0, 0.0], [0.0, 30.0], [30.0, 30.0], [30.0, 0.0]])
    >>> [a.tolist() for a in split_arcs(sq, 2)]
    [[[0.0, 0.0], [0.0, 30.0], [30.0, 30.0]], [[30.0, 30.0], [30.0, 0.0], [0.0, 0.0]]]
    """
    closed = np.vstack([loop_xy, loop_xy[:1]])
    arc_m = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(closed, axis=0).T))])
    cuts = np.searchsorted(arc_m, arc_m[-1] * np.arange(1, n_arcs) / n_arcs)
    bounds = np.unique(np.concatenate([[0], np.clip(cuts, 1, len(closed) - 2), [len(closed) - 1]]))
    return [closed[a:b + 1] for a, b in zip(bounds[:-1], bounds[1:])]


def _assign(starts_xy: np.ndarray, pieces: Sequence[np.ndarray]) -> list[list[int]]:
    """Pieces per ASV: each ASV the nearest free piece start (Hungarian), the rest by least load."""
    from scipy.optimize import linear_sum_assignment

    cost = np.hypot(*(starts_xy[:, None, :] - np.asarray([p[0] for p in pieces])[None, :, :]).T).T
    rows, cols = linear_sum_assignment(cost)
    owned: list[list[int]] = [[] for _ in starts_xy]
    for r, c in zip(rows, cols):
        owned[r].append(int(c))
    load = [sum(_length_m(pieces[c]) for c in own) for own in owned]
    for c in sorted(set(range(len(pieces))) - set(cols.tolist()), key=lambda k: -_length_m(pieces[k])):
        r = int(np.argmin(load))
        owned[r].append(c)
        load[r] += _length_m(pieces[c])
    return owned


def _length_m(xy: np.ndarray) -> float:
    return float(np.hypot(*np.diff(xy, axis=0).T).sum())


def plan_asv_team(spill: Spill, asvs: Sequence[VehicleProfile], params: BorderParams,
                  starts_enu: Sequence[tuple[float, float]]) -> tuple[BorderPlan, ...]:
    """Plans for several ASVs sharing the border: one per ASV, in the order given.

    Offset method: with at least as many loops as ASVs each ASV gets whole loops (nearest
    first, then by least load), each entered at its waypoint nearest the ASV; with fewer
    loops, loops are cut into open arcs of equal length (longest loops get the most ASVs)
    and each ASV gets the arc that starts nearest it. The potential-field methods have no
    split: every ASV runs its own loop from its start. Each plan fits the autopilot's item limit
    (:func:`~groundstation.planning.border.plan.within_item_limit`: planned at a wider spacing when it
    would not, with a sentence in ``metrics["warnings"]``).
    """
    if len(asvs) != len(starts_enu) or not asvs:
        raise InputError(f"{len(asvs)} ASVs but {len(starts_enu)} start positions; give one start per ASV")
    if params.method != "offset" or len(asvs) == 1:
        return tuple(within_item_limit(lambda p: (plan_border(spill, a, p, s),), params)[0]
                     for a, s in zip(asvs, starts_enu))
    return within_item_limit(lambda p: _offset_team(spill, asvs, p, starts_enu), params)


def _offset_team(spill: Spill, asvs: Sequence[VehicleProfile], params: BorderParams,
                 starts_enu: Sequence[tuple[float, float]]) -> tuple[BorderPlan, ...]:
    """The offset method's loops shared between several ASVs (whole loops, or arcs)."""
    t0 = time.perf_counter()
    radius_m = max(a.turn_radius_m for a in asvs)
    loops, pushed_m, index = offset_loops_indexed(spill.geometry, params, radius_m, starts_enu[0])
    starts = np.asarray(starts_enu, float)
    if len(loops) >= len(asvs):
        return _whole_loops(spill, asvs, params, loops, index, starts, pushed_m, t0)
    arcs = [arc for loop, n in zip(loops, _arcs_per_loop(loops, len(asvs))) for arc in split_arcs(loop, n)]
    owned = _assign(starts, arcs)
    return tuple(offset_plan(spill, a, params, [arcs[own[0]]], index, pushed_m, t0, closed=False)
                 for a, own in zip(asvs, owned))


def _arcs_per_loop(loops: Sequence[np.ndarray], n_asvs: int) -> list[int]:
    """How many ASVs share each loop: one each, the rest to the loop with the longest share."""
    lengths = np.asarray([_length_m(np.vstack([lp, lp[:1]])) for lp in loops])
    counts = np.ones(len(loops), dtype=int)
    for _ in range(n_asvs - len(loops)):
        counts[int(np.argmax(lengths / counts))] += 1
    return counts.tolist()


def _whole_loops(spill: Spill, asvs: Sequence[VehicleProfile], params: BorderParams,
                 loops: Sequence[np.ndarray], index: OilIndex,
                 starts: np.ndarray, pushed_m: float, t0: float) -> tuple[BorderPlan, ...]:
    """Each ASV its share of whole loops, each loop rotated to start nearest the ASV."""
    owned = _assign(starts, loops)
    plans = []
    for asv, own, start in zip(asvs, owned, starts):
        mine = [np.roll(loops[k], -nearest_index(loops[k], tuple(start)), axis=0) for k in own]
        plans.append(offset_plan(spill, asv, params, mine, index, pushed_m, t0))
    return tuple(plans)
