"""Checks of a slick outline in WGS84 before it enters the local frame (pure: polygons in, errors out).

:func:`validate_wgs84` refuses, each with one sentence saying what to do: no polygon, NaN or
out-of-range coordinates, rings of fewer than 3 points, more than :data:`MAX_VERTICES`, a ring
across the antimeridian that is not split there (RFC 7946 section 3.1.9), an absurd area; and it
repairs self-intersections (with a warning). :func:`_join_at_antimeridian` joins the parts of a
split slick again once they are in metres.
"""

from __future__ import annotations

import warnings

import numpy as np
import shapely
from shapely.geometry import MultiPolygon, Polygon
from shapely.geometry.base import BaseGeometry

from groundstation.errors import GeometryError
from groundstation.geo import geodesic_area_m2

#: Slicks larger than this are refused (a typo in units, or the wrong file).
MAX_AREA_M2 = 10_000e6
#: Slicks smaller than this are refused (degenerate or in the wrong units).
MIN_AREA_M2 = 1.0
#: Vertex budget of one slick (all rings): a detailed SAR outline has a few thousand; more is a mistake
#: or an attack, and every planner stage is at least linear in it.
MAX_VERTICES = 100_000


def _join_at_antimeridian(geom_enu: MultiPolygon) -> MultiPolygon:
    """The parts of a slick split at 180 degrees joined again in the local frame (the cut edges coincide
    there up to rounding: snapped to a millimetre grid, they merge)."""
    return _as_multipolygon(shapely.union_all(shapely.set_precision(list(geom_enu.geoms), 1e-3)))


def validate_wgs84(polygons: list[Polygon], label: str) -> MultiPolygon:
    """One valid lon/lat MultiPolygon from ``polygons``, or a one-line :class:`GeometryError`."""
    if not polygons or all(p.is_empty for p in polygons):
        raise GeometryError(f"{label}: no polygon found; the file must hold at least one slick polygon")
    coords = np.concatenate([shapely.get_coordinates(p) for p in polygons])
    _check_vertex_budget(len(coords), label)
    _check_coordinates(coords, label)
    for polygon in polygons:
        for ring in (polygon.exterior, *polygon.interiors):
            _check_ring(np.asarray(ring.coords), label)
            _check_not_across_antimeridian(np.asarray(ring.coords), label)
    geom = _repair(MultiPolygon([p for p in polygons if not p.is_empty]), label)
    _check_area(geodesic_area_m2(geom), label)
    return geom


# ----------------------------------------------------------------------------- validation


def _check_coordinates(coords: np.ndarray, label: str) -> None:
    if coords.size == 0:
        raise GeometryError(f"{label}: the polygon has no coordinates; give at least 3 distinct points")
    if not np.all(np.isfinite(coords)):
        raise GeometryError(f"{label}: coordinates contain NaN or infinity; fix or remove those vertices")
    lon, lat = coords[:, 0], coords[:, 1]
    if np.any(np.abs(lat) > 90.0) or np.any(np.abs(lon) > 180.0):
        raise GeometryError(
            f"{label}: coordinates out of range (lon {lon.min():.6g}..{lon.max():.6g}, lat {lat.min():.6g}..{lat.max():.6g}); "
            "give WGS84 lon/lat degrees, or a shapefile with its .prj")


def _check_vertex_budget(count: int, label: str) -> None:
    if count > MAX_VERTICES:
        raise GeometryError(f"{label}: the outline has {count:,} vertices, more than the {MAX_VERTICES:,} allowed; "
                            "simplify it first (e.g. to 1 m tolerance in QGIS: Vector > Geometry > Simplify)")


def _check_not_across_antimeridian(ring: np.ndarray, label: str) -> None:
    """A ring whose consecutive vertices jump by more than 180 degrees of longitude crosses the antimeridian
    unsplit: read as written it would go the long way round the globe."""
    if len(ring) > 1 and np.any(np.abs(np.diff(ring[:, 0])) > 180.0):
        raise GeometryError(f"{label}: a ring crosses the antimeridian (180 degrees longitude) without being split "
                            "there; split it into a MultiPolygon at 180 degrees, as RFC 7946 section 3.1.9 asks")


def _repair(geom: MultiPolygon, label: str) -> MultiPolygon:
    if geom.is_valid:
        return geom
    reason = shapely.is_valid_reason(geom)
    # each part repaired on its own, then unioned: overlapping parts (two detections of one slick)
    # keep their overlap instead of make_valid's even-odd holes
    repaired = _union_overlapping([q for p in geom.geoms for q in _as_multipolygon(
        p if p.is_valid else shapely.make_valid(p)).geoms])
    if repaired.is_empty or repaired.area <= 0.0:
        raise GeometryError(f"{label}: invalid polygon ({reason}) with no area left after repair; redraw the outline")
    warnings.warn(f"{label}: invalid polygon ({reason}) repaired with shapely make_valid (overlapping parts "
                  "merged); check the outline",
                  stacklevel=3)
    return repaired


def _union_overlapping(parts: list[Polygon]) -> MultiPolygon:
    """The union of ``parts``, computed only within each group of parts that touch (an STRtree finds them):
    on a big multi-record outline most parts stand alone, and one union of everything costs seconds."""
    if not parts:
        return MultiPolygon()
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    array = np.asarray(parts, dtype=object)
    a, b = shapely.STRtree(array).query(array, predicate="intersects")
    _, group = connected_components(coo_matrix((np.ones(len(a)), (a, b)), shape=(len(array), len(array))),
                                    directed=False)
    merged: list[Polygon] = []
    for g in np.unique(group):
        members = array[group == g]
        merged.extend(_as_multipolygon(members[0] if len(members) == 1 else shapely.union_all(members)).geoms)
    return MultiPolygon(merged)


def _check_area(area_m2: float, label: str) -> None:
    if area_m2 > MAX_AREA_M2:
        raise GeometryError(f"{label}: slick area {area_m2 / 1e6:,.0f} km2 is larger than {MAX_AREA_M2 / 1e6:,.0f} km2; "
                            "check the coordinates (swapped lat/lon, wrong units or CRS)")
    if area_m2 < MIN_AREA_M2:
        raise GeometryError(f"{label}: slick area {area_m2:.3g} m2 is below {MIN_AREA_M2:g} m2; "
                            "check the coordinates (degenerate polygon or wrong units)")


def _as_multipolygon(geom: BaseGeometry) -> MultiPolygon:
    """Keep only the polygonal parts of ``geom`` as one MultiPolygon."""
    if isinstance(geom, MultiPolygon):
        return geom
    if isinstance(geom, Polygon):
        return MultiPolygon([geom]) if not geom.is_empty else MultiPolygon()
    parts = [p for g in getattr(geom, "geoms", []) for p in _as_multipolygon(g).geoms]
    return MultiPolygon(parts)


def _check_ring(ring: np.ndarray, label: str) -> None:
    if len(np.unique(ring[:, :2], axis=0)) < 3:
        raise GeometryError(f"{label}: a polygon ring has fewer than 3 distinct points; redraw the outline")
