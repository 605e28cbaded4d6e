"""Waypoints on one offset ring (pure): a greedy chord walk, repaired, pushed off the ring where it must be.

:func:`place_loop_waypoints` is the entry point; the leg rules are those of :mod:`.walk`.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import shapely

from groundstation.planning import progress
from groundstation.planning.border.oil import OilIndex, outward_normals
from groundstation.planning.border.walk import Blocked, RingWalk, Route, Unclosed, chord_candidates, leg_ok, legs_ok


def _next_index(walk: RingWalk, route: Route, check: bool) -> int | None:
    """The next waypoint's ring index (-1: no clear leg from here; None: loop end reached)."""
    cur_i = route.idx[-1]
    cur_xy = route.xy(walk, cur_i)
    cand = chord_candidates(walk, cur_xy, cur_i)
    if cand is None:
        return None
    if not check or legs_ok(walk, cur_i, cand[:1], cur_xy, walk.ring[cand[:1]])[0]:
        return int(cand[0])
    rest = cand[1::_check_stride(walk)]
    ok = np.flatnonzero(legs_ok(walk, cur_i, rest, cur_xy, walk.ring[rest]))
    return int(rest[ok[0]]) if len(ok) else -1


#: At most about this many candidate ends (or slides) of a leg are checked per window of ring points:
#: all of them at the usual spacing (30 m on a 1 m ring: 45 per window), every k-th at a wide one, so
#: a step of the walk costs the same whatever the spacing.
CHECKS_PER_WINDOW = 48


