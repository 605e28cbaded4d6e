"""The thesis' layers coverage (section 4.2, pure): the baseline zig-zag of layers of width L along Y."""

from __future__ import annotations

import numpy as np
import shapely
from shapely.geometry import LineString
from shapely.geometry.base import BaseGeometry

from groundstation.planning.coverage.inputs import check_coverage_inputs
from groundstation.planning.coverage.legs import SprayLegs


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


def layers_legs(geometry: BaseGeometry, swath_width_m: float) -> SprayLegs:
    lines = layers_coverage(geometry, swath_width_m, 0.0)
    xy = shapely.get_coordinates(np.asarray(lines, dtype=object)).reshape(-1, 2, 2)
    return SprayLegs(xy[:, 0], xy[:, 1], 0.0)
