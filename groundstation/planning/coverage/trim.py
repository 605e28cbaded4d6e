"""Leg-end trimming of the coverage-target mode (pure): exact lost-oil areas, a dynamic programme over the ends.

:func:`trim_legs` shortens ordered legs at their ends as far as a covered fraction of the oil allows,
minimising the route; its steps: the ends and their depths, the oil each depth gives up, the chain
of ends in flight order, the programme at a price of lost oil, the price fitted to the budget.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import shapely
from shapely.geometry.base import BaseGeometry

from groundstation.planning.coverage.legs import SprayLegs
from groundstation.planning.coverage.swaths import sweep_rotation
from groundstation.planning.metrics import leg_lengths_m

#: Depth step of the leg-end trimming (coverage-target mode), as a fraction of the swath.
TRIM_STEP_FRACTION = 1.0 / 16.0
#: Deepest trim of one leg end, in swaths.
TRIM_MAX_SWATHS = 3.0
#: Shortest leg left by the trimming, as a fraction of the swath.
TRIM_MIN_LEG_FRACTION = 0.25
#: Bisection steps on the price of lost oil (metres of route per m2) of the trimming.
TRIM_BISECTIONS = 20
#: Safety margin of the trimming below the coverage target, as a fraction of the oil area.
TRIM_MARGIN = 1e-6
#: Sprayed turns: measure-and-trim rounds, and the share of a measured surplus handed back to the budget.
TURN_ITERATIONS = 3
TURN_SLACK_FRACTION = 0.9


def _area_left_of(pieces: np.ndarray, owner: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Exact area of ``pieces[owner[r]]`` left of the vertical line at each ``x[r, c]``.

    Green's theorem: area = -∮ y dx over the rings oriented (shells counter-clockwise,
    holes clockwise); the closing part of the clipped region lies on the line x = const
    where dx = 0, so the area left of the line is the sum over every edge clipped to it.
    """
    rings = shapely.get_rings(shapely.orient_polygons(shapely.get_parts(pieces)))
    part_of = shapely.get_parts(pieces, return_index=True)[1]
    ring_part = np.repeat(part_of, shapely.get_num_interior_rings(shapely.get_parts(pieces)) + 1)
    coords, ring_index = shapely.get_coordinates(rings, return_index=True)
    same = ring_index[:-1] == ring_index[1:]
    p, q = coords[:-1][same], coords[1:][same]
    piece_of_edge = ring_part[ring_index[:-1][same]]
    order = np.argsort(piece_of_edge, kind="stable")
    p, q = p[order], q[order]
    count = np.bincount(piece_of_edge, minlength=len(pieces))
    first = np.cumsum(count) - count
    n_edges = count[owner]                                          # edges of each row's piece
    row = np.repeat(np.arange(len(owner)), n_edges)
    edge = first[owner][row] + np.arange(n_edges.sum()) - np.repeat(np.cumsum(n_edges) - n_edges, n_edges)
    # edges wholly left of every x of their row add their full integral, wholly right nothing
    e_lo, e_hi = np.minimum(p[edge, 0], q[edge, 0]), np.maximum(p[edge, 0], q[edge, 0])
    left = e_hi <= x.min(axis=1)[row]
    cut = ~left & (e_lo < x.max(axis=1)[row])
    full = -(q[edge, 0] - p[edge, 0]) * (p[edge, 1] + q[edge, 1]) / 2.0
    out = np.repeat(np.bincount(row[left], weights=full[left], minlength=len(owner))[:, None], x.shape[1], axis=1)
    row, edge = row[cut], edge[cut]
    x1, y1, x2, y2 = p[edge, 0:1], p[edge, 1:2], q[edge, 0:1], q[edge, 1:2]
    t = x[row]
    xa, xb = np.minimum(x1, t), np.minimum(x2, t)
    dx = x2 - x1
    with np.errstate(divide="ignore", invalid="ignore"):
        slope = np.where(np.abs(dx) > 1e-12, (y2 - y1) / dx, 0.0)
    ya, yb = y1 + slope * (xa - x1), y1 + slope * (xb - x1)
    np.add.at(out, row, -(xb - xa) * (ya + yb) / 2.0)
    return out

