"""The check of a slick and a swath width before any coverage stage runs (pure)."""

from __future__ import annotations

import math

import numpy as np
import shapely
from shapely.geometry import MultiPolygon
from shapely.geometry.base import BaseGeometry

from groundstation.errors import GeometryError, InputError
from groundstation.planning.metrics import as_multipolygon


def check_coverage_inputs(geometry: BaseGeometry, swath_width_m: float) -> MultiPolygon:
    """The slick as a MultiPolygon, or an error saying what is wrong with it or with the swath.

    A slick narrower than the swath is not refused: one pass along it covers it.
    """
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
    return as_multipolygon(geometry)

