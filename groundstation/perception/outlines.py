"""Step 5 of the detector, outlines: a blob's contours with holes (working pixels), simplified, then
grown half a pixel onto the pixels' edges and scaled to full-resolution pixel coordinates."""

from __future__ import annotations

import cv2
import numpy as np
import shapely
from shapely.geometry import Polygon
from shapely.geometry.polygon import orient

from groundstation.perception.blobs import Blob


Rings = tuple[np.ndarray, list[np.ndarray]]  # exterior (N, 2) and holes, working pixels


def component_polygons(labels: np.ndarray, blob: Blob, min_hole_px: float, simplify_px: float) -> list[Rings]:
    """The blob's outline(s) with holes, in working pixel coordinates (pixel centres)."""
    x, y, w, h = blob.bbox
    roi = (labels[y:y + h, x:x + w] == blob.label).astype(np.uint8)
    roi = cv2.copyMakeBorder(roi, 1, 1, 1, 1, cv2.BORDER_CONSTANT, value=0)
    contours, hierarchy = cv2.findContours(roi, cv2.RETR_CCOMP, cv2.CHAIN_APPROX_SIMPLE)
    if hierarchy is None:
        return []
    hier = hierarchy[0]
    offset = np.array([x - 1, y - 1], np.float64)

    def ring(c: np.ndarray) -> np.ndarray:
        approx = cv2.approxPolyDP(c, simplify_px, True) if simplify_px > 0 else c
        return approx.reshape(-1, 2).astype(np.float64) + offset

    polys = []
    for i, c in enumerate(contours):
        if hier[i][3] != -1 or len(c) < 3:
            continue
        holes = []
        child = hier[i][2]
        while child != -1:
            if cv2.contourArea(contours[child]) >= min_hole_px and len(contours[child]) >= 3:
                holes.append(ring(contours[child]))
            child = hier[child][0]
        ext = ring(c)
        if len(ext) >= 3:
            polys.append((ext, [hh for hh in holes if len(hh) >= 3]))
    return polys


def _offset_ring(ring: np.ndarray, distance_px: float) -> np.ndarray:
    """The ring moved ``distance_px`` outward (away from the area it encloses), mitred, limit 2x."""
    nxt = np.roll(ring, -1, axis=0)
    twice_area = float(np.sum(ring[:, 0] * nxt[:, 1] - nxt[:, 0] * ring[:, 1]))
    edge = nxt - ring
    normal = np.column_stack((edge[:, 1], -edge[:, 0]))
    normal /= np.maximum(np.hypot(normal[:, 0], normal[:, 1]), 1e-12)[:, None]
    if twice_area < 0:
        normal = -normal
    bisector = normal + np.roll(normal, 1, axis=0)
    bisector /= np.maximum(np.hypot(bisector[:, 0], bisector[:, 1]), 1e-12)[:, None]
    cos_half = np.maximum(np.sum(bisector * normal, axis=1), 0.5)
    return ring + bisector * (distance_px / cos_half)[:, None]


def to_full(rings: Rings, sx: float, sy: float, grow: bool) -> Polygon:
    """Working-pixel outline (on pixel centres) -> full-resolution polygon; ``grow`` by half a pixel
    first so the outline lies on the pixels' edges (slicks, where the area matters)."""
    ext, holes = rings
    if grow:
        ext = _offset_ring(ext, 0.5)
        holes = [_offset_ring(h, -0.5) for h in holes]  # the oil grows into its holes
    scale = np.array([sx, sy])
    poly = Polygon((ext + 0.5) * scale - 0.5, [(h + 0.5) * scale - 0.5 for h in holes])
    if grow and not poly.is_valid:
        fixed = shapely.make_valid(poly)
        polys = [g for g in getattr(fixed, "geoms", [fixed]) if isinstance(g, Polygon)]
        poly = max(polys, key=lambda g: g.area) if polys else Polygon()
    return orient(poly, 1.0) if grow else poly
