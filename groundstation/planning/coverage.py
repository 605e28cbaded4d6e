"""UAV spray coverage of a slick (pure): the thesis' layers and an exact boustrophedon.

All geometry is in local ENU metres. The swath is ``L = sqrt(2) H tan(theta)``
(eq. 4.1-4.2, :attr:`groundstation.model.CoverageParams.swath_m`).

``layers``
    The thesis' method (section 4.2): the contour points are split into layers of
    width L along Y; each layer is flown from the minimum to the maximum X of the
    contour points inside it, alternating direction. The baseline.

``boustrophedon``
    Sweep lines L apart at the direction that minimises mission time. Each swath
    is the band of width L around its sweep line; the polygon's extent inside the
    band (exact scanline intersection of every boundary edge, not only the centre
    line) gives the spray legs, so tips between sweep lines are sprayed, concave
    gaps and holes split a band into separate legs with the sprayer OFF between
    them, and the swaths are centred on the slick's extent. Each leg gets a
    lead-in/lead-out. The legs are then ordered - a band snake, or the
    boustrophedon cells (split/merge of the slick across bands) each snaked and
    ordered greedily then by 2-opt, whichever the objective prefers - starting at
    the end nearest the launch point. The objective (default mission time) is
    passed in, as in Fields2Cover.

Coverage target (``CoverageParams.coverage_target`` < 1, default 1): the legs may stop
short of the extent, the route-optimal trims (exact areas, dynamic programme over the
flight order) down to that covered fraction of the oil, on band grids shifted and thinned
by one band (:func:`trim_legs`, :func:`_target_candidates`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import shapely
from shapely.geometry import LineString, MultiPolygon
from shapely.geometry.base import BaseGeometry

from groundstation.errors import GeometryError, InputError, PlanningError
from groundstation.model import STORK_I, CoveragePlan, CoverageParams, Spill, VehicleProfile
from groundstation.planning.metrics import (OVERLAY_GRID_M, as_multipolygon, covered_area_m2, leg_lengths_m, leg_times_s,
                                            mission_time_s, strip_polygons, turn_wedges)

#: Coarse sweep-angle step of the search, degrees; the best few are refined to REFINE_STEP_DEG.
COARSE_STEP_DEG = 10.0
REFINE_STEP_DEG = 1.0
#: Number of longest convex-hull edges whose directions join the search.
HULL_EDGES = 8
#: Best-ranked angles planned in full; beyond the first SNAKE_CANDIDATES only those where
#: more than CELL_SPLIT_FRACTION of the bands split into cells (the search's snake estimate is poor there).
SNAKE_CANDIDATES = 2
CELL_CANDIDATES = 6
CELL_SPLIT_FRACTION = 0.1
#: ... and only on slicks of at most this many legs (on bigger ones the sorties dominate the time).
EXTRA_CANDIDATE_MAX_LEGS = 300
#: 2-opt over cells looks at most this many cells ahead.
CELL_WINDOW = 60
#: Up to this many cells the cell order is also solved exactly (Held-Karp).
EXACT_CELLS = 7
#: The angle search uses at most about this many bands per angle (a wider swath on huge slicks).
SEARCH_MAX_BANDS = 200
#: Simplification tolerance of the search geometry, as a fraction of the swath.
SEARCH_SIMPLIFY_FRACTION = 0.1
#: Default lead-in/lead-out at each leg end, as a fraction of the swath.
LEAD_FRACTION = 0.25
#: Coverage-target mode: angles taken from each of its two rankings, and the band-grid
#: positions tried (0: first band edge on the extent's lower side, 0.5 centred, 1 upper side).
TARGET_ANGLES = 2
TARGET_PHASES = (0.0, 0.5, 1.0)


@dataclass(frozen=True)
class SprayLegs:
    """Directed spray legs in flight order: leg i flies ``starts[i]`` -> ``ends[i]`` (ENU m) with the sprayer on."""

    starts: np.ndarray
    ends: np.ndarray
    sweep_angle_deg: float

    def __len__(self) -> int:
        return len(self.starts)

    def path_xy(self) -> np.ndarray:
        """(2m, 2) waypoints start0, end0, start1, end1, ... (transits join consecutive legs)."""
        return np.stack([self.starts, self.ends], axis=1).reshape(-1, 2)

    def has_joints(self) -> bool:
        """Whether some leg starts where the one before ends (a transit flown with the sprayer on, :func:`with_turns`)."""
        return bool(len(self) > 1 and (np.hypot(*(self.ends[:-1] - self.starts[1:]).T) <= 1e-6).any())

    def spray_on(self) -> np.ndarray:
        """Sprayer state on each of the 2m-1 legs of :meth:`path_xy`."""
        return np.arange(max(2 * len(self) - 1, 0)) % 2 == 0

    def lines(self, altitude_m: float = 0.0) -> list[LineString]:
        """One 3-D LineString per leg at ``altitude_m``."""
        z = np.full((len(self), 2, 1), float(altitude_m))
        return list(shapely.linestrings(np.concatenate([np.stack([self.starts, self.ends], 1), z], 2)))


# ------------------------------------------------------------------ input checks

def check_coverage_inputs(geometry: BaseGeometry, swath_width_m: float) -> MultiPolygon:
    """The slick as a MultiPolygon, or an error saying what is wrong with it or with the swath."""
    if not (isinstance(swath_width_m, (int, float)) and math.isfinite(swath_width_m) and swath_width_m > 0):
        raise InputError(f"swath width {swath_width_m!r} m is not a positive number; "
                         "give --swath-width-m > 0 or a spray height and nozzle angle > 0")
    if geometry is None or geometry.is_empty:
        raise GeometryError("the slick is empty (no area); give a polygon outline of the oil")
    if not np.isfinite(shapely.get_coordinates(geometry)).all():
        raise GeometryError("the slick has NaN or infinite coordinates; fix the outline file")
    if not geometry.is_valid:
        raise GeometryError(f"the slick polygon is invalid ({shapely.is_valid_reason(geometry)}); "
                            "repair it (shapely make_valid) before planning")
    if geometry.area <= 0:
        raise GeometryError("the slick is empty (no area); give a polygon outline of the oil")
    minx, miny, maxx, maxy = geometry.bounds
    extent_m = max(maxx - minx, maxy - miny)
    if extent_m < 2.0 * swath_width_m:  # only then can every rotated extent be below the swath
        extent_m = _largest_extent_m(geometry)
    if extent_m < swath_width_m:
        raise PlanningError(f"swath {swath_width_m:.2f} m is wider than the whole slick (largest extent "
                            f"{extent_m:.2f} m); lower the spray height or the nozzle angle, or spray it by hand")
    return as_multipolygon(geometry)


def _largest_extent_m(geometry: BaseGeometry) -> float:
    """Longest side of the minimum rotated rectangle around the slick."""
    rect = shapely.minimum_rotated_rectangle(geometry)
    coords = shapely.get_coordinates(rect)
    return float(np.hypot(*np.diff(coords, axis=0).T).max()) if len(coords) > 1 else 0.0


# ------------------------------------------------------------------ geometry helpers

def _rotation(angle_deg: float) -> np.ndarray:
    """2x2 matrix rotating ENU by -angle (sweep direction -> +x) when applied as xy @ R."""
    c, s = math.cos(math.radians(angle_deg)), math.sin(math.radians(angle_deg))
    return np.array([[c, -s], [s, c]])


def _edges(geometry: BaseGeometry) -> tuple[np.ndarray, np.ndarray]:
    """(E, 2) start and end points of every boundary edge (shells and holes of every part)."""
    rings = shapely.get_rings(shapely.get_parts(geometry))
    coords, ring_index = shapely.get_coordinates(rings, return_index=True)
    same_ring = ring_index[:-1] == ring_index[1:]
    return coords[:-1][same_ring], coords[1:][same_ring]


def _band_grid(ymin: np.ndarray, ymax: np.ndarray, swath_width_m: float,
               origin_m: float | None = None, fewer: int = 0,
               phase: float = 0.5) -> tuple[np.ndarray, np.ndarray]:
    """(count, first edge) of the fewest bands of width L covering [ymin, ymax].

    Centred on the extent, or, with ``origin_m``, on the grid of band edges through it
    (so that parts of one slick planned apart share the bands of the whole). Without an
    origin, ``fewer`` bands are dropped from the count (the grid then leaves the outermost
    slivers of the extent unsprayed: the coverage-target mode only) and ``phase`` places the
    slack (n L - extent) below the extent (0: the first band edge at ymin, 0.5: centred,
    1: the last band edge at ymax).
    """
    ymin, ymax = np.asarray(ymin, float), np.asarray(ymax, float)
    if origin_m is None:
        n = np.maximum(1, np.ceil((ymax - ymin) / swath_width_m - 1e-9).astype(int) - int(fewer))
        return n, ymin - (n * swath_width_m - (ymax - ymin)) * float(phase)
    first = origin_m + swath_width_m * np.floor((ymin - origin_m) / swath_width_m + 1e-9)
    return np.maximum(1, np.ceil((ymax - first) / swath_width_m - 1e-9).astype(int)), first


def _band_edges(ymin: float, ymax: float, swath_width_m: float, origin_m: float | None = None) -> np.ndarray:
    """Edges of the bands of :func:`_band_grid` covering [ymin, ymax]."""
    n, first = _band_grid(np.array([ymin]), np.array([ymax]), swath_width_m, origin_m)
    return first[0] + swath_width_m * np.arange(n[0] + 1)


def _edge_portions(p: np.ndarray, q: np.ndarray, e: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(band, x_lo, x_hi) of the part of every edge inside every band it passes through."""
    n_bands = len(e) - 1
    ylo, yhi = np.minimum(p[:, 1], q[:, 1]), np.maximum(p[:, 1], q[:, 1])
    k0 = np.clip(np.searchsorted(e, ylo, "right") - 1, 0, n_bands - 1)
    k1 = np.maximum(np.clip(np.searchsorted(e, yhi, "left") - 1, 0, n_bands - 1), k0)
    counts = k1 - k0 + 1
    edge = np.repeat(np.arange(len(p)), counts)
    band = k0[edge] + np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
    y_a = np.clip(e[band], ylo[edge], yhi[edge])
    y_b = np.clip(e[band + 1], ylo[edge], yhi[edge])
    x_a, x_b = _x_at(p[edge], q[edge], y_a), _x_at(p[edge], q[edge], y_b)
    flat = yhi[edge] - ylo[edge] <= 1e-12
    lo = np.where(flat, np.minimum(p[edge, 0], q[edge, 0]), np.minimum(x_a, x_b))
    hi = np.where(flat, np.maximum(p[edge, 0], q[edge, 0]), np.maximum(x_a, x_b))
    return band, lo, hi