def _check_stride(walk: RingWalk) -> int:
    """Ring points between the candidates checked: 1 up to CHECKS_PER_WINDOW per window."""
    return max(1, -(-walk.window // CHECKS_PER_WINDOW))


def _repair(walk: RingWalk, route: Route) -> int | None:
    """Slide the current waypoint forward until a clear leg leaves it; the next index, None (end) or -1."""
    if len(route.idx) < 2:
        return -1
    prev_i = route.idx[-2]
    prev_xy = route.xy(walk, prev_i)
    shifts = np.arange(route.idx[-1] + 1, min(len(walk.ring) - 1, route.idx[-1] + 2 * walk.window),
                       _check_stride(walk))
    shifts = shifts[np.hypot(*(walk.ring[shifts] - prev_xy).T) >= walk.spacing_m]
    shifts = shifts[legs_ok(walk, prev_i, shifts, prev_xy, walk.ring[shifts])]
    quick = _first_clear_shift(walk, shifts)
    if quick is not None:
        route.truncate(len(route.idx) - 1)
        route.idx.append(quick[0])
        return quick[1]
    for shifted in shifts:
        trial = Route(route.idx[:-1] + [int(shifted)], {i: p for i, p in route.moved.items() if i != route.idx[-1]})
        nxt = _next_index(walk, trial, check=True)
        if nxt is None or nxt >= 0:
            route.truncate(len(route.idx) - 1)
            route.idx.append(int(shifted))
            return nxt
    return -1


def _first_clear_shift(walk: RingWalk, shifts: np.ndarray) -> tuple[int, int | None] | None:
    """The first shift whose first chord candidate is clear (or that reaches the loop end), in one query."""
    firsts = [chord_candidates(walk, walk.ring[k], int(k)) for k in shifts]
    ends = [i for i, f in enumerate(firsts) if f is None]
    pairs = [(i, int(f[0])) for i, f in enumerate(firsts) if f is not None and len(f)]
    starts = np.array([shifts[i] for i, _ in pairs], dtype=int)
    ends_i = np.array([j for _, j in pairs], dtype=int)
    clear = legs_ok(walk, starts, ends_i, walk.ring[starts], walk.ring[ends_i]) if pairs else np.zeros(0, bool)
    options = sorted([(i, None) for i in ends] + [(i, j) for (i, j), ok in zip(pairs, clear) if ok],
                     key=lambda o: o[0])
    return (int(shifts[options[0][0]]), options[0][1]) if options else None


#: Where no leg on the ring is clear, the next waypoint may move out by these fractions of the ring offset.
PUSH_FRACTIONS = tuple(np.round(np.arange(0.1, 1.55, 0.1), 2))


def _push_next(walk: RingWalk, route: Route) -> bool:
    """Place the next waypoint off the ring, moved out along the ring normal as little as will do.

    It must be reachable by a clear leg from the current waypoint (or, failing that, from the
    one before, dropping the current) and leave a clear leg on to the ring. Needle tips need
    it: no 30 m chord on a kappa ring clears them by kappa / 2.
    """
    last = len(walk.ring) - 1
    for keep in (len(route.idx), len(route.idx) - 1):
        if keep < 1:
            break
        cur_i = route.idx[keep - 1]
        cur_xy = route.xy(walk, cur_i)
        ahead = np.arange(cur_i + 1, min(last, cur_i + 2 * walk.window), _candidate_stride(walk))
        for fraction in PUSH_FRACTIONS:
            moved = walk.ring[ahead] + fraction * walk.ring_offset_m * walk.normals[ahead]
            long_enough = np.hypot(*(moved - cur_xy).T) >= walk.spacing_m
            js, qs = ahead[long_enough], moved[long_enough]
            reach = legs_ok(walk, cur_i, js, cur_xy, qs) if len(js) else np.zeros(0, dtype=bool)
            for j, q in zip(js[reach], qs[reach]):
                if _way_on(walk, int(j), q):
                    route.truncate(keep)
                    route.idx.append(int(j))
                    route.moved[int(j)] = q
                    return True
    return False


def _candidate_stride(walk: RingWalk) -> int:
    """Ring points between the candidates tried when moving a waypoint out: about 24 per window."""
    return max(1, walk.window // 24)


def _way_on(walk: RingWalk, j: int, q_xy: np.ndarray) -> bool:
    """From a moved waypoint at ring index j: a clear leg on to the ring, or the loop's end."""
    cand = chord_candidates(walk, q_xy, j)
    if cand is None:
        return True
    cand = cand[::_candidate_stride(walk)]
    return bool(legs_ok(walk, j, cand, q_xy, walk.ring[cand]).any())


def _close_loop(walk: RingWalk, route: Route) -> bool:
    """Finish the loop back to its start: keep the last waypoint if its closing leg is fine, else drop it."""
    end = len(walk.ring) - 1
    for keep in (len(route.idx), len(route.idx) - 1):
        trial = Route(route.idx[:keep] + [end], dict(route.moved))
        if keep >= 3 and leg_ok(walk, trial, route.idx[keep - 1], end):
            route.truncate(keep)
            return True
    return False


#: The walk reports its progress (ring points behind it) every this many steps.
PROGRESS_EVERY = 64
#: New legs of a walk are verified against the oil in batches of this many.
VERIFY_BATCH = 24


def _first_blocked(walk: RingWalk, route: Route, verified: int) -> int | None:
    """Position in the route of the first leg after ``verified`` that fails the leg rules, or None."""
    idx = np.asarray(route.idx[verified:])
    if len(idx) < 2:
        return None
    pts = route.points(walk, verified)
    clear = legs_ok(walk, idx[:-1], idx[1:], pts[:-1], pts[1:])
    return None if clear.all() else verified + int(np.argmin(clear))


def _walk_loop(walk: RingWalk) -> Route:
    """Greedy chord walk from ring index 0: each waypoint the first ring point >= spacing on.

    One pass: it walks ahead without looking at the oil, verifies the new legs in batches
    (one index query each), and when a leg fails it backs up to that leg's start and walks
    the next stretch leg by leg, each leg checked as it is chosen. Where no clear leg leaves
    a waypoint it first slides that waypoint forward along the ring (e.g. onto the apex of a
    bend), then moves the next one off the ring (:func:`_push_next`). Raises ``Blocked``
    where even that fails.
    """
    route, verified, careful_until, step = Route([0], {}), 0, -1, 0
    while True:
        step += 1
        if step % PROGRESS_EVERY == 0:
            progress.report(walk.stage, route.idx[-1], len(walk.ring) - 1)
        cur = route.idx[-1]
        nxt = _next_index(walk, route, cur <= careful_until)
        if nxt == -1:
            nxt = _repair(walk, route)
        if nxt == -1:
            if not _push_next(walk, route):
                raise Blocked(cur)
            verified = min(verified, len(route.idx) - 2)
            careful_until = route.idx[-1] + 2 * walk.window
            continue
        if nxt is not None:
            route.idx.append(nxt)
            if len(route.idx) - 1 - verified < VERIFY_BATCH:
                continue
        bad = _first_blocked(walk, route, verified)
        if bad is None and nxt is None:
            if not _close_loop(walk, route):
                raise Unclosed(route)
            return route
        if bad is None:
            verified = len(route.idx) - 1
            continue
        route.truncate(bad + 1)
        verified = bad
        careful_until = route.idx[-1] + 2 * walk.window


def _best_walk(walk: RingWalk) -> Route:
    """Walk at the spacing, then once more with the closing leg's excess spread over all legs.

    When the loop does not close (the leftover arc is shorter than the spacing and dropping
    the last waypoint leaves too long a leg), walk again with the loop's length shared
    evenly among as many legs, or one fewer.
    """
    try:
        route = _walk_loop(walk)
    except Unclosed as unclosed:
        return _even_walk(walk, unclosed.route)
    pts = route.points(walk)
    closing_m = float(np.hypot(*(pts[0] - pts[-1])))
    if closing_m > 1.25 * walk.spacing_m:
        even = dataclasses.replace(walk, spacing_m=walk.spacing_m + (closing_m - walk.spacing_m) / len(pts))
        try:
            return _walk_loop(even)
        except Blocked:
            pass
    return route


def _even_walk(walk: RingWalk, failed: Route) -> Route:
    """Walks at the failed walk's loop length shared evenly over its leg count, then one leg fewer."""
    pts = failed.points(walk)
    loop_m = float(np.hypot(*np.diff(np.vstack([pts, pts[:1]]), axis=0).T).sum())
    for legs in (len(pts), len(pts) - 1):
        spacing_m = 0.999 * loop_m / max(legs, 1)
        if legs < 3 or spacing_m < walk.spacing_m:
            continue
        try:
            return _walk_loop(dataclasses.replace(walk, spacing_m=spacing_m))
        except Blocked:
            continue
    raise Blocked(failed.idx[-1])


def place_loop_waypoints(ring_xy: np.ndarray, oil: OilIndex, start_index: int, spacing_m: float,
                         min_clearance_m: float, ring_offset_m: float, stage: str = "ASV loop") -> np.ndarray | None:
    """Waypoints on a closed ring starting at ``start_index``: legs >= spacing and >= min clearance.

    ``ring_offset_m`` is the ring's distance from the oil. A greedy chord walk
    (:func:`_walk_loop`), retried from slightly shifted starts when the first leg is blocked.
    Returns the (n, 2) waypoints in ring order, or None when no such placement exists on
    this ring (the caller then pushes the whole loop further out).
    """
    step = float(np.median(np.hypot(*np.diff(ring_xy, axis=0).T))) if len(ring_xy) > 1 else 1.0
    window = max(8, int(math.ceil(1.5 * spacing_m / max(step, 1e-6))))
    if np.hypot(*(ring_xy - ring_xy[start_index]).T).max() < spacing_m:
        return None
    clockwise = not shapely.is_ccw(shapely.linearrings(ring_xy))
    for shift in _start_shifts(window):
        ring = np.roll(ring_xy, -(start_index + shift), axis=0)
        normals = outward_normals(ring, bool(clockwise))
        walk = RingWalk(np.vstack([ring, ring[:1]]), np.vstack([normals, normals[:1]]), spacing_m,
                        min_clearance_m, oil, window, ring_offset_m, stage)
        try:
            return _best_walk(walk).points(walk)
        except Blocked:
            continue
    return None


def _start_shifts(window: int) -> list[int]:
    """Start offsets in ring points to try when the nearest start admits no clear first leg: 0, +d, -d, ..."""
    step = max(1, window // 8)
    return [0] + [sign * k * step for k in range(1, 6) for sign in (1, -1)]