@dataclass(frozen=True)
class _LegEnds:
    """The 2m ends of m ordered legs in the sweep frame, each at every trim depth.

    End 2i is the start of leg i (moving inwards along +u), end 2i+1 its end (along -u).
    """

    rot: np.ndarray
    sweep_angle_deg: float
    #: trim depths tried at every end (m): 0, step, 2 step, ...
    depth: np.ndarray
    #: leg of each end, its untrimmed sweep-frame x, its height y, and its x at each depth (2m, n_d)
    leg: np.ndarray
    x0: np.ndarray
    y: np.ndarray
    pos_x: np.ndarray
    #: untrimmed length of each leg (m)
    length: np.ndarray


@dataclass(frozen=True)
class _EndChain:
    """The chain of ends in flight order: 2i -> 2i+1 along leg i, 2i+1 -> 2i+2 a transit."""

    ends: _LegEnds
    #: oil given up at each end and depth (2m, n_d), m2, monotone in the depth
    loss: np.ndarray
    #: per leg and depth at its start, the deepest depth index its end may take (-1: none)
    reach: np.ndarray
    #: (m-1, n_d, n_d) transit lengths between the end of leg i and the start of leg i+1 at their depths
    transits: np.ndarray

    def lost(self, k: np.ndarray) -> float:
        """Oil (m2) given up by the depth indices ``k`` of every end."""
        return float(self.loss[np.arange(len(k)), k].sum())

    def legs(self, k: np.ndarray) -> SprayLegs:
        """The legs with every end moved to its depth index in ``k``, back in ENU."""
        e = self.ends
        m = len(k) // 2
        xy = np.column_stack([e.pos_x[np.arange(2 * m), k], e.y]).reshape(m, 2, 2)
        return SprayLegs(xy[:, 0] @ e.rot.T, xy[:, 1] @ e.rot.T, e.sweep_angle_deg)


def _leg_ends(legs: SprayLegs, step_m: float, max_depth_m: float) -> _LegEnds:
    """The ends of ``legs`` in the sweep frame, at depths 0, step, ... up to ``max_depth_m``."""
    m = len(legs)
    rot = sweep_rotation(legs.sweep_angle_deg)
    a, b = legs.starts @ rot, legs.ends @ rot               # sweep frame: legs along x at height y
    u = np.where(b[:, 0] >= a[:, 0], 1.0, -1.0)
    depth = step_m * np.arange(int(max_depth_m / step_m + 1e-9) + 1)
    leg = np.repeat(np.arange(m), 2)
    x0 = np.column_stack([a[:, 0], b[:, 0]]).ravel()
    sign = np.column_stack([u, -u]).ravel()
    pos_x = x0[:, None] + sign[:, None] * depth[None, :]            # (2m, n_d)
    return _LegEnds(rot, legs.sweep_angle_deg, depth, leg, x0, a[leg, 1], pos_x, np.abs(b[:, 0] - a[:, 0]))


def _band_pieces(geometry: BaseGeometry, ends: _LegEnds, swath_width_m: float) -> np.ndarray:
    """The oil inside each leg's band of width L, in the sweep frame (one geometry per leg)."""
    frame = shapely.transform(geometry, lambda xy: xy @ ends.rot)
    half = swath_width_m / 2.0
    band_y = ends.y[0::2]
    minx, _, maxx, _ = frame.bounds
    return shapely.intersection(frame, shapely.box(minx - 1.0, band_y - half, maxx + 1.0, band_y + half))


