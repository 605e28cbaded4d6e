"""The waypoint-placement problem on one closed ring (pure): its state and the rules every leg must keep.

A leg must be at least the spacing long, keep the clearance from the oil and cut no oil off the loop.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from shapely.geometry import Polygon

from groundstation.planning.border.oil import OilIndex


@dataclass(frozen=True)
class RingWalk:
    """The placement problem on one closed ring: points and outward normals (M+1, 2), last = first."""

    ring: np.ndarray
    normals: np.ndarray
    spacing_m: float
    min_clearance_m: float
    oil: OilIndex
    window: int
    #: every ring point is at least this far from the oil (the ring's offset), metres
    ring_offset_m: float
    #: what progress reports call this walk (e.g. "ASV loop 3/12")
    stage: str = "ASV loop"


@dataclass
class Route:
    """A walk in progress (local working state): waypoints as ring indices, a few moved off the ring."""

    idx: list[int]
    moved: dict[int, np.ndarray]

    def xy(self, walk: RingWalk, ring_i: int) -> np.ndarray:
        return self.moved.get(ring_i, walk.ring[ring_i])

    def points(self, walk: RingWalk, first: int = 0) -> np.ndarray:
        """The waypoints from the ``first``-th on, (n, 2)."""
        idx = self.idx[first:]
        pts = walk.ring[idx]
        for k, i in enumerate(idx):
            if i in self.moved:
                pts[k] = self.moved[i]
        return pts

    def truncate(self, n: int) -> None:
        """Keep the first ``n`` waypoints."""
        for i in self.idx[n:]:
            self.moved.pop(i, None)
        del self.idx[n:]


class Blocked(Exception):
    """No clear leg leaves ring point ``index`` (internal control flow of the placement)."""

    def __init__(self, index: int) -> None:
        super().__init__(index)
        self.index = index


class Unclosed(Blocked):
    """The walk went round but its closing leg is too short, or too long to keep clear."""

    def __init__(self, route: Route) -> None:
        super().__init__(route.idx[-1])
        self.route = route


def chord_candidates(walk: RingWalk, cur_xy: np.ndarray, cur_i: int) -> np.ndarray | None:
    """Ring indices after ``cur_i`` at >= spacing from ``cur_xy`` (a window after the first); None at the loop's end."""
    ring, window = walk.ring, walk.window
    last = len(ring) - 1
    lo = cur_i + 1
    while lo < last:
        hi = min(last, lo + window)
        d = ring[lo:min(last, hi + window)] - cur_xy  # the window and the span after its first far point
        far = np.hypot(d[:, 0], d[:, 1]) >= walk.spacing_m
        if far[:hi - lo].any():
            first = int(far[:hi - lo].argmax())
            end = min(last, lo + first + window)
            return np.arange(lo + first, end)[far[first:end - lo]]
        lo = hi
    return None


def legs_ok(walk: RingWalk, start_i: np.ndarray, end_i: np.ndarray, start_xy: np.ndarray,
            end_xy: np.ndarray) -> np.ndarray:
    """Per leg (ring indices start < end, actual end points): clear of the oil and cutting no oil off.

    A chord may keep its distance from the oil yet pass on the far side of a tip, leaving
    that oil outside the loop; so the area between the leg and the ring arc it replaces
    must hold no oil. That area is tested only when the arc strays >= 0.9 ring offset from
    the leg (a thinner sliver cannot hold oil: every ring point is a ring offset from it).
    """
    end_i = np.atleast_1d(np.asarray(end_i, int))
    start_i = np.broadcast_to(np.asarray(start_i, int), end_i.shape)
    end_xy = np.asarray(end_xy, float).reshape(-1, 2)
    start_xy = np.broadcast_to(np.asarray(start_xy, float).reshape(-1, 2), end_xy.shape)
    ok = walk.oil.legs_clear(start_xy, end_xy, walk.min_clearance_m)
    for k in _straying(walk, start_i, end_i, start_xy, end_xy, ok):
        arc = np.vstack([start_xy[k], walk.ring[start_i[k] + 1:end_i[k]], end_xy[k]])
        ok[k] = not walk.oil.shape.intersects(Polygon(arc))
    return ok


def _straying(walk: RingWalk, start_i: np.ndarray, end_i: np.ndarray, start_xy: np.ndarray, end_xy: np.ndarray,
              ok: np.ndarray) -> np.ndarray:
    """The legs among ``ok`` whose replaced ring arc strays >= 0.9 ring offset from them (all at once).

    Leg k replaces the ring points start_i[k] + 1 ... end_i[k] - 1; the distance of each from the
    leg's line times the leg's length is |chord x (point - start)| (the leg's own ends give 0).
    """
    legs = np.flatnonzero(ok & (end_i - start_i >= 2))
    if not len(legs):
        return legs
    count = end_i[legs] - start_i[legs] - 1
    first = np.cumsum(count) - count
    which = np.repeat(np.arange(len(legs)), count)
    points = walk.ring[np.repeat(start_i[legs] + 1, count) + np.arange(int(count.sum())) - np.repeat(first, count)]
    chord = end_xy[legs] - start_xy[legs]
    origin = start_xy[legs]
    stray = np.abs(chord[which, 0] * (points[:, 1] - origin[which, 1])
                   - chord[which, 1] * (points[:, 0] - origin[which, 0]))
    limit = 0.9 * walk.ring_offset_m * np.maximum(np.hypot(chord[:, 0], chord[:, 1]), 1e-9)
    return legs[np.maximum.reduceat(stray, first) >= limit]


def leg_ok(walk: RingWalk, route: Route, start_i: int, end_i: int) -> bool:
    """The leg between two of the route's ring indices is long enough, clear, and cuts no oil off."""
    a, b = route.xy(walk, start_i), route.xy(walk, end_i)
    return bool(np.hypot(*(b - a)) >= walk.spacing_m and legs_ok(walk, start_i, end_i, a, b)[0])
