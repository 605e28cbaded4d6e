"""Leg ordering (pure): band snake, cell tours (greedy + 2-opt, or exact Held-Karp), the cheaper kept.

In the boustrophedon, the unordered legs of :mod:`.swaths` become a flight order here.
"""

from __future__ import annotations

import math

import numpy as np

from groundstation.model import VehicleProfile
from groundstation.planning.coverage.cells import boustrophedon_cells, cell_variants, reversed_variant
from groundstation.planning.coverage.objectives import (Objective, mission_time_objective, route_length_objective,
                                                        tour_cost)


#: 2-opt over cells looks at most this many cells ahead.
CELL_WINDOW = 60
#: Up to this many cells the cell order is also solved exactly (Held-Karp).
EXACT_CELLS = 7


def _snake_order(band: np.ndarray, starts: np.ndarray, ends: np.ndarray,
                 launch_xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Band after band, alternating direction, from whichever of the four corners is nearest the launch point.

    ``band_legs`` gives the legs sorted left to right within each band; a backward
    band is flown right to left, its legs in reverse order.
    """
    best: tuple[float, np.ndarray, np.ndarray] | None = None
    for descending in (False, True):
        rank = band.max() - band if descending else band
        order = np.lexsort((np.arange(len(band)), rank))
        visit = np.unique(rank[order], return_inverse=True)[1]
        for first_forward in (True, False):
            forward = (visit % 2 == 0) == first_forward
            idx = order[within_band_reversal(visit, forward)]
            fwd = forward[within_band_reversal(visit, forward)][:, None]
            a_pts, b_pts = np.where(fwd, starts[idx], ends[idx]), np.where(fwd, ends[idx], starts[idx])
            cost = float(np.hypot(*(a_pts[0] - launch_xy)))
            if best is None or cost < best[0]:
                best = (cost, a_pts, b_pts)
    assert best is not None
    return best[1], best[2]


def within_band_reversal(band_sorted: np.ndarray, forward: np.ndarray) -> np.ndarray:
    """Index array reversing the legs of every backward band (legs are sorted left to right within a band)."""
    idx = np.arange(len(band_sorted))
    first = np.searchsorted(band_sorted, band_sorted, "left")
    last = np.searchsorted(band_sorted, band_sorted, "right") - 1
    return np.where(forward, idx, first + last - idx)


def _cell_order(band: np.ndarray, starts: np.ndarray, ends: np.ndarray, sweep_angle_deg: float,
                launch_xy: np.ndarray, launch_weight: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Cells snaked one after the other: greedy nearest entry from the launch, then 2-opt and side choice.

    With ``launch_weight`` (and at most :data:`EXACT_CELLS` cells) the order is the exact
    shortest tour instead, the launch transits counted with that weight (0: an open route).
    """
    direction = np.array([math.cos(math.radians(sweep_angle_deg)), math.sin(math.radians(sweep_angle_deg))])
    cell = boustrophedon_cells(band, starts @ direction, ends @ direction)
    variants = [cell_variants(starts[cell == c], ends[cell == c]) for c in range(cell.max() + 1)]
    if launch_weight is not None:
        order, choice = _exact_cells(variants, launch_xy, launch_weight)
        a = np.concatenate([variants[c][v][0] for c, v in zip(order, choice)])
        b = np.concatenate([variants[c][v][1] for c, v in zip(order, choice)])
        return a, b
    order, choice = _greedy_cells(variants, launch_xy)
    entry = np.array([variants[c][v][0][0] for c, v in zip(order, choice)])
    exit_ = np.array([variants[c][v][1][-1] for c, v in zip(order, choice)])
    perm, flipped = two_opt(entry, exit_, launch_xy, window=CELL_WINDOW)
    order = [order[k] for k in perm]
    choice = [reversed_variant(choice[k], len(variants[order[i]][0][0])) if f else choice[k]
              for i, (k, f) in enumerate(zip(perm, flipped))]
    choice = _best_sides(variants, order, choice, launch_xy)
    a = np.concatenate([variants[c][v][0] for c, v in zip(order, choice)])
    b = np.concatenate([variants[c][v][1] for c, v in zip(order, choice)])
    return a, b


def _exact_cells(variants: list[list[tuple[np.ndarray, np.ndarray]]], launch_xy: np.ndarray,
                 launch_weight: float) -> tuple[list[int], list[int]]:
    """Shortest tour through all cells (Held-Karp over cell subsets, each cell entered at any of its four corners).

    Cost: ``launch_weight`` x (launch -> first entry + last exit -> launch) + the transits
    between cells (the transits inside a cell are the same for its four snakes).
    Only for a few cells (:data:`EXACT_CELLS`): 2^n n 4 states.
    """
    n = len(variants)
    entry = np.array([[v[0][0] for v in vs] for vs in variants])       # (n, 4, 2)
    exit_ = np.array([[v[1][-1] for v in vs] for vs in variants])
    hop = np.hypot(*(exit_[:, :, None, None, :] - entry[None, None, :, :, :]).transpose(4, 0, 1, 2, 3))
    cost = np.full((1 << n, n, 4), np.inf)
    back = np.full((1 << n, n, 4, 2), -1, int)
    for c in range(n):
        cost[1 << c, c] = launch_weight * np.hypot(*(entry[c] - launch_xy).T)
    bit = 1 << np.arange(n)
    for mask in range(1, 1 << n):
        here = cost[mask]                                              # (n, 4)
        if not np.isfinite(here).any():
            continue
        flat = (here[:, :, None, None] + hop).reshape(4 * n, n, 4)     # from (c, v) to (c2, v2)
        k = np.argmin(flat, axis=0)                                    # (n, 4)
        new = np.take_along_axis(flat, k[None], axis=0)[0]
        for c2 in np.flatnonzero((mask & bit) == 0):
            m2 = mask | int(bit[c2])
            better = new[c2] < cost[m2, c2]
            cost[m2, c2][better] = new[c2][better]
            back[m2, c2][better] = np.column_stack(np.divmod(k[c2], 4))[better]
    full = (1 << n) - 1
    final = cost[full] + launch_weight * np.hypot(*(exit_ - launch_xy).transpose(2, 0, 1))
    c, v = np.unravel_index(int(np.argmin(final)), final.shape)
    order, choice, mask = [], [], full
    while c >= 0:
        order.append(int(c))
        choice.append(int(v))
        pc, pv = back[mask, c, v]
        mask &= ~(1 << int(c))
        c, v = pc, pv
    return order[::-1], choice[::-1]


def _greedy_cells(variants: list[list[tuple[np.ndarray, np.ndarray]]],
                  launch_xy: np.ndarray) -> tuple[list[int], list[int]]:
    """Nearest unvisited cell entry next (four entries per cell), from the launch point."""
    entries = np.array([[v[0][0] for v in vs] for vs in variants])  # (cells, 4, 2)
    free = np.ones(len(variants), bool)
    here, order, choice = launch_xy, [], []
    for _ in range(len(variants)):
        d = np.hypot(*(entries - here).transpose(2, 0, 1))
        d[~free] = np.inf
        c, v = np.unravel_index(int(np.argmin(d)), d.shape)
        order.append(int(c))
        choice.append(int(v))
        free[c] = False
        here = variants[c][v][1][-1]
    return order, choice


def _best_sides(variants: list[list[tuple[np.ndarray, np.ndarray]]], order: list[int], choice: list[int],
                launch_xy: np.ndarray) -> list[int]:
    """One pass choosing each cell's variant to shorten the transits to its neighbours."""
    choice = list(choice)
    for i, c in enumerate(order):
        prev = variants[order[i - 1]][choice[i - 1]][1][-1] if i else launch_xy
        nxt = variants[order[i + 1]][choice[i + 1]][0][0] if i + 1 < len(order) else launch_xy
        cost = [math.dist(prev, a[0]) + math.dist(b[-1], nxt) for a, b in variants[c]]
        choice[i] = int(np.argmin(cost))
    return choice


def two_opt(a_pts: np.ndarray, b_pts: np.ndarray, depot_xy: np.ndarray, window: int | None = None,
            max_passes: int = 30) -> tuple[list[int], list[bool]]:
    """2-opt over directed pieces on a tour depot -> pieces -> depot (Euclidean transits).

    Reversing pieces i+1..j also flips their direction, so only the two transits at
    the block's ends change: gain = |b_i a_i+1| + |b_j a_j+1| - |b_i b_j| - |a_i+1 a_j+1|.
    ``window`` limits j - i. Returns the new order (indices into the input) and
    whether each piece is now flown backwards.
    """
    a = np.vstack([depot_xy, a_pts, depot_xy])
    b = np.vstack([depot_xy, b_pts, depot_xy])
    perm = np.arange(-1, len(a_pts) + 1)
    flipped = np.zeros(len(a), bool)
    m = len(a_pts)
    for _ in range(max_passes):
        improved = False
        for i in range(m):
            j = np.arange(i + 1, m + 1 if window is None else min(m + 1, i + 1 + window))
            gain = (np.hypot(*(b[i] - a[i + 1])) + np.hypot(*(b[j] - a[j + 1]).T)
                    - np.hypot(*(b[i] - b[j]).T) - np.hypot(*(a[i + 1] - a[j + 1]).T))
            k = int(np.argmax(gain))
            if gain[k] > 1e-6:
                block = slice(i + 1, j[k] + 1)
                a[block], b[block] = b[block][::-1].copy(), a[block][::-1].copy()
                perm[block], flipped[block] = perm[block][::-1].copy(), ~flipped[block][::-1]
                improved = True
        if not improved:
            break
    return [int(p) for p in perm[1:-1]], [bool(f) for f in flipped[1:-1]]


def _orient_from_launch(a_pts: np.ndarray, b_pts: np.ndarray, launch_xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Fly the tour backwards when its last leg ends nearer the launch point than its first starts."""
    if np.hypot(*(b_pts[-1] - launch_xy)) < np.hypot(*(a_pts[0] - launch_xy)):
        return b_pts[::-1].copy(), a_pts[::-1].copy()
    return a_pts, b_pts


def order_legs(band: np.ndarray, starts: np.ndarray, ends: np.ndarray, sweep_angle_deg: float,
               launch_xy: np.ndarray, profile: VehicleProfile,
               objective: Objective = mission_time_objective) -> tuple[np.ndarray, np.ndarray, float]:
    """The cheaper of a band snake and a cell tour; returns (starts, ends, cost).

    The cell tour is only tried when some band holds several legs (concave slick,
    holes, several slicks): with one leg per band it is the snake.
    """
    candidates = [_snake_order(band, starts, ends, launch_xy)]
    if len(np.unique(band)) < len(band):
        a, b = _cell_order(band, starts, ends, sweep_angle_deg, launch_xy)
        candidates.append(_orient_from_launch(a, b, launch_xy))
        direction = np.array([math.cos(math.radians(sweep_angle_deg)), math.sin(math.radians(sweep_angle_deg))])
        if boustrophedon_cells(band, starts @ direction, ends @ direction).max() < EXACT_CELLS:
            weights = ((0.0,) if objective is route_length_objective else (1.0,) if objective is mission_time_objective
                       else (1.0, 0.0))  # launch transits counted (time-like objectives) or not (route length)
            for weight in weights:
                a, b = _cell_order(band, starts, ends, sweep_angle_deg, launch_xy, launch_weight=weight)
                candidates.append(_orient_from_launch(a, b, launch_xy))
    timed = [(tour_cost(a, b, launch_xy, profile, objective), a, b) for a, b in candidates]
    t, a, b = min(timed, key=lambda c: c[0])
    return a, b, t
