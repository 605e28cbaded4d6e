"""Swath bands and their spray legs (pure): the sweep frame, the band grid, exact scanline extents.

Per band of width L, the slick's extent inside it (every boundary edge clipped to the band)
gives the boustrophedon's unordered legs; :func:`swath_union` is their sprayed footprint.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import shapely
from shapely.geometry import MultiPolygon
from shapely.geometry.base import BaseGeometry

from groundstation.planning.coverage.legs import SprayLegs
from groundstation.planning.metrics import OVERLAY_GRID_M, strip_polygons, turn_wedges


def sweep_rotation(angle_deg: float) -> np.ndarray:
    """2x2 matrix rotating ENU by -angle (sweep direction -> +x) when applied as xy @ R."""
    c, s = math.cos(math.radians(angle_deg)), math.sin(math.radians(angle_deg))
    return np.array([[c, -s], [s, c]])


def boundary_edges(geometry: BaseGeometry) -> tuple[np.ndarray, np.ndarray]:
    """(E, 2) start and end points of every boundary edge (shells and holes of every part)."""
    rings = shapely.get_rings(shapely.get_parts(geometry))
    coords, ring_index = shapely.get_coordinates(rings, return_index=True)
    same_ring = ring_index[:-1] == ring_index[1:]
    return coords[:-1][same_ring], coords[1:][same_ring]


def band_grid(ymin: np.ndarray, ymax: np.ndarray, swath_width_m: float,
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


def band_edges(ymin: float, ymax: float, swath_width_m: float, origin_m: float | None = None) -> np.ndarray:
    """Edges of the bands of :func:`band_grid` covering [ymin, ymax]."""
    n, first = band_grid(np.array([ymin]), np.array([ymax]), swath_width_m, origin_m)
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
class BandIntervals:
    """Merged spray intervals of several sweep angles at once, in each angle's sweep frame.

    Leg i lies in band ``band[i]`` (counted within its angle ``angle[i]``) at sweep-frame
    height ``y[i]``, from x = ``lo[i]`` to ``hi[i]``; legs are sorted by angle, band, x.
    """

    angle: np.ndarray
    band: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    y: np.ndarray


def batched_bands(p: np.ndarray, q: np.ndarray, angles_deg: np.ndarray, swath_width_m: float, lead_m: float,
                  tip_fraction: float = 1.0, band_origin_m: float | None = None, fewer: int = 0,
                  phase: float = 0.5) -> BandIntervals:
    """Band intervals of the edges p -> q for every angle in one vectorised pass.

    Each angle's sweep-frame heights are shifted by its own offset so that all angles'
    band edges form one increasing array; every scanline step then runs once for all.
    """
    rad = np.radians(np.asarray(angles_deg, float))[:, None]
    c, s = np.cos(rad), np.sin(rad)
    px, qx = p[:, 0] * c + p[:, 1] * s, q[:, 0] * c + q[:, 1] * s          # (K, E)
    py, qy = -p[:, 0] * s + p[:, 1] * c, -q[:, 0] * s + q[:, 1] * c
    ymin, ymax = np.minimum(py, qy).min(axis=1), np.maximum(py, qy).max(axis=1)
    n, first = band_grid(ymin, ymax, swath_width_m, band_origin_m, fewer, phase)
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
    return BandIntervals(angle[band], local[band], lo, hi, centre[band])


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
    ``phase`` shift or thin the centred grid (see :func:`band_grid`).
    """
    p, q = boundary_edges(geometry)
    bands = batched_bands(p, q, np.array([sweep_angle_deg]), swath_width_m, lead_m, tip_fraction, band_origin_m,
                          fewer, phase)
    rot = sweep_rotation(sweep_angle_deg)
    starts = np.column_stack([bands.lo, bands.y]) @ rot.T
    ends = np.column_stack([bands.hi, bands.y]) @ rot.T
    return bands.band, starts, ends


def band_legs_many(geometry: BaseGeometry, angles_deg: list[float], swath_width_m: float, lead_m: float,
                   band_origin_m: float | None = None) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """:func:`band_legs` at several sweep angles in one vectorised pass (one (band, starts, ends) per angle)."""
    p, q = boundary_edges(geometry)
    angles = np.asarray(angles_deg, float)
    bands = batched_bands(p, q, angles, swath_width_m, lead_m, 1.0, band_origin_m)
    out = []
    for k, angle in enumerate(angles):
        sel = bands.angle == k
        rot = sweep_rotation(float(angle))
        out.append((bands.band[sel], np.column_stack([bands.lo[sel], bands.y[sel]]) @ rot.T,
                    np.column_stack([bands.hi[sel], bands.y[sel]]) @ rot.T))
    return out


def swath_union(legs: SprayLegs, swath_width_m: float) -> BaseGeometry:
    """Union of the legs' sprayed footprints (:func:`~groundstation.planning.metrics.spray_footprints`).

    The strips of legs parallel to the sweep are built in the sweep frame: there they are
    axis-aligned rectangles whose shared band edges are the very same floats (bands snapped
    to one grid), which floating-point overlay unions robustly and fast; the union is
    rotated back to ENU. Sprayed transits (not parallel) and turn wedges are added to it.
    """
    if len(legs) == 0:
        return MultiPolygon()
    rot = sweep_rotation(legs.sweep_angle_deg)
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