def _end_losses(pieces: np.ndarray, ends: _LegEnds, swath_width_m: float,
                turns: np.ndarray | None) -> np.ndarray:
    """Oil (m2) given up at each end and depth: the band's oil between the untrimmed and the trimmed end.

    At an end joined by a sprayed turn (``turns``) the disk of radius L/2 around the trimmed end
    is sprayed by the turn, so its oil is not lost.
    """
    x0, pos_x, leg, y = ends.x0, ends.pos_x, ends.leg, ends.y
    loss = np.abs(_area_left_of(pieces, leg, np.maximum(x0[:, None], pos_x))
                  - _area_left_of(pieces, leg, np.minimum(x0[:, None], pos_x)))
    m = len(x0) // 2
    if turns is not None and m > 1:
        half = swath_width_m / 2.0
        joint = np.zeros(2 * m, bool)
        joint[1:-1:2] = joint[2::2] = np.asarray(turns, bool)
        for end in np.flatnonzero(joint):                           # the disk at the joint keeps its oil
            given_up = shapely.intersection(pieces[leg[end]], shapely.box(
                np.minimum(x0[end], pos_x[end]), y[end] - half, np.maximum(x0[end], pos_x[end]), y[end] + half))
            disks = shapely.buffer(shapely.points(pos_x[end], np.full(len(ends.depth), y[end])), half, quad_segs=8)
            loss[end] = np.maximum(loss[end] - shapely.area(shapely.intersection(given_up, disks)), 0.0)
    return np.maximum.accumulate(loss, axis=1)                      # monotone against round-off


def _covered_m2(pieces: np.ndarray, ends: _LegEnds) -> float:
    """Oil (m2) inside the untrimmed legs' flat-ended strips."""
    m = len(pieces)
    starts_x, ends_x = ends.x0[0::2, None], ends.x0[1::2, None]
    return float(np.abs(_area_left_of(pieces, np.arange(m), ends_x)
                        - _area_left_of(pieces, np.arange(m), starts_x)).sum())


def _end_chain(ends: _LegEnds, loss: np.ndarray, swath_width_m: float) -> _EndChain:
    """The chain of ends: how deep each leg's two ends may go together, and every transit's length."""
    depth, pos_x, y = ends.depth, ends.pos_x, ends.y
    room = np.maximum(ends.length - TRIM_MIN_LEG_FRACTION * swath_width_m, 0.0)  # both ends of a leg together
    # along leg i its length shrinks by both depths, which may not exceed its room;
    # a transit 2i+1 -> 2i+2 is straight, at any depths
    reach = np.searchsorted(depth, room[:, None] - depth[None, :] + 1e-9, "right") - 1   # (m, n_d)
    transits = np.hypot(pos_x[1:-1:2][:, :, None] - pos_x[2::2][:, None, :],
                        (y[2::2] - y[1:-1:2])[:, None, None])              # (m-1, n_d, n_d)
    return _EndChain(ends, loss, reach, transits)


