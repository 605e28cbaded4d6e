"""Plan quality measures shared by the report, the tests and the benchmarks (pure).

Everything is in local ENU metres. Three families:

* :func:`coverage_metrics` - a UAV spray plan against the oil: coverage, overspray,
  double-sprayed area, path and spray lengths, turns, estimated mission time.
* :func:`mission_time_s` - the time model behind it (trapezoidal speed per leg,
  slowing at each corner according to its turn angle).
* :func:`border_metrics` - an ASV loop against the oil: clearance along every leg,
  offset error at the waypoints, enclosure, crossing, spacing, length.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import shapely
from shapely.geometry import LineString, MultiPolygon, Polygon
from shapely.geometry.base import BaseGeometry

from groundstation.errors import InputError
from groundstation.model import VehicleProfile

#: A heading change larger than this counts as a turn.
TURN_THRESHOLD_DEG = 10.0
#: Snap-rounding grid (m) of the overlay operations. GEOS 3.14's floating overlay can return a
#: whole long thin strip as the intersection of two merely adjacent ones; snap rounding is robust.
OVERLAY_GRID_M = 1e-6
#: Border clearance is sampled at least this densely along every leg (mean / max).
CLEARANCE_SAMPLE_M = 1.0


def leg_vectors(path_xy: np.ndarray) -> np.ndarray:
    """(N-1, 2) displacement of each leg of an (N, 2) path."""
    return np.diff(np.asarray(path_xy, dtype=float).reshape(-1, 2), axis=0)


def leg_lengths_m(path_xy: np.ndarray) -> np.ndarray:
    """(N-1,) length in metres of each leg of an (N, 2) path."""
    return np.hypot(*leg_vectors(path_xy).T) if len(path_xy) > 1 else np.zeros(0)


def turn_angles_deg(path_xy: np.ndarray) -> np.ndarray:
    """Heading change in degrees [0, 180] at each interior vertex, zero-length legs skipped.

    Returns one angle per corner between consecutive non-degenerate legs.

    >>> turn_angles_deg(np.array([[0, 0], [1, 0], [1, 1], [1, 1], [0, 1]])).round(1).tolist()
    [90.0, 90.0]
    """
    vec = leg_vectors(path_xy)
    vec = vec[np.hypot(*vec.T) > 1e-9] if len(vec) else vec
    if len(vec) < 2:
        return np.zeros(0)
    a, b = vec[:-1], vec[1:]
    cross = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    dot = np.einsum("ij,ij->i", a, b)
    return np.degrees(np.abs(np.arctan2(cross, dot)))


def _corner_speed_factors(path_xy: np.ndarray) -> np.ndarray:
    """Per vertex of a path without zero-length legs, the fraction of cruise speed allowed: cos(turn), 0 at the ends."""
    factors = np.zeros(len(path_xy))
    factors[1:-1] = np.clip(np.cos(np.radians(turn_angles_deg(path_xy))), 0.0, 1.0)
    return factors


def _feasible_vertex_speeds(limit_mps: np.ndarray, lengths_m: np.ndarray, accel_mps2: float) -> np.ndarray:
    """Vertex speeds honouring each vertex's limit and |dv^2| <= 2 a d on every leg (forward + backward pass).

    The recurrence w[i+1] = min(c[i+1], w[i] + 2 a d_i) on w = v^2 is a min-plus scan,
    solved as 2 a D[i] + cummin(c[j] - 2 a D[j]) with D the cumulative distance.
    """
    dist = np.concatenate([[0.0], np.cumsum(lengths_m)]) * 2.0 * accel_mps2
    w = limit_mps ** 2
    w = np.minimum(w, dist + np.minimum.accumulate(w - dist))
    back = dist[-1] - dist
    w = np.minimum(w, back + np.minimum.accumulate((w - back)[::-1])[::-1])  # suffix minimum, aligned with back
    return np.sqrt(np.maximum(w, 0.0))


def _leg_times_s(lengths_m: np.ndarray, v0: np.ndarray, v1: np.ndarray, vmax: float, accel: float) -> np.ndarray:
    """Trapezoidal (or triangular) time of legs entered at v0, left at v1, cruising at most vmax."""
    peak = np.minimum(vmax, np.sqrt(np.maximum((2 * accel * lengths_m + v0 ** 2 + v1 ** 2) / 2.0, 0.0)))
    ramp_m = (2 * peak ** 2 - v0 ** 2 - v1 ** 2) / (2 * accel)
    cruise_m = np.maximum(lengths_m - ramp_m, 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        cruise_s = np.where(peak > 1e-12, cruise_m / peak, 0.0)
    return (2 * peak - v0 - v1) / accel + cruise_s


def rest_to_rest_time_s(distance_m: np.ndarray | float, speed_mps: float, accel_mps2: float) -> np.ndarray:
    """Time to fly straight ``distance_m`` from rest to rest (trapezoidal, triangular when short).

    An upper bound of any path's :func:`mission_time_s` when summed over its legs
    (stopping at every corner can only add time).

    >>> rest_to_rest_time_s(np.array([2.0, 100.0]), 5.0, 1.0).round(3).tolist()
    [2.828, 25.0]
    """
    d = np.maximum(np.asarray(distance_m, dtype=float), 0.0)
    zero = np.zeros_like(d)
    return _leg_times_s(d, zero, zero, speed_mps, accel_mps2)


def leg_times_s(path_xy: np.ndarray, speed_mps: float, accel_mps2: float,
                stops: np.ndarray | None = None) -> np.ndarray:
    """(N-1,) time in seconds of every leg of an (N, 2) path under the :func:`mission_time_s` model.

    Their sum is the path's flight time. Degenerate legs (at most 1e-9 m: repeated points) are
    no corners: the vehicle passes them at cruise speed, length / speed (zero when they have no
    length), so no leg is faster than cruising. ``stops`` (N,) bool marks vertices where the
    vehicle must come to rest (e.g. between flights).
    """
    path = np.asarray(path_xy, dtype=float).reshape(-1, 2)
    if speed_mps <= 0 or accel_mps2 <= 0:
        raise InputError(f"speed {speed_mps} m/s and acceleration {accel_mps2} m/s2 must be > 0; "
                         "fix the vehicle profile")
    all_lengths = leg_lengths_m(path)
    moving = all_lengths > 1e-9
    times = np.where(moving, 0.0, all_lengths / speed_mps)
    if not moving.any():
        return times
    kept = np.concatenate([[True], moving])
    pts = path[kept]
    lengths = leg_lengths_m(pts)
    limit = speed_mps * _corner_speed_factors(pts)
    if stops is not None:
        # a stop on a dropped duplicate vertex stays with the vertex kept at that place
        keep_index = np.cumsum(kept) - 1
        limit[keep_index[np.asarray(stops, bool)]] = 0.0
    speeds = _feasible_vertex_speeds(limit, lengths, accel_mps2)
    times[moving] = _leg_times_s(lengths, speeds[:-1], speeds[1:], speed_mps, accel_mps2)
    return times


def mission_time_s(path_xy: np.ndarray, speed_mps: float, accel_mps2: float,
                   climb_m: float = 0.0, climb_rate_mps: float = 0.0) -> float:
    """Estimated flight time of a polyline path in seconds.

    Model: the vehicle starts and ends at rest, cruises at ``speed_mps``,
    accelerates and brakes at ``accel_mps2`` (trapezoidal speed on each leg,
    triangular on short ones). Through a corner turning by angle a it may keep
    at most ``speed_mps * cos(a)`` (the speed component along the new leg),
    so it stops for turns >= 90 deg. Speeds at the corners are made reachable
    by a forward/backward pass. ``climb_m`` of vertical travel (e.g. take-off
    climbs plus descents) at ``climb_rate_mps`` is added when both are > 0.

    >>> round(mission_time_s(np.array([[0.0, 0.0], [100.0, 0.0]]), 5.0, 1.0), 2)  # 5 s ramps + 15 s cruise
    25.0
    """
    vertical_s = climb_m / climb_rate_mps if climb_m > 0 and climb_rate_mps > 0 else 0.0
    return float(leg_times_s(path_xy, speed_mps, accel_mps2).sum() + vertical_s)


def double_sprayed_m2(strips: Sequence[Polygon], sprayed: BaseGeometry | None = None) -> float:
    """Area in m2 sprayed again: sum of strip areas minus the area of their union.

    A point under k strips counts k - 1 times (every extra pass wastes product there).
    """
    total_m2 = float(shapely.area(np.asarray(list(strips), dtype=object)).sum()) if len(strips) else 0.0
    union_m2 = float((sprayed_union(strips) if sprayed is None else sprayed).area)
    return max(0.0, total_m2 - union_m2) if total_m2 - union_m2 > 1e-9 * max(total_m2, 1.0) else 0.0


def sprayed_union(strips: Sequence[Polygon]) -> BaseGeometry:
    """Union of the sprayed strips (snap-rounded, see :data:`OVERLAY_GRID_M`)."""
    if not len(strips):
        return Polygon()
    return shapely.union_all(np.asarray(list(strips), dtype=object), grid_size=OVERLAY_GRID_M)


def covered_area_m2(oil: BaseGeometry, sprayed: BaseGeometry) -> float:
    """Area of oil under the spray: floating-point overlay, checked, snap-rounded when the check fails.

    The float intersection is ten times faster on large outlines; it is trusted only when
    area(oil ∩ sprayed) + area(oil − sprayed) gives back area(oil) (see :data:`OVERLAY_GRID_M`).
    """
    inside = float(shapely.intersection(oil, sprayed).area)
    outside = float(shapely.difference(oil, sprayed).area)
    if abs(inside + outside - oil.area) <= 1e-9 * max(oil.area, 1.0):
        return inside
    return float(shapely.intersection(oil, sprayed, grid_size=OVERLAY_GRID_M).area)


def coverage_metrics(oil: BaseGeometry, strips: Sequence[Polygon], path_xy: np.ndarray,
                     spray_on: Sequence[bool], profile: VehicleProfile, climb_m: float = 0.0,
                     sprayed: BaseGeometry | None = None) -> dict[str, Any]:
    """Quality of a UAV spray plan against the oil polygon(s).

    ``strips`` are the sprayed footprints (e.g. one rectangle of width L per spray
    leg), ``path_xy`` the (N, 2) flown path and ``spray_on`` the sprayer state on each
    of its N-1 legs. Coverage = area(oil within strips) / area(oil); overspray =
    area(strips outside oil) / area(strips). Mission time uses the profile's cruise
    speed and acceleration (:func:`mission_time_s`). ``sprayed`` may pass the strips' union
    when the caller already has it.
    """
    path = np.asarray(path_xy, dtype=float).reshape(-1, 2)
    lengths = leg_lengths_m(path)
    spray = np.asarray(spray_on, dtype=bool).reshape(-1)
    if len(spray) != len(lengths):
        raise InputError(f"spray_on has {len(spray)} entries for {len(lengths)} legs; give one per leg")
    sprayed = sprayed_union(strips) if sprayed is None else sprayed
    oil_m2 = float(oil.area)
    sprayed_m2 = float(sprayed.area)
    covered_m2 = covered_area_m2(oil, sprayed) if sprayed_m2 > 0 else 0.0
    return {
        "coverage": covered_m2 / oil_m2 if oil_m2 > 0 else 0.0,
        "overspray": (sprayed_m2 - covered_m2) / sprayed_m2 if sprayed_m2 > 0 else 0.0,
        "double_sprayed_m2": double_sprayed_m2(strips, sprayed),
        "sprayed_m2": sprayed_m2,
        "oil_m2": oil_m2,
        "path_length_m": float(lengths.sum()),
        "spray_length_m": float(lengths[spray].sum()),
        "turns": int((turn_angles_deg(path) > TURN_THRESHOLD_DEG).sum()),
        "mission_time_s": mission_time_s(path, profile.cruise_speed_mps, profile.accel_mps2,
                                         climb_m, profile.climb_rate_mps),
    }


def _loop_points(loop_xy: np.ndarray, closed: bool) -> np.ndarray:
    """Waypoints with the first repeated at the end when the loop is closed and not already so."""
    pts = np.asarray(loop_xy, dtype=float).reshape(-1, 2)
    if closed and len(pts) > 1 and not np.allclose(pts[0], pts[-1]):
        pts = np.vstack([pts, pts[:1]])
    return pts


def _sample_legs(pts: np.ndarray, step_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Points every <= step_m along each leg (ends included) and the leg index of each sample."""
    lengths = leg_lengths_m(pts)
    counts = np.maximum(np.ceil(lengths / step_m).astype(int), 1) + 1
    leg = np.repeat(np.arange(len(lengths)), counts)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    t = (np.arange(counts.sum()) - np.repeat(starts, counts)) / np.repeat(counts - 1, counts)
    samples = pts[leg] + (pts[leg + 1] - pts[leg]) * t[:, None]
    return samples, leg


