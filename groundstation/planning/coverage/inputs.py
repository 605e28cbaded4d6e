"""The check of a slick and a swath width before any coverage stage runs (pure)."""

from __future__ import annotations

import math

import numpy as np
import shapely
from shapely.geometry import MultiPolygon
from shapely.geometry.base import BaseGeometry

from groundstation.errors import GeometryError, InputError, PlanningError
from groundstation.planning.metrics import as_multipolygon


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