def _solve_depths(chain: _EndChain, mu: float) -> np.ndarray:
    """Depth index of every end minimising route + mu x lost oil (dynamic programme over the chain)."""
    depth, loss, reach, transits = chain.ends.depth, chain.loss, chain.reach, chain.transits
    n_ends, n_d = loss.shape
    index = np.arange(n_d)
    value = mu * loss[0]
    back = np.zeros((n_ends - 1, n_d), int)
    for j in range(n_ends - 1):
        if j % 2 == 0:                                              # along leg j // 2: prefix minimum
            shifted = value - depth
            best = np.minimum.accumulate(shifted)
            arg = np.maximum.accumulate(np.where(shifted == best, index, 0))
            r = reach[j // 2]
            ok = r >= 0
            back[j] = np.where(ok, arg[np.maximum(r, 0)], 0)
            value = np.where(ok, best[np.maximum(r, 0)] - depth, np.inf)
        else:
            total = value[:, None] + transits[j // 2]
            back[j] = np.argmin(total, axis=0)
            value = total[back[j], index]
        value = value + mu * loss[j + 1]
    k = np.empty(n_ends, int)
    k[-1] = int(np.argmin(value))
    for j in range(n_ends - 2, -1, -1):
        k[j] = back[j, k[j + 1]]
    return k


def _fit_budget(chain: _EndChain, budget_m2: float) -> np.ndarray | None:
    """Depths at the smallest price whose loss fits ``budget_m2`` (None when none does)."""
    lo_mu, hi_mu = 0.0, 1.0
    k_at = _solve_depths(chain, hi_mu)
    while chain.lost(k_at) > budget_m2 and hi_mu < 1e9:
        hi_mu *= 4.0
        k_at = _solve_depths(chain, hi_mu)
    if chain.lost(k_at) > budget_m2:
        return None
    for _ in range(TRIM_BISECTIONS):
        mid = 0.5 * (lo_mu + hi_mu)
        k = _solve_depths(chain, mid)
        if chain.lost(k) <= budget_m2:
            hi_mu, k_at = mid, k
        else:
            lo_mu = mid
    return k_at


def _fit_measured(chain: _EndChain, legs: SprayLegs, budget_m2: float, coverage_target: float, oil_m2: float,
                  measure: Callable[[SprayLegs], float]) -> tuple[SprayLegs, float]:
    """The shortest route measured at or above the target, the measured surplus handed back each round."""
    best: tuple[float, SprayLegs, float] | None = None
    slack = 0.0
    for _ in range(TURN_ITERATIONS):
        k_at = _fit_budget(chain, budget_m2 + slack)
        if k_at is None:
            break
        trimmed = chain.legs(k_at)
        fraction = measure(trimmed)
        route = float(leg_lengths_m(trimmed.path_xy()).sum())
        if fraction >= coverage_target and (best is None or route < best[0]):
            best = (route, trimmed, fraction)
        slack += TURN_SLACK_FRACTION * (fraction - coverage_target) * oil_m2
    return (legs, measure(legs)) if best is None else (best[1], best[2])


def trim_legs(geometry: BaseGeometry, legs: SprayLegs, swath_width_m: float, coverage_target: float,
              step_m: float | None = None, max_depth_m: float | None = None,
              turns: np.ndarray | None = None,
              measure: Callable[[SprayLegs], float] | None = None) -> tuple[SprayLegs, float]:
    """Shorten ordered legs at their ends, as far as ``coverage_target`` (a fraction of the oil area) allows.

    Returns the trimmed legs (same order) and the fraction of the oil their strips cover.
    The legs must be parallel, one band of width L each (:func:`band_legs`); the covered
    area is exact (the area of the oil inside each flat-ended strip, Green's theorem on the
    oil clipped to the band). Legs that already cover less than the target are returned as given.

    Every leg end may move inwards by multiples of ``step_m`` (default L/16) up to
    ``max_depth_m`` (default :data:`TRIM_MAX_SWATHS` L), keeping each leg at least
    L/4 long. The oil lost by a trim is the oil inside the part of the strip given up
    (strips of different bands, or of different legs of one band, are disjoint, so
    losses add up). The route (first leg start to last leg end, transits included) is a
    chain over the leg ends in flight order, so route + price x lost oil is minimised
    exactly by a dynamic programme over the depths; the price is bisected to the
    smallest one whose loss fits the budget (covered area - target x oil area): the
    largest route saving per lost m2 first, as far as the target allows.

    ``turns`` (one flag per transit) marks transits the sprayer stays on along (see
    :func:`with_turns`): the UAV turns over those leg ends with the sprayer on, so the disk
    of radius L/2 there is sprayed and the oil it holds is not lost by the trim (the
    transit's own strip is left out: a lower bound). ``measure`` (trimmed legs -> covered
    fraction, exact) then checks each result: the measured surplus over the target is handed
    back to the budget, :data:`TURN_ITERATIONS` rounds, and the shortest route measured at or
    above the target is returned with its measured fraction.
    """
    if len(legs) == 0:
        return legs, 0.0
    step = swath_width_m * TRIM_STEP_FRACTION if step_m is None else float(step_m)
    deepest = swath_width_m * TRIM_MAX_SWATHS if max_depth_m is None else float(max_depth_m)
    ends = _leg_ends(legs, step, deepest)
    pieces = _band_pieces(geometry, ends, swath_width_m)
    loss = _end_losses(pieces, ends, swath_width_m, turns)
    covered = _covered_m2(pieces, ends)
    oil_m2 = float(geometry.area)
    budget_m2 = covered - coverage_target * oil_m2 - TRIM_MARGIN * oil_m2
    if budget_m2 <= 0.0:
        return legs, covered / oil_m2
    chain = _end_chain(ends, loss, swath_width_m)
    if measure is not None:
        return _fit_measured(chain, legs, budget_m2, coverage_target, oil_m2, measure)
    k_at = _fit_budget(chain, budget_m2)
    return (legs, covered / oil_m2) if k_at is None else (chain.legs(k_at), (covered - chain.lost(k_at)) / oil_m2)
