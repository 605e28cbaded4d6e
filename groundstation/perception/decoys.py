"""Step 6 of the detector: the decoy rules that tell a slick from glint, foam, a thin streak, a vessel,
shading or a bright patch (see :mod:`groundstation.perception.detect` for their order)."""

from __future__ import annotations

import cv2
import numpy as np

from groundstation.perception.blobs import Blob
from groundstation.perception.outlines import Rings
from groundstation.perception.params import DetectorParams


def _shape(rings: Rings) -> tuple[float, float, float, float]:
    """(solidity, rectangularity, mean width px, elongation) of a working-pixel outline (holes count for the width)."""
    ext, holes = rings
    pts = ext.astype(np.float32).reshape(-1, 1, 2)
    area = max(cv2.contourArea(pts), 1e-9)
    solidity = area / max(cv2.contourArea(cv2.convexHull(pts)), 1e-9)
    (_, _), (rw, rh), _ = cv2.minAreaRect(pts)
    rectangularity = area / max(rw * rh, 1e-9)
    hole_pts = [h.astype(np.float32).reshape(-1, 1, 2) for h in holes]
    net_area = area - sum(cv2.contourArea(h) for h in hole_pts)
    perimeter = cv2.arcLength(pts, True) + sum(cv2.arcLength(h, True) for h in hole_pts)
    elongation = max(rw, rh) / max(min(rw, rh), 1.0)
    return solidity, rectangularity, 2.0 * max(net_area, 0.0) / max(perimeter, 1e-9), elongation


def classify(blob: Blob, rings: Rings, params: DetectorParams, frame_area: float, oil_side: bool,
             px_area_m2: float | None = None) -> tuple[str, str]:
    """('slick', '') or (decoy kind, reason). ``px_area_m2``: sea area of one working pixel when the pose is
    known; a region larger than ``vessel_max_area_m2`` is then never a vessel, however compact and dark."""
    frac = blob.area / frame_area
    hull_sized = frac <= params.vessel_max_area_frac and (
        px_area_m2 is None or blob.area * px_area_m2 <= params.vessel_max_area_m2)
    solidity, rect, width, elongation = _shape(rings)
    if not oil_side:
        return _classify_bright_decoy(blob, params, frac, (solidity, rect, width, elongation), hull_sized)
    if blob.saturated >= 0.2 and frac <= params.glint_max_area_frac * 4:
        return "glint", f"glint: small ({frac:.2%} of frame) and saturated ({blob.saturated:.0%} of pixels)"
    if params.foam_max_width_px is not None and width <= params.foam_max_width_px:
        kind = "thin" if oil_side else "foam"
        return kind, f"{kind}: thin/fragmented (mean width {width:.1f} px <= {params.foam_max_width_px})"
    if (hull_sized and solidity >= params.vessel_min_solidity
            and abs(blob.peak) >= params.vessel_min_contrast):
        return "vessel", (f"vessel: compact ({frac:.2%} of frame), solid (solidity {solidity:.2f}, "
                          f"rectangularity {rect:.2f}), high contrast (peak {abs(blob.peak):.2f})")
    if hull_sized and blob.bright_in_hull(rings[0]) >= 0.08:
        return "vessel", (f"vessel: compact ({frac:.2%} of frame) hull around a bright superstructure "
                          f"({blob.bright_in_hull(rings[0]):.0%} of its convex hull)")
    if oil_side and blob.edge_step < params.min_edge_step * max(abs(blob.contrast), 1e-9):
        return "shading", (f"shading: soft edges (step {blob.edge_step:.3f} across the outline for contrast "
                           f"{blob.contrast:.3f}), not a film boundary")
    return "slick", ""


def _classify_bright_decoy(blob: Blob, params: DetectorParams, frac: float,
                           shape: tuple[float, float, float, float], hull_sized: bool) -> tuple[str, str]:
    """Opposite-polarity blobs (never oil): glint specks, foam streaks, white hulls, or some other patch."""
    solidity, rect, width, elongation = shape
    small = frac < 2.0 * params.glint_max_area_frac  # too small to be a hull: a speck or a streak
    if blob.saturated >= 0.2 or (small and elongation < 2.0):
        return "glint", (f"glint: small ({frac:.3%} of frame), specular "
                         f"({blob.saturated:.0%} of pixels saturated)")
    if (params.foam_max_width_px is not None and width <= params.foam_max_width_px) or solidity < 0.8 \
            or (small and elongation >= 2.0):
        return "foam", (f"foam: thin, streaky or fragmented (mean width {width:.1f} px, elongation "
                        f"{elongation:.1f}, solidity {solidity:.2f})")
    if hull_sized and solidity >= 0.85 and rect >= 0.7:
        return "vessel", (f"vessel: compact ({frac:.2%} of frame), solid (solidity {solidity:.2f}), "
                          f"rectangular ({rect:.2f}), bright hull or deck")
    return "patch", f"brighter than the sea, so not oil in this polarity (contrast {blob.contrast:+.2f})"
