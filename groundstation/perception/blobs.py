"""Step 5 of the detector, connected components: each blob with its contrast, and the costlier
statistics (peak, edge step, bright superstructure) computed only when a decoy rule asks."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property

import cv2
import numpy as np

from groundstation.perception.params import DetectorParams


@dataclass
class Blob:
    """One connected component; the costlier statistics are computed only if a rule asks for them."""

    label: int
    area: int
    bbox: tuple[int, int, int, int]
    contrast: float
    saturated: float
    labels: np.ndarray = field(repr=False)
    contrast_img: np.ndarray = field(repr=False)
    threshold: float = 0.0
    vessel_contrast: float = math.inf

    @cached_property
    def edge_step(self) -> float:
        return _edge_step(self.labels, self.contrast_img, self.label, self.bbox, self.threshold)

    def bright_in_hull(self, exterior_px: np.ndarray) -> float:
        """Fraction of the outline's convex hull that is much brighter than the sea (a deck, a cabin)."""
        x, y, w, h = self.bbox
        hull = cv2.convexHull(np.round(exterior_px - [x, y]).astype(np.int32))
        inside = np.zeros((h, w), np.uint8)
        cv2.fillConvexPoly(inside, hull, 1)
        bright = (self.contrast_img[y:y + h, x:x + w] <= -self.vessel_contrast).astype(np.uint8)
        return float(cv2.mean(bright, inside)[0])

    @cached_property
    def peak(self) -> float:
        """90th percentile of the contrast inside."""
        x, y, w, h = self.bbox
        inside = self.labels[y:y + h, x:x + w] == self.label
        return float(np.percentile(self.contrast_img[y:y + h, x:x + w][inside], 90))


def find_blobs(mask: np.ndarray, contrast: np.ndarray, raw: np.ndarray, params: DetectorParams,
               min_area_px: float, max_blobs: int, threshold: float) -> tuple[list[Blob], np.ndarray, int]:
    """Connected components (largest first, at most ``max_blobs`` of at least ``min_area_px``) with
    their mean contrast and saturated fraction; the label image; how many were skipped."""
    n, labels, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
    if n <= 1:
        return [], labels, 0
    area = stats[:, cv2.CC_STAT_AREA]
    candidates = np.flatnonzero(area[1:] >= min_area_px) + 1
    chosen = candidates[np.argsort(-area[candidates], kind="stable")][:max_blobs]
    blobs = []
    saturated_px = (raw >= params.saturated_level).astype(np.uint8) if len(chosen) else raw
    for i in chosen:
        x, y, w, h = (int(v) for v in stats[i, :4])
        inside = (labels[y:y + h, x:x + w] == i).astype(np.uint8)
        mean_contrast = cv2.mean(contrast[y:y + h, x:x + w], inside)[0]
        saturated = cv2.mean(saturated_px[y:y + h, x:x + w], inside)[0]
        blobs.append(Blob(int(i), int(area[i]), (x, y, w, h), float(mean_contrast), float(saturated),
                          labels, contrast, threshold, params.vessel_min_contrast))
    return blobs, labels, (n - 1) - len(blobs)


_BAND = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (5, 5))


def _edge_step(labels: np.ndarray, contrast: np.ndarray, label: int, bbox: tuple[int, int, int, int],
               threshold: float) -> float:
    """Median contrast just inside the blob's outline minus just outside it (2 px bands).

    A slick's boundary is a step; shading (swell, sheen, cloud shadow) crosses the
    threshold smoothly, so its step is a small fraction of the threshold.
    """
    x, y, w, h = bbox
    H, W = labels.shape
    x0, y0, x1, y1 = max(0, x - 3), max(0, y - 3), min(W, x + w + 3), min(H, y + h + 3)
    lab = labels[y0:y1, x0:x1]
    blob = (lab == label).astype(np.uint8)
    contours, _ = cv2.findContours(blob, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    filled = cv2.drawContours(np.zeros_like(blob), contours, -1, 1, thickness=-1)  # holes are not outline
    inner = blob.astype(bool) & ~cv2.erode(filled, _BAND).astype(bool)
    outer = cv2.dilate(filled, _BAND).astype(bool) & ~filled.astype(bool) & (lab == 0)
    if not inner.any() or not outer.any():
        return math.inf
    c = contrast[y0:y1, x0:x1]
    outer &= c > -threshold  # brighter than the sea by more than the threshold: a wake or foam, not the sea
    if not outer.any():
        return 0.0  # surrounded by bright decoys only: no sea to compare with
    return float(np.median(c[inner]) - np.median(c[outer]))  # medians: foam or glint specks do not make an edge