def _x_at(p: np.ndarray, q: np.ndarray, y: np.ndarray) -> np.ndarray:
    """x of each segment p-q at height y (segment endpoints' x for horizontal segments)."""
    dy = q[:, 1] - p[:, 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(np.abs(dy) > 1e-12, (y - p[:, 1]) / dy, 0.0)
    return p[:, 0] + np.clip(t, 0.0, 1.0) * (q[:, 0] - p[:, 0])


def _line_spans(p: np.ndarray, q: np.ndarray, e: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(line, x_lo, x_hi) of the polygon's inside along every interior band edge y = e[k] (even-odd rule)."""
    ylo, yhi = np.minimum(p[:, 1], q[:, 1]), np.maximum(p[:, 1], q[:, 1])
    k0 = np.searchsorted(e, ylo, "left")
    counts = np.maximum(np.searchsorted(e, yhi, "left") - k0, 0)
    edge = np.repeat(np.arange(len(p)), counts)
    line = k0[edge] + np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
    x = _x_at(p[edge], q[edge], e[line])
    order = np.lexsort((x, line))
    line, x = line[order], x[order]
    return line[0::2], x[0::2], x[1::2]


def _merge_intervals(band: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Union of x-intervals per band: sorted, overlapping ones merged."""
    order = np.lexsort((lo, band))
    band, lo, hi = band[order], lo[order], hi[order]
    big = 4.0 * (np.abs(lo).max() + np.abs(hi).max() + 1.0)
    shifted_hi = np.maximum.accumulate(hi + band * big)
    new = np.ones(len(lo), bool)
    new[1:] = (lo[1:] + band[1:] * big) > shifted_hi[:-1]
    group = np.cumsum(new) - 1
    merged_hi = np.full(group[-1] + 1, -np.inf)
    np.maximum.at(merged_hi, group, hi)
    return band[new], lo[new], merged_hi


@dataclass(frozen=True)
class _Bands:
    """Merged spray intervals of several sweep angles at once, in each angle's sweep frame.

    Leg i lies in band ``band[i]`` (counted within its angle ``angle[i]``) at sweep-frame
    height ``y[i]``, from x = ``lo[i]`` to ``hi[i]``; legs are sorted by angle, band, x.
    """

    angle: np.ndarray
    band: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    y: np.ndarray


def _batched_bands(p: np.ndarray, q: np.ndarray, angles_deg: np.ndarray, swath_width_m: float, lead_m: float,
                   tip_fraction: float = 1.0, band_origin_m: float | None = None, fewer: int = 0,
                   phase: float = 0.5) -> _Bands:
    """Band intervals of the edges p -> q for every angle in one vectorised pass.

    Each angle's sweep-frame heights are shifted by its own offset so that all angles'
    band edges form one increasing array; every scanline step then runs once for all.
    """
    rad = np.radians(np.asarray(angles_deg, float))[:, None]
    c, s = np.cos(rad), np.sin(rad)
    px, qx = p[:, 0] * c + p[:, 1] * s, q[:, 0] * c + q[:, 1] * s          # (K, E)
    py, qy = -p[:, 0] * s + p[:, 1] * c, -q[:, 0] * s + q[:, 1] * c
    ymin, ymax = np.minimum(py, qy).min(axis=1), np.maximum(py, qy).max(axis=1)
    n, first = _band_grid(ymin, ymax, swath_width_m, band_origin_m, fewer, phase)
    offset = (np.arange(len(n)) * (2.0 * (n.max() + 2) * swath_width_m) - first)[:, None]  # angles apart
    angle = np.repeat(np.arange(len(n)), n)
    local = np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n)
    centre = first[angle] + (local + 0.5) * swath_width_m
    half = min(max(tip_fraction, 0.0), 1.0) * swath_width_m / 2.0
    shifted = centre + offset[angle, 0]
    sub = np.column_stack([shifted - half, shifted + half]).ravel()  # even sub-bands measured, odd skipped
    pp = np.column_stack([px.ravel(), (py + offset).ravel()])
    qq = np.column_stack([qx.ravel(), (qy + offset).ravel()])
    band_a, lo_a, hi_a = _edge_portions(pp, qq, sub)
    line, lo_b, hi_b = _line_spans(pp, qq, sub)
    on_line_band = np.concatenate([line - 1, line])
    keep = (on_line_band >= 0) & (on_line_band < len(sub) - 1)
    band = np.concatenate([band_a, on_line_band[keep]])
    lo = np.concatenate([lo_a, np.tile(lo_b, 2)[keep]]) - lead_m
    hi = np.concatenate([hi_a, np.tile(hi_b, 2)[keep]]) + lead_m
    measured = band % 2 == 0
    band, lo, hi = _merge_intervals(band[measured] // 2, lo[measured], hi[measured])
    return _Bands(angle[band], local[band], lo, hi, centre[band])


def band_legs(geometry: BaseGeometry, sweep_angle_deg: float, swath_width_m: float, lead_m: float,
              tip_fraction: float = 1.0, band_origin_m: float | None = None, fewer: int = 0,
              phase: float = 0.5) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unordered spray legs of the swaths at ``sweep_angle_deg`` (ENU degrees, 0 = east, counter-clockwise).

    Returns (band index, start xy, end xy): per band, the x-extent of polygon ∩ band
    split at clean water, extended by ``lead_m`` at both ends, left to right in the
    sweep frame. With ``tip_fraction`` = 1 the strip of width L around every leg
    covers the polygon; a smaller fraction measures the extent over only that central
    part of each band (shorter legs, the tips' corners left unsprayed). ``band_origin_m``
    puts a band edge at that sweep-frame height instead of centring the bands; ``fewer`` and
    ``phase`` shift or thin the centred grid (see :func:`_band_grid`).
    """
    p, q = _edges(geometry)
    bands = _batched_bands(p, q, np.array([sweep_angle_deg]), swath_width_m, lead_m, tip_fraction, band_origin_m,
                           fewer, phase)
    rot = _rotation(sweep_angle_deg)
    starts = np.column_stack([bands.lo, bands.y]) @ rot.T
    ends = np.column_stack([bands.hi, bands.y]) @ rot.T
    return bands.band, starts, ends


def band_legs_many(geometry: BaseGeometry, angles_deg: list[float], swath_width_m: float, lead_m: float,
                   band_origin_m: float | None = None) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """:func:`band_legs` at several sweep angles in one vectorised pass (one (band, starts, ends) per angle)."""
    p, q = _edges(geometry)
    angles = np.asarray(angles_deg, float)
    bands = _batched_bands(p, q, angles, swath_width_m, lead_m, 1.0, band_origin_m)
    out = []
    for k, angle in enumerate(angles):
        sel = bands.angle == k
        rot = _rotation(float(angle))
        out.append((bands.band[sel], np.column_stack([bands.lo[sel], bands.y[sel]]) @ rot.T,
                    np.column_stack([bands.hi[sel], bands.y[sel]]) @ rot.T))
    return out


# ------------------------------------------------------------------ layers (thesis baseline)

def layers_coverage(spill_geometry: BaseGeometry, swath_width_m: float, altitude_m: float,
                    contour_spacing_m: float | None = None) -> list[LineString]:
    """The thesis' zig-zag: layers of width L along Y from the lowest contour point.

    Each layer's leg runs at the layer's centre Y from the minimum to the maximum X of
    the contour points inside the layer (every part of a multi-slick together, as the
    thesis treats them as one field), alternating direction; layers holding no contour
    point are skipped, as in the thesis. A camera contour (OpenCV findContours) is
    dense, so the outline is first resampled every ``contour_spacing_m`` (default
    None: L/2, at least one point per layer crossed; 0 keeps the vertices as given).
    Returned legs are 3-D at ``altitude_m``, in flight order.
    """
    geom = check_coverage_inputs(spill_geometry, swath_width_m)
    spacing = swath_width_m / 2.0 if contour_spacing_m is None else contour_spacing_m
    if spacing > 0:
        geom = shapely.segmentize(geom, spacing)
    xy = shapely.get_coordinates(geom)
    layer = np.floor((xy[:, 1] - xy[:, 1].min()) / swath_width_m).astype(int)
    layers = np.unique(layer)
    x_min = np.full(layers.max() + 1, np.inf)
    x_max = np.full(layers.max() + 1, -np.inf)
    np.minimum.at(x_min, layer, xy[:, 0])
    np.maximum.at(x_max, layer, xy[:, 0])
    y = xy[:, 1].min() + (layers + 0.5) * swath_width_m
    a = np.column_stack([x_min[layers], y])
    b = np.column_stack([x_max[layers], y])
    flip = (np.arange(len(layers)) % 2 == 1)[:, None]
    legs = SprayLegs(np.where(flip, b, a), np.where(flip, a, b), 0.0)
    return legs.lines(altitude_m)


# ------------------------------------------------------------------ ordering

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
            idx = order[_within_band_reversal(visit, forward)]
            fwd = forward[_within_band_reversal(visit, forward)][:, None]
            a_pts, b_pts = np.where(fwd, starts[idx], ends[idx]), np.where(fwd, ends[idx], starts[idx])
            cost = float(np.hypot(*(a_pts[0] - launch_xy)))
            if best is None or cost < best[0]:
                best = (cost, a_pts, b_pts)
    assert best is not None
    return best[1], best[2]


def _within_band_reversal(band_sorted: np.ndarray, forward: np.ndarray) -> np.ndarray:
    """Index array reversing the legs of every backward band (legs are sorted left to right within a band)."""
    idx = np.arange(len(band_sorted))
    first = np.searchsorted(band_sorted, band_sorted, "left")
    last = np.searchsorted(band_sorted, band_sorted, "right") - 1
    return np.where(forward, idx, first + last - idx)


def boustrophedon_cells(band: np.ndarray, x_lo: np.ndarray, x_hi: np.ndarray) -> np.ndarray:
    """Cell id of every leg (legs sorted by band, then x): the boustrophedon decomposition.

    A leg continues the cell of the leg below it when they overlap along the sweep and
    each is the other's only overlapping leg in the neighbouring band; a split or merge
    of the slick (concavity, hole, separate slick) starts new cells.
    """
    big = 4.0 * (np.abs(x_lo).max() + np.abs(x_hi).max() + 1.0)
    key_lo, key_hi = band * big + x_lo, band * big + x_hi
    def overlapping(offset: int) -> tuple[np.ndarray, np.ndarray]:
        first = np.searchsorted(key_hi, (band + offset) * big + x_lo, "right")
        stop = np.searchsorted(key_lo, (band + offset) * big + x_hi, "left")
        return first, np.maximum(stop - first, 0)
    below, n_below = overlapping(-1)
    _, n_above = overlapping(+1)
    cell = np.empty(len(band), int)
    n_cells = 0
    for i in range(len(band)):
        p = below[i]
        if n_below[i] == 1 and n_above[p] == 1:
            cell[i] = cell[p]
        else:
            cell[i], n_cells = n_cells, n_cells + 1
    return cell


def _cell_variants(a: np.ndarray, b: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """The four snakes through one cell's legs (band order, each given left -> right): from either end band, either side."""
    variants = []
    for legs_a, legs_b in ((a, b), (a[::-1], b[::-1])):
        flip = np.arange(len(legs_a)) % 2 == 1
        for first_left in (True, False):
            fwd = (~flip if first_left else flip)[:, None]
            variants.append((np.where(fwd, legs_a, legs_b), np.where(fwd, legs_b, legs_a)))
    return variants


def _cell_order(band: np.ndarray, starts: np.ndarray, ends: np.ndarray, sweep_angle_deg: float,
                launch_xy: np.ndarray, launch_weight: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Cells snaked one after the other: greedy nearest entry from the launch, then 2-opt and side choice.

    With ``launch_weight`` (and at most :data:`EXACT_CELLS` cells) the order is the exact
    shortest tour instead, the launch transits counted with that weight (0: an open route).
    """
    direction = np.array([math.cos(math.radians(sweep_angle_deg)), math.sin(math.radians(sweep_angle_deg))])
    cell = boustrophedon_cells(band, starts @ direction, ends @ direction)
    variants = [_cell_variants(starts[cell == c], ends[cell == c]) for c in range(cell.max() + 1)]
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
    choice = [_reversed_variant(choice[k], len(variants[order[i]][0][0])) if f else choice[k]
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


def _reversed_variant(v: int, n_legs: int) -> int:
    """Index of the variant flying variant v backwards (from its exit to its entry)."""
    from_first, left = v < 2, v % 2 == 0
    exit_left = left if n_legs % 2 == 0 else not left
    return (2 if from_first else 0) + (0 if exit_left else 1)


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


#: A route objective: cost(path of the legs in order (2m, 2), launch xy, vehicle) -> float, lower is better.
Objective = Callable[[np.ndarray, np.ndarray, VehicleProfile], float]


def mission_time_objective(legs_xy: np.ndarray, launch_xy: np.ndarray, profile: VehicleProfile) -> float:
    """Mission time launch -> legs -> launch with the metrics' speed model (the default objective)."""
    path = np.vstack([launch_xy, legs_xy, launch_xy])
    return mission_time_s(path, profile.cruise_speed_mps, profile.accel_mps2)


def route_length_objective(legs_xy: np.ndarray, launch_xy: np.ndarray, profile: VehicleProfile) -> float:
    """Route length from the first leg's start to the last leg's end, transits included, no launch transit."""
    return float(leg_lengths_m(legs_xy).sum())


def _tour_cost(a_pts: np.ndarray, b_pts: np.ndarray, launch_xy: np.ndarray, profile: VehicleProfile,
               objective: Objective) -> float:
    return objective(np.stack([a_pts, b_pts], 1).reshape(-1, 2), launch_xy, profile)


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
    timed = [(_tour_cost(a, b, launch_xy, profile, objective), a, b) for a, b in candidates]
    t, a, b = min(timed, key=lambda c: c[0])
    return a, b, t


# ------------------------------------------------------------------ coverage target: trimming leg ends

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
#: Sprayed turns (coverage-target mode): grids trimmed again with the sprayer on through the turns,
#: measure-and-trim rounds, and the share of a measured surplus handed back to the budget.
TURN_CANDIDATES = 3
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
    m = len(legs)
    if m == 0:
        return legs, 0.0
    step = swath_width_m * TRIM_STEP_FRACTION if step_m is None else float(step_m)
    deepest = swath_width_m * TRIM_MAX_SWATHS if max_depth_m is None else float(max_depth_m)
    rot = _rotation(legs.sweep_angle_deg)
    a, b = legs.starts @ rot, legs.ends @ rot               # sweep frame: legs along x at height y
    frame = shapely.transform(geometry, lambda xy: xy @ rot)
    half = swath_width_m / 2.0
    length = np.abs(b[:, 0] - a[:, 0])
    u = np.where(b[:, 0] >= a[:, 0], 1.0, -1.0)
    depth = step * np.arange(int(deepest / step + 1e-9) + 1)
    n_d = len(depth)
    # ends in path order: 2i = start of leg i (moves along +u), 2i+1 = its end (moves along -u)
    leg = np.repeat(np.arange(m), 2)
    x0 = np.column_stack([a[:, 0], b[:, 0]]).ravel()
    sign = np.column_stack([u, -u]).ravel()
    y = a[leg, 1]
    pos_x = x0[:, None] + sign[:, None] * depth[None, :]            # (2m, n_d)
    minx, _, maxx, _ = frame.bounds
    pieces = shapely.intersection(frame, shapely.box(minx - 1.0, a[:, 1] - half, maxx + 1.0, a[:, 1] + half))
    loss = np.abs(_area_left_of(pieces, leg, np.maximum(x0[:, None], pos_x))
                  - _area_left_of(pieces, leg, np.minimum(x0[:, None], pos_x)))
    if turns is not None and m > 1:
        joint = np.zeros(2 * m, bool)
        joint[1:-1:2] = joint[2::2] = np.asarray(turns, bool)
        for end in np.flatnonzero(joint):                           # the disk at the joint keeps its oil
            given_up = shapely.intersection(pieces[leg[end]], shapely.box(
                np.minimum(x0[end], pos_x[end]), y[end] - half, np.maximum(x0[end], pos_x[end]), y[end] + half))
            disks = shapely.buffer(shapely.points(pos_x[end], np.full(len(depth), y[end])), half, quad_segs=8)
            loss[end] = np.maximum(loss[end] - shapely.area(shapely.intersection(given_up, disks)), 0.0)
    loss = np.maximum.accumulate(loss, axis=1)                      # monotone against round-off
    starts_x, ends_x = x0[0::2, None], x0[1::2, None]
    covered = float(np.abs(_area_left_of(pieces, np.arange(m), ends_x)
                           - _area_left_of(pieces, np.arange(m), starts_x)).sum())
    oil_m2 = float(geometry.area)
    budget_m2 = covered - coverage_target * oil_m2 - TRIM_MARGIN * oil_m2
    if budget_m2 <= 0.0:
        return legs, covered / oil_m2
    room = np.maximum(length - TRIM_MIN_LEG_FRACTION * swath_width_m, 0.0)  # both ends of a leg together
    # the chain of ends in flight order: 2i -> 2i+1 along leg i (its length shrinks by both
    # depths, which may not exceed its room), 2i+1 -> 2i+2 a transit (straight, any depths)
    reach = np.searchsorted(depth, room[:, None] - depth[None, :] + 1e-9, "right") - 1   # (m, n_d)
    transits = np.hypot(pos_x[1:-1:2][:, :, None] - pos_x[2::2][:, None, :],
                        (y[2::2] - y[1:-1:2])[:, None, None])              # (m-1, n_d, n_d)
    index = np.arange(n_d)

    def solve(mu: float) -> np.ndarray:
        """Depth index of every end minimising route + mu x lost oil (dynamic programme over the chain)."""
        value = mu * loss[0]
        back = np.zeros((2 * m - 1, n_d), int)
        for j in range(2 * m - 1):
            if j % 2 == 0:                                          # along leg j // 2: prefix minimum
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
        k = np.empty(2 * m, int)
        k[-1] = int(np.argmin(value))
        for j in range(2 * m - 2, -1, -1):
            k[j] = back[j, k[j + 1]]
        return k

    def lost(k: np.ndarray) -> float:
        return float(loss[np.arange(2 * m), k].sum())

    def fit(budget: float) -> np.ndarray | None:
        """Depths at the smallest price whose loss fits ``budget`` (None when none does)."""
        lo_mu, hi_mu = 0.0, 1.0
        k_at = solve(hi_mu)
        while lost(k_at) > budget and hi_mu < 1e9:
            hi_mu *= 4.0
            k_at = solve(hi_mu)
        if lost(k_at) > budget:
            return None
        for _ in range(TRIM_BISECTIONS):
            mid = 0.5 * (lo_mu + hi_mu)
            k = solve(mid)
            if lost(k) <= budget:
                hi_mu, k_at = mid, k
            else:
                lo_mu = mid
        return k_at

    def moved(k: np.ndarray) -> SprayLegs:
        xy = np.column_stack([pos_x[np.arange(2 * m), k], y]).reshape(m, 2, 2)
        return SprayLegs(xy[:, 0] @ rot.T, xy[:, 1] @ rot.T, legs.sweep_angle_deg)

    if measure is None:
        k_at = fit(budget_m2)
        return (legs, covered / oil_m2) if k_at is None else (moved(k_at), (covered - lost(k_at)) / oil_m2)
    best: tuple[float, SprayLegs, float] | None = None
    slack = 0.0
    for _ in range(TURN_ITERATIONS):
        k_at = fit(budget_m2 + slack)
        if k_at is None:
            break
        trimmed = moved(k_at)
        fraction = measure(trimmed)
        route = float(leg_lengths_m(trimmed.path_xy()).sum())
        if fraction >= coverage_target and (best is None or route < best[0]):
            best = (route, trimmed, fraction)
        slack += TURN_SLACK_FRACTION * (fraction - coverage_target) * oil_m2
    return (legs, measure(legs)) if best is None else (best[1], best[2])


# ------------------------------------------------------------------ sweep-angle search

def _candidate_angles_deg(geometry: BaseGeometry) -> np.ndarray:
    """A coarse fan of directions in [0, 180) plus the directions of the longest convex-hull edges."""
    hull = shapely.get_coordinates(shapely.convex_hull(geometry))
    d = np.diff(hull, axis=0)
    d = d[np.argsort(-np.hypot(*d.T))[:HULL_EDGES]]
    hull_deg = np.degrees(np.arctan2(d[:, 1], d[:, 0])) % 180.0
    return np.unique(np.round(np.concatenate([np.arange(0.0, 180.0, COARSE_STEP_DEG), hull_deg]), 3))


def _snake_costs(bands: _Bands, n_angles: int, angles_deg: np.ndarray, launch_xy: np.ndarray,
                 profile: VehicleProfile, objective: Objective) -> np.ndarray:
    """Cost of the plain band snake of every angle (launch transits left out): the search's estimate.

    Mission time and route length are evaluated for all angles in one vectorised pass
    (the vehicle rests between two angles' routes); another objective is called per angle.
    """
    key = bands.angle * (bands.band.max() + 2) + bands.band
    rank = np.cumsum(np.concatenate([[True], key[1:] != key[:-1]])) - 1
    visit = rank - rank[np.searchsorted(bands.angle, bands.angle, "left")]
    forward = visit % 2 == 0
    idx = _within_band_reversal(key, forward)
    a = np.column_stack([np.where(forward, bands.lo[idx], bands.hi[idx]), bands.y[idx]])
    b = np.column_stack([np.where(forward, bands.hi[idx], bands.lo[idx]), bands.y[idx]])
    path = np.stack([a, b], 1).reshape(-1, 2)
    last = np.concatenate([bands.angle[1:] != bands.angle[:-1], [True]])  # last leg of its angle
    leg_angle = np.repeat(bands.angle, 2)[:-1]
    jump = np.zeros(len(path) - 1, bool)
    jump[2 * np.flatnonzero(last[:-1]) + 1] = True
    if objective is route_length_objective:
        per_leg = leg_lengths_m(path)
    elif objective is mission_time_objective:
        stops = np.zeros(len(path), bool)
        stops[2 * np.flatnonzero(last) + 1] = True
        stops[np.minimum(2 * np.flatnonzero(last) + 2, len(path) - 1)] = True
        per_leg = leg_times_s(path, profile.cruise_speed_mps, profile.accel_mps2, stops)
    else:
        return _costs_per_angle(a, b, bands.angle, n_angles, angles_deg, launch_xy, profile, objective)
    return np.bincount(leg_angle[~jump], weights=per_leg[~jump], minlength=n_angles)


def _costs_per_angle(a: np.ndarray, b: np.ndarray, angle: np.ndarray, n_angles: int, angles_deg: np.ndarray,
                     launch_xy: np.ndarray, profile: VehicleProfile, objective: Objective) -> np.ndarray:
    """A caller's objective on each angle's snake, back in ENU."""
    out = np.full(n_angles, np.inf)
    for k in range(n_angles):
        sel = angle == k
        rot = _rotation(float(angles_deg[k]))
        out[k] = _tour_cost(a[sel] @ rot.T, b[sel] @ rot.T, launch_xy, profile, objective)
    return out


def _search_geometry(geometry: BaseGeometry, tolerance_m: float) -> BaseGeometry:
    """The outline simplified for the angle search (fast Douglas-Peucker; topology-preserving if that breaks it)."""
    simple = shapely.simplify(geometry, tolerance_m, preserve_topology=False)
    if simple.is_empty or not simple.is_valid or simple.area < 0.9 * geometry.area:
        simple = shapely.simplify(geometry, tolerance_m)
    return geometry if simple.is_empty or not simple.is_valid else simple


def best_sweep_angle_deg(geometry: BaseGeometry, swath_width_m: float, lead_m: float, launch_xy: np.ndarray,
                         profile: VehicleProfile, objective: Objective = mission_time_objective,
                         keep: int = 2, tip_fraction: float = 1.0) -> list[float]:
    """The ``keep`` best sweep angles (at least half a coarse step apart) by snake cost: coarse fan +
    hull edges, then refined around the best two.

    Evaluated on the slick simplified by a tenth of the swath (the final legs use the exact
    outline); on slicks wider than :data:`SEARCH_MAX_BANDS` swaths, with a swath widened to
    that many bands (the ranking of angles, not the legs, comes from it). A ``tip_fraction``
    below 1 ranks the angles by legs measured over the central part of each band only
    (:func:`band_legs`): the estimate of the coverage-target mode, whose legs stop short.
    """
    minx, miny, maxx, maxy = geometry.bounds
    search_swath_m = max(swath_width_m, math.hypot(maxx - minx, maxy - miny) / SEARCH_MAX_BANDS)
    search = _search_geometry(geometry, SEARCH_SIMPLIFY_FRACTION * search_swath_m)
    p, q = _edges(search)

    def costs(angles: np.ndarray) -> np.ndarray:
        bands = _batched_bands(p, q, angles, search_swath_m, lead_m, tip_fraction)
        return _snake_costs(bands, len(angles), angles, launch_xy, profile, objective)

    coarse = _candidate_angles_deg(search)
    coarse_cost = costs(coarse)
    seeds = coarse[np.argsort(coarse_cost)[:2]]
    fine = np.unique(np.concatenate([s + np.arange(-COARSE_STEP_DEG / 2, COARSE_STEP_DEG / 2 + 1e-9,
                                                   REFINE_STEP_DEG) for s in seeds]) % 180.0)
    angles = np.concatenate([coarse, fine])
    ranked = angles[np.argsort(np.concatenate([coarse_cost, costs(fine)]))]
    return _distinct_angles(ranked, keep, COARSE_STEP_DEG / 2)


def _distinct_angles(ranked_deg: np.ndarray, keep: int, min_gap_deg: float) -> list[float]:
    """The first ``keep`` angles of a ranking that are at least ``min_gap_deg`` apart (mod 180)."""
    chosen: list[float] = []
    for a in ranked_deg:
        if all(abs((a - c + 90.0) % 180.0 - 90.0) >= min_gap_deg for c in chosen):
            chosen.append(float(a))
            if len(chosen) == keep:
                break
    return chosen


def _min_width_angle_deg(geometry: BaseGeometry) -> float:
    """Direction of the long side of the minimum rotated rectangle: sweeping along it needs the fewest bands."""
    coords = shapely.get_coordinates(shapely.minimum_rotated_rectangle(geometry))
    d = np.diff(coords, axis=0)
    if len(d) == 0:
        return 0.0
    longest = d[int(np.argmax(np.hypot(*d.T)))]
    return float(np.degrees(np.arctan2(longest[1], longest[0])) % 180.0)


def _extend(legs: SprayLegs, lead_m: float, turns: np.ndarray | None = None) -> SprayLegs:
    """The legs lengthened by ``lead_m`` at both ends (the lead-in and lead-out), except at the
    ends joined by a sprayed transit (``turns``, one flag per transit): the sprayer stays on there."""
    if lead_m == 0.0 or len(legs) == 0:
        return legs
    d = legs.ends - legs.starts
    unit = d / np.maximum(np.hypot(*d.T), 1e-12)[:, None]
    lead_in = np.full(len(legs), float(lead_m))
    lead_out = lead_in.copy()
    if turns is not None:
        lead_out[:-1][turns] = 0.0
        lead_in[1:][turns] = 0.0
    return SprayLegs(legs.starts - lead_in[:, None] * unit, legs.ends + lead_out[:, None] * unit,
                     legs.sweep_angle_deg)


def sprayable_turns(geometry: BaseGeometry, legs: SprayLegs, swath_width_m: float) -> np.ndarray:
    """Transits (one flag each, flight order) the sprayer may stay on along: between legs of
    adjacent bands, the transit nowhere farther than L/2 from oil (a turn at a tip of the
    slick, not a hop across a hole, a bay or open water)."""
    if len(legs) < 2:
        return np.zeros(0, bool)
    rot = _rotation(legs.sweep_angle_deg)
    y = (legs.starts @ rot)[:, 1]
    dy = np.abs(np.diff(y))
    adjacent = (dy > 0.5 * swath_width_m) & (dy < (1.0 + 1e-6) * swath_width_m)
    near = shapely.buffer(geometry, swath_width_m / 2.0 + 1e-6)
    shapely.prepare(near)
    hops = shapely.linestrings(np.stack([legs.ends[:-1], legs.starts[1:]], axis=1))
    return adjacent & shapely.covers(near, hops)


def with_turns(legs: SprayLegs, turns: np.ndarray) -> SprayLegs:
    """The legs with every flagged transit made a spray leg of its own (the sprayer stays on from
    one leg through the transit into the next; the mission then switches it only at the ends)."""
    turns = np.asarray(turns, bool)
    if not turns.any():
        return legs
    starts, ends = [legs.starts[:1]], [legs.ends[:1]]
    for i in range(1, len(legs)):
        if turns[i - 1]:
            starts.append(legs.ends[i - 1 : i])
            ends.append(legs.starts[i : i + 1])
        starts.append(legs.starts[i : i + 1])
        ends.append(legs.ends[i : i + 1])
    return SprayLegs(np.concatenate(starts), np.concatenate(ends), legs.sweep_angle_deg)


def covered_fraction(geometry: BaseGeometry, legs: SprayLegs, swath_width_m: float) -> float:
    """Fraction of the oil under the legs' footprints (strips and turn wedges, :func:`swath_union`)."""
    return covered_area_m2(geometry, swath_union(legs, swath_width_m)) / float(geometry.area)


def _with_sprayed_turns(geom: MultiPolygon, legs: SprayLegs, swath_width_m: float, lead: float,
                        coverage_target: float) -> SprayLegs | None:
    """Trim ordered (untrimmed) legs keeping the sprayer on through the turns at the slick's tips.

    The trimming counts the turn disks (:func:`trim_legs` with ``turns``) and each result is
    measured exactly (strips of the legs and of the sprayed transits, turn wedges). Returns the
    legs with their sprayed transits, or None when no grid reaches the target this way.
    """
    turns = sprayable_turns(geom, legs, swath_width_m)
    if not turns.any():
        return None

    def flown(trimmed: SprayLegs) -> SprayLegs:
        return with_turns(_extend(trimmed, lead, turns), turns)

    trimmed, fraction = trim_legs(geom, legs, swath_width_m, coverage_target, turns=turns,
                                  measure=lambda t: covered_fraction(geom, flown(t), swath_width_m))
    return flown(trimmed) if fraction >= coverage_target else None


def _target_candidates(geom: MultiPolygon, swath_width_m: float, lead: float, launch: np.ndarray,
                       profile: VehicleProfile, sweep_angle_deg: float | None, objective: Objective,
                       coverage_target: float, spray_turns: bool = True) -> list[tuple[float, SprayLegs]]:
    """(cost, ordered legs) of the coverage-target mode: legs trimmed down to ``coverage_target``.

    Angles: along the long side of the minimum rotated rectangle (the fewest bands), the
    best of the usual ranking and the :data:`TARGET_ANGLES` best of a ranking on legs
    measured over the central quarter of each band (closer to trimmed legs). For each, the band grid is
    placed in :data:`TARGET_PHASES` positions, with the fewest bands covering the
    extent and with one band less (its uncovered slivers count against the target);
    each grid's legs are ordered, then trimmed (:func:`trim_legs`) on the exact outline,
    then given their lead. With ``spray_turns`` the :data:`TURN_CANDIDATES` best grids are
    trimmed again with the sprayer kept on through the turns at the slick's tips
    (:func:`_with_sprayed_turns`). Grids that cannot reach the target are dropped; if none
    can, the full-coverage grid is kept.
    """
    if sweep_angle_deg is not None:
        angles = [float(sweep_angle_deg)]
    else:
        trimmed = best_sweep_angle_deg(geom, swath_width_m, 0.0, launch, profile, objective,
                                       keep=TARGET_ANGLES, tip_fraction=0.25)
        full = best_sweep_angle_deg(geom, swath_width_m, 0.0, launch, profile, objective, keep=1)
        angles = _distinct_angles(np.array([_min_width_angle_deg(geom), *trimmed, *full]), TARGET_ANGLES + 2,
                                  REFINE_STEP_DEG / 2)
    out: list[tuple[float, SprayLegs]] = []
    fallback: list[tuple[float, SprayLegs]] = []
    untrimmed: list[tuple[float, SprayLegs]] = []
    for i, angle in enumerate(angles):
        for fewer in (0, 1):
            for phase in TARGET_PHASES:
                band, s, e = band_legs(geom, angle, swath_width_m, 0.0, fewer=fewer, phase=phase)
                if len(band) > EXTRA_CANDIDATE_MAX_LEGS and (i > 0 or phase != 0.5):
                    continue  # a big slick: one angle, centred grids only
                a, b, _ = order_legs(band, s, e, angle, launch, profile, objective)
                ordered = SprayLegs(a, b, angle % 180.0)
                legs, covered = trim_legs(geom, ordered, swath_width_m, coverage_target)
                legs = _extend(legs, lead)
                cost = _tour_cost(legs.starts, legs.ends, launch, profile, objective)
                if covered >= coverage_target:
                    out.append((cost, legs))
                    untrimmed.append((cost, ordered))
                elif fewer == 0 and phase == 0.5:
                    fallback.append((cost, legs))
    if spray_turns:  # the best few grids again, the sprayer on through the turns at the tips
        for _, ordered in sorted(untrimmed, key=lambda c: c[0])[:TURN_CANDIDATES]:
            legs = _with_sprayed_turns(geom, ordered, swath_width_m, lead, coverage_target)
            if legs is not None:
                out.append((_tour_cost(legs.starts, legs.ends, launch, profile, objective), legs))
    return out or fallback


def boustrophedon_coverage(spill_geometry: BaseGeometry, swath_width_m: float, altitude_m: float,
                           launch_enu: tuple[float, float] = (0.0, 0.0), profile: VehicleProfile = STORK_I,
                           lead_m: float | None = None, sweep_angle_deg: float | None = None,
                           objective: Objective = mission_time_objective) -> list[LineString]:
    """Exact boustrophedon spray legs (3-D at ``altitude_m``) in flight order; see the module docstring."""
    return boustrophedon_legs(spill_geometry, swath_width_m, launch_enu, profile, lead_m,
                              sweep_angle_deg, objective).lines(altitude_m)


def boustrophedon_legs(spill_geometry: BaseGeometry, swath_width_m: float,
                       launch_enu: tuple[float, float] = (0.0, 0.0), profile: VehicleProfile = STORK_I,
                       lead_m: float | None = None, sweep_angle_deg: float | None = None,
                       objective: Objective = mission_time_objective,
                       band_origin_m: float | None = None, coverage_target: float = 1.0,
                       spray_turns: bool = True) -> SprayLegs:
    """:func:`boustrophedon_coverage` as :class:`SprayLegs`: the cheapest of the best angles, exact geometry.

    ``objective`` is the cost minimised (default mission time; :func:`route_length_objective`
    for route length as Fields2Cover reports it). ``band_origin_m`` aligns the bands to
    a band edge at that sweep-frame height (used to split a slick between UAVs).
    ``coverage_target`` < 1 lets the legs stop short of the extent down to that covered
    fraction of the oil (:func:`trim_legs`; not with ``band_origin_m``), the sprayer kept on
    through the turns at the tips unless ``spray_turns`` is False.
    """
    candidates = boustrophedon_candidates(spill_geometry, swath_width_m, launch_enu, profile, lead_m,
                                          sweep_angle_deg, objective, band_origin_m, coverage_target, spray_turns)
    return min(candidates, key=lambda c: c[0])[1]


def boustrophedon_candidates(spill_geometry: BaseGeometry, swath_width_m: float,
                             launch_enu: tuple[float, float] = (0.0, 0.0), profile: VehicleProfile = STORK_I,
                             lead_m: float | None = None, sweep_angle_deg: float | None = None,
                             objective: Objective = mission_time_objective,
                             band_origin_m: float | None = None,
                             coverage_target: float = 1.0, spray_turns: bool = True) -> list[tuple[float, SprayLegs]]:
    """(cost, ordered legs) at each of the best-ranked sweep angles (one when the angle is given).

    With ``coverage_target`` < 1, those of the coverage-target mode (:func:`_target_candidates`) come
    first; the full-coverage ones follow (they meet any target), so the mode is never worse.
    """
    geom = check_coverage_inputs(spill_geometry, swath_width_m)
    lead = LEAD_FRACTION * swath_width_m if lead_m is None else float(lead_m)
    launch = np.asarray(launch_enu, dtype=float)
    if not (isinstance(coverage_target, (int, float)) and 0.0 < coverage_target <= 1.0):
        raise InputError(f"coverage target {coverage_target!r} is not a fraction in (0, 1]; give e.g. 0.995")
    target = (_target_candidates(geom, swath_width_m, lead, launch, profile, sweep_angle_deg, objective,
                                 float(coverage_target), spray_turns)
              if coverage_target < 1.0 and band_origin_m is None else [])
    angles = ([float(sweep_angle_deg)] if sweep_angle_deg is not None
              else best_sweep_angle_deg(geom, swath_width_m, lead, launch, profile, objective, keep=CELL_CANDIDATES))
    out: list[tuple[float, SprayLegs]] = []
    for i, (angle, (band, s, e)) in enumerate(zip(angles, band_legs_many(geom, list(angles), swath_width_m, lead,
                                                                         band_origin_m))):
        if i >= SNAKE_CANDIDATES and (len(band) > EXTRA_CANDIDATE_MAX_LEGS
                                      or len(band) < (1.0 + CELL_SPLIT_FRACTION) * len(np.unique(band))):
            continue  # a big slick, or (nearly) one leg per band: the snake ranking of the search holds
        a, b, cost = order_legs(band, s, e, angle, launch, profile, objective)
        out.append((cost, SprayLegs(a, b, angle % 180.0)))
    return target + out  # the full-coverage plans also meet any target


def swath_union(legs: SprayLegs, swath_width_m: float) -> BaseGeometry:
    """Union of the legs' sprayed footprints (:func:`~groundstation.planning.metrics.spray_footprints`).

    The strips of legs parallel to the sweep are built in the sweep frame: there they are
    axis-aligned rectangles whose shared band edges are the very same floats (bands snapped
    to one grid), which floating-point overlay unions robustly and fast; the union is
    rotated back to ENU. Sprayed transits (not parallel) and turn wedges are added to it.
    """
    if len(legs) == 0:
        return MultiPolygon()
    rot = _rotation(legs.sweep_angle_deg)
    a, b = legs.starts @ rot, legs.ends @ rot
    parallel = np.abs(b[:, 1] - a[:, 1]) <= 1e-9 * np.maximum(np.abs(b[:, 0] - a[:, 0]), 1.0)
    extra = strip_polygons(legs.starts[~parallel], legs.ends[~parallel], swath_width_m)
    extra += turn_wedges(legs.starts, legs.ends, swath_width_m)
    if extra:  # sprayed transits and turns: the parallel strips' union, then the rest
        bands = swath_union(SprayLegs(legs.starts[parallel], legs.ends[parallel], legs.sweep_angle_deg),
                            swath_width_m)
        extra_union = shapely.union_all(np.asarray(extra, dtype=object))
        try:
            return shapely.union(bands, extra_union)
        except shapely.errors.GEOSException:  # float overlay failed: snap-rounded (see metrics.OVERLAY_GRID_M)
            return shapely.union(bands, extra_union, grid_size=OVERLAY_GRID_M)
    y0 = a[0, 1] - swath_width_m / 2.0
    k = np.round((a[:, 1] - y0 - swath_width_m / 2.0) / swath_width_m).astype(int)
    lo, hi = np.minimum(a[:, 0], b[:, 0]), np.maximum(a[:, 0], b[:, 0])
    y_lo, y_hi = y0 + swath_width_m * k, y0 + swath_width_m * (k + 1)
    rects = shapely.box(lo, y_lo, hi, y_hi)
    union = shapely.union_all(rects)
    return shapely.transform(union, lambda xy: xy @ rot.T)


def _layers_legs(geometry: BaseGeometry, swath_width_m: float) -> SprayLegs:
    lines = layers_coverage(geometry, swath_width_m, 0.0)
    xy = shapely.get_coordinates(np.asarray(lines, dtype=object)).reshape(-1, 2, 2)
    return SprayLegs(xy[:, 0], xy[:, 1], 0.0)


def plan_coverage(spill: Spill, uav: VehicleProfile, params: CoverageParams,
                  launch_enu: tuple[float, float]) -> CoveragePlan:
    """Plan one UAV's spray coverage of the whole spill, split into sorties (:mod:`.team`).

    Boustrophedon: of the candidate angles, the one whose sorties fly in the least time.
    """
    from groundstation.planning.team import plan_from_legs, sortie_pieces

    swath = params.swath_m
    if params.method == "layers":
        return plan_from_legs(spill.geometry, _layers_legs(spill.geometry, swath), uav, params, launch_enu)
    if params.method != "boustrophedon":
        raise InputError(f"unknown UAV coverage method {params.method!r}; use 'layers' or 'boustrophedon'")
    candidates = boustrophedon_candidates(spill.geometry, swath, launch_enu, uav, params.lead_m,
                                          params.sweep_angle_deg,
                                          coverage_target=params.coverage_target)
    timed = [(sortie_pieces(legs, uav, params, launch_enu), legs) for _, legs in candidates]
    (pieces, _), legs = min(timed, key=lambda c: c[0][1])
    return plan_from_legs(spill.geometry, legs, uav, params, launch_enu, pieces=pieces)


__all__ = ["SprayLegs", "Objective", "mission_time_objective", "route_length_objective", "layers_coverage", "boustrophedon_coverage", "boustrophedon_legs",
           "boustrophedon_candidates", "plan_coverage",
           "band_legs", "order_legs", "trim_legs", "swath_union", "sprayable_turns", "with_turns", "covered_fraction", "boustrophedon_cells", "two_opt", "best_sweep_angle_deg", "check_coverage_inputs"]