#: Above this many (sample, candidate segment) pairs per sample the sampled clearance asks the
#: STRtree for each sample's nearest segment instead of measuring the pairs in numpy.
PAIRS_PER_SAMPLE_MAX = 150
#: The numpy pass measures at most this many (sample, segment) pairs at a time (memory).
PAIR_CHUNK = 1 << 20


def boundary_segments(oil: BaseGeometry) -> tuple[np.ndarray, np.ndarray]:
    """(start, end) points, (K, 2) each, of every segment of every ring (holes included) of the oil."""
    rings = shapely.get_rings(shapely.get_parts(oil))
    coords, ring = shapely.get_coordinates(rings, return_index=True)
    same = ring[:-1] == ring[1:]
    return coords[:-1][same], coords[1:][same]


#: Samples measured together in the numpy pass of the sampled clearance (one candidate box each).
SAMPLE_GROUP = 4


class _Boundary:
    """The oil's boundary segments, as arrays and in an STRtree (built once per measure)."""

    def __init__(self, oil: BaseGeometry) -> None:
        self.a, self.b = boundary_segments(oil)
        self.tree = shapely.STRtree(shapely.linestrings(np.stack([self.a, self.b], axis=1)))
        # per segment, the terms of GEOS's point-to-segment distance that do not depend on the point
        self.ax, self.ay = self.a[:, 0].copy(), self.a[:, 1].copy()
        self.bx, self.by = self.b[:, 0].copy(), self.b[:, 1].copy()
        self.dx, self.dy = self.bx - self.ax, self.by - self.ay
        self.len2 = self.dx * self.dx + self.dy * self.dy
        self.root_len2 = np.sqrt(self.len2)

    def to_segments(self, px: np.ndarray, py: np.ndarray, seg: np.ndarray) -> np.ndarray:
        """Distance of each point (px, py) to segment ``seg``: GEOS's ``Distance::pointToSegment``, vectorised
        (the same operations, so the same values)."""
        dx, dy, len2 = self.dx[seg], self.dy[seg], self.len2[seg]
        pax, pay = px - self.ax[seg], py - self.ay[seg]
        with np.errstate(divide="ignore", invalid="ignore"):
            r = (pax * dx + pay * dy) / len2
            out = np.abs((pax * dy - pay * dx) / len2) * self.root_len2[seg]
        before = (len2 == 0) | (r <= 0.0)
        out[before] = np.sqrt(pax[before] ** 2 + pay[before] ** 2)
        after = np.flatnonzero(~before & (r >= 1.0))
        at = seg[after]
        out[after] = np.sqrt((px[after] - self.bx[at]) ** 2 + (py[after] - self.by[at]) ** 2)
        return out

    def nearest(self, geoms: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Per geometry, the index of its nearest segment and the exact distance to it."""
        idx, dist = self.tree.query_nearest(geoms, return_distance=True, all_matches=False)
        seg, out = np.zeros(len(geoms), dtype=int), np.zeros(len(geoms))
        seg[idx[0]], out[idx[0]] = idx[1], dist
        return seg, out

    def point_distances(self, xy: np.ndarray) -> np.ndarray:
        """Exact distance of each point to the boundary (one nearest-segment query per point)."""
        return self.nearest(shapely.points(xy))[1]

    def sampled_distances(self, leg_seg: np.ndarray, samples: np.ndarray, leg: np.ndarray) -> np.ndarray:
        """Exact boundary distance of samples along legs (``leg``: each sample's leg, in order).

        A sample is at most u from the boundary, u its distance to the nearest segment of its
        leg or of the legs either side (``leg_seg``), so its own nearest segment lies in the
        box around it grown by u. Samples are taken in groups of :data:`SAMPLE_GROUP` along a
        leg; one envelope query gives every group's candidates, measured in numpy. Where the
        candidates are too many (very dense outlines), each sample asks the tree instead.
        """
        n = len(samples)
        if not n:
            return np.zeros(0)
        px, py = samples[:, 0], samples[:, 1]
        last = len(leg_seg) - 1
        bound = np.full(n, np.inf)
        for neighbour in (np.maximum(leg - 1, 0), leg, np.minimum(leg + 1, last)):
            s = leg_seg[neighbour]
            bound = np.minimum(bound, self.to_segments(px, py, s))
        first = np.flatnonzero(np.r_[True, leg[1:] != leg[:-1]])
        pos = np.arange(n) - np.repeat(first, np.diff(np.r_[first, n]))
        starts = np.flatnonzero(np.r_[True, (leg[1:] != leg[:-1]) | (pos[1:] % SAMPLE_GROUP == 0)])
        grow = np.maximum.reduceat(bound, starts) * (1 + 1e-9) + 1e-9
        # each box as its diagonal: the tree's envelope query needs only the envelope
        diagonals = shapely.linestrings(np.stack([
            np.column_stack([np.minimum.reduceat(px, starts) - grow, np.minimum.reduceat(py, starts) - grow]),
            np.column_stack([np.maximum.reduceat(px, starts) + grow, np.maximum.reduceat(py, starts) + grow])],
            axis=1))
        pair_group, pair_seg = self.tree.query(diagonals)
        order = np.argsort(pair_group, kind="stable")
        pair_group, pair_seg = pair_group[order], pair_seg[order]
        per_group = np.bincount(pair_group, minlength=len(starts))
        group = np.repeat(np.arange(len(starts)), np.diff(np.r_[starts, n]))
        per_sample = per_group[group]
        if per_sample.min() == 0 or per_sample.sum() > PAIRS_PER_SAMPLE_MAX * n:
            return self.point_distances(samples)
        group_first = np.cumsum(per_group) - per_group
        out = np.empty(n)
        ends = np.cumsum(per_sample)
        lo = 0
        while lo < n:
            hi = max(int(np.searchsorted(ends, ends[lo] - per_sample[lo] + PAIR_CHUNK, side="right")), lo + 1)
            count = per_sample[lo:hi]
            block = np.cumsum(count) - count
            which = np.repeat(np.arange(lo, hi), count)
            seg = pair_seg[group_first[group[which]] + np.arange(int(count.sum())) - np.repeat(block, count)]
            dist = self.to_segments(px[which], py[which], seg)
            out[lo:hi] = np.minimum.reduceat(dist, block)
            lo = hi
        return out


def clearance_m(oil: BaseGeometry, xy: np.ndarray) -> np.ndarray:
    """Distance in metres from each (x, y) to the oil (0 inside), via an STRtree of boundary segments."""
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    dist = _Boundary(oil).point_distances(xy)
    inside = shapely.contains_xy(oil, xy[:, 0], xy[:, 1])
    return np.where(inside, 0.0, dist)


#: Legs whose distance to the boundary is at most this (m) are tested for crossing the oil exactly.
CROSSING_CHECK_M = 1e-6


def border_metrics(oil: BaseGeometry, loop_xy: np.ndarray, border_offset_m: float,
                   closed: bool = True) -> dict[str, Any]:
    """Quality of an ASV loop (waypoints in order) around the oil, kappa = ``border_offset_m``.

    Minimum clearance per leg is exact (the leg's distance to the oil: 0 when its start is in
    the oil, else its distance to the nearest boundary segment, as shapely's distance);
    mean and max are sampled every <= 1 m along each leg. The offset error is
    |clearance - kappa| at the waypoints. ``encloses_oil``: the polygon of the loop
    contains all oil; ``crosses_oil``: some leg touches or enters the oil.
    """
    pts = _loop_points(loop_xy, closed)
    if len(pts) < 2:
        raise InputError(f"a loop needs at least 2 waypoints, got {len(pts)}; plan the border again")
    boundary = _Boundary(oil)
    legs = shapely.linestrings(np.stack([pts[:-1], pts[1:]], axis=1))
    leg_seg, leg_min = boundary.nearest(legs)
    # shapely's distance is 0 when the line's first point is in (or on) the polygon
    leg_min = np.where(shapely.intersects_xy(oil, pts[:-1, 0], pts[:-1, 1]), 0.0, leg_min)
    touching = np.flatnonzero(leg_min <= CROSSING_CHECK_M)
    crossing = np.zeros(len(legs), dtype=bool)
    if len(touching):
        crossing[touching] = shapely.intersects(legs[touching], oil)
    samples, leg = _sample_legs(pts, CLEARANCE_SAMPLE_M)
    sampled = boundary.sampled_distances(leg_seg, samples, leg)
    maybe_in = crossing[leg]
    if maybe_in.any():
        sampled[maybe_in] = np.where(shapely.contains_xy(oil, *samples[maybe_in].T), 0.0, sampled[maybe_in])
    firsts = np.flatnonzero(np.r_[True, leg[1:] != leg[:-1]])  # the sample at each leg's start (its waypoint)
    at_waypoints = sampled[firsts] if closed else np.r_[sampled[firsts], sampled[-1]]
    waypoint_error = np.abs(at_waypoints - border_offset_m)
    lengths = leg_lengths_m(pts)
    return {
        "clearance_min_m": float(leg_min.min()),
        "clearance_mean_m": float(sampled.mean()),
        "clearance_max_m": float(max(sampled.max(), leg_min.max())),
        "leg_clearance_min_m": [float(d) for d in leg_min],
        "waypoint_offset_error_mean_m": float(waypoint_error.mean()),
        "waypoint_offset_error_max_m": float(waypoint_error.max()),
        "encloses_oil": bool(_loop_polygon(pts).contains(oil)) if closed else False,
        "crosses_oil": bool(crossing.any()),
        "spacing_min_m": float(lengths.min()),
        "length_m": float(lengths.sum()),
    }


def _loop_polygon(pts: np.ndarray) -> BaseGeometry:
    """The area a closed loop encloses (repaired when the loop self-intersects)."""
    if len(pts) < 4:
        return Polygon()
    poly = Polygon(pts)
    return poly if poly.is_valid else shapely.make_valid(poly)


def strip_polygon(leg: LineString, swath_width_m: float) -> Polygon:
    """The sprayed rectangle of width ``swath_width_m`` centred on a straight leg (flat ends)."""
    return leg.buffer(swath_width_m / 2.0, cap_style="flat")


def strip_polygons(starts: np.ndarray, ends: np.ndarray, swath_width_m: float) -> list[Polygon]:
    """The sprayed rectangle of width ``swath_width_m`` (flat ends) around every straight leg start -> end.

    >>> strip_polygons(np.array([[0.0, 0.0]]), np.array([[10.0, 0.0]]), 4.0)[0].area
    40.0
    """
    a, b = np.asarray(starts, float).reshape(-1, 2), np.asarray(ends, float).reshape(-1, 2)
    if len(a) == 0:
        return []
    d = b - a
    n = np.column_stack([-d[:, 1], d[:, 0]]) / np.maximum(np.hypot(*d.T), 1e-12)[:, None] * swath_width_m / 2
    return list(shapely.polygons(np.stack([a + n, b + n, b - n, a - n], axis=1)))


def turn_wedges(starts: np.ndarray, ends: np.ndarray, swath_width_m: float,
                linked: np.ndarray | None = None) -> list[Polygon]:
    """What the sprayer adds where one spray leg ends and the next starts at the same point.

    There the sprayer stays on while the UAV turns over the joint, so the disk of radius
    L/2 around it is sprayed (the thesis' cone covers a disk of radius L/sqrt(2) there; the
    flat strips leave a wedge of it on the outer side of the turn). Returns that disk less
    the two strips, where not empty (so double-sprayed area is not inflated); straight
    joins add nothing. ``linked`` (one flag per pair of consecutive legs) may exclude joints
    where the sprayer does not stay on (e.g. the UAV goes home between sorties there).

    >>> a, b = np.array([[0.0, 0.0], [10.0, 0.0]]), np.array([[10.0, 0.0], [10.0, 10.0]])
    >>> round(turn_wedges(a, b, 4.0)[0].area, 2)  # a quarter of the disk of radius 2
    3.14
    """
    a, b = np.asarray(starts, float).reshape(-1, 2), np.asarray(ends, float).reshape(-1, 2)
    if len(a) < 2:
        return []
    touching = np.hypot(*(b[:-1] - a[1:]).T) <= 1e-6
    joint = np.flatnonzero(touching if linked is None else touching & np.asarray(linked, bool))
    if len(joint) == 0:
        return []
    d_in, d_out = b[joint] - a[joint], b[joint + 1] - a[joint + 1]
    cross = d_in[:, 0] * d_out[:, 1] - d_in[:, 1] * d_out[:, 0]
    norms = np.maximum(np.hypot(*d_in.T) * np.hypot(*d_out.T), 1e-12)
    turning = np.abs(cross) / norms > 1e-9
    joint = joint[turning | (np.einsum("ij,ij->i", d_in, d_out) < 0)]  # a turn, or a reversal
    if len(joint) == 0:
        return []
    strips = np.asarray(strip_polygons(a, b, swath_width_m), dtype=object)
    disks = shapely.buffer(shapely.points(b[joint]), swath_width_m / 2.0, quad_segs=16)
    wedges = shapely.difference(shapely.difference(disks, strips[joint]), strips[joint + 1])
    return [w for w in wedges if not w.is_empty and w.area > 1e-9]


def spray_footprints(starts: np.ndarray, ends: np.ndarray, swath_width_m: float,
                     linked: np.ndarray | None = None) -> list[Polygon]:
    """Sprayed footprints of consecutive spray legs: the flat strip of every leg plus the
    :func:`turn_wedges` where the sprayer stays on through a turn (``linked`` as there)."""
    return strip_polygons(starts, ends, swath_width_m) + turn_wedges(starts, ends, swath_width_m, linked)


def as_multipolygon(geom: BaseGeometry) -> MultiPolygon:
    """Any polygonal geometry as a MultiPolygon (non-polygon parts dropped)."""
    parts = [g for g in shapely.get_parts(geom) if isinstance(g, Polygon) and not g.is_empty]
    return MultiPolygon(parts)


__all__ = ["coverage_metrics", "mission_time_s", "border_metrics", "clearance_m", "double_sprayed_m2",
           "turn_angles_deg", "leg_lengths_m", "rest_to_rest_time_s", "strip_polygon", "strip_polygons", "turn_wedges", "spray_footprints", "sprayed_union", "covered_area_m2", "as_multipolygon"]
