"""The shared back half of every modality: threshold the oil-side contrast, sort its blobs into slicks
and decoys, and the opposite side's blobs into decoys (used by ``detect`` and the oblique modality)."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from groundstation.perception.blobs import find_blobs
from groundstation.perception.decoys import classify
from groundstation.perception.detection import PixelSlick, Rejected
from groundstation.perception.outlines import component_polygons, to_full
from groundstation.perception.params import DetectorParams
from groundstation.perception.threshold import hysteresis, morph, noise_rel, otsu

MAX_REPORTED = 50
_MAX_DECOY_BLOBS = 8  # opposite-polarity blobs classified per frame (largest first); the rest are counted


def _side(contrast: np.ndarray, raw: np.ndarray, threshold: float, params: DetectorParams,
          oil_side: bool, scale: tuple[float, float],
          low: float = math.inf, px_area_m2: float | None = None
          ) -> tuple[list[PixelSlick], list[Rejected], dict[str, int]]:
    """Threshold one side of the contrast (with hysteresis down to ``low`` if lower) and sort its blobs
    into slicks and decoys."""
    mask = morph(hysteresis(contrast, threshold, low), params)
    frame_area = float(contrast.size)
    blobs, labels, skipped = find_blobs(mask, contrast, raw, params, params.min_area_frac * frame_area,
                                        MAX_REPORTED if oil_side else _MAX_DECOY_BLOBS, threshold)
    h, w = contrast.shape
    slicks: list[PixelSlick] = []
    rejected: list[Rejected] = []
    counts: dict[str, int] = {"small": skipped} if skipped else {}
    for blob in blobs:
        for rings in component_polygons(labels, blob, params.min_hole_frac * frame_area, params.simplify_px):
            kind, reason = classify(blob, rings, params, frame_area, oil_side, px_area_m2)
            counts[kind] = counts.get(kind, 0) + 1
            if kind != "slick" and len(rejected) >= MAX_REPORTED:
                continue
            full = to_full(rings, *scale, grow=kind == "slick")
            if kind == "slick":
                x, y, bw, bh = blob.bbox
                partial = x <= 0 or y <= 0 or x + bw >= w or y + bh >= h
                slicks.append(PixelSlick(full, blob.contrast, partial, float(full.area)))
            elif len(rejected) < MAX_REPORTED:
                rejected.append(Rejected(full, kind, reason))
    return slicks, rejected, counts


@dataclass
class Judged:
    """What :func:`judge` made of the contrast image(s): slicks, decoys, counts, the threshold and noise."""

    slicks: list[PixelSlick]
    rejected: list[Rejected]
    counts: dict[str, int]
    threshold: float = math.nan
    noise: float = math.nan

    def add(self, rejected: list[Rejected], counts: dict[str, int]) -> None:
        self.rejected += rejected[: max(0, MAX_REPORTED - len(self.rejected))]
        for k, v in counts.items():
            self.counts[k] = self.counts.get(k, 0) + v


def judge(sides: tuple[np.ndarray, ...], raw: np.ndarray, p: DetectorParams, scale: tuple[float, float],
          opposite: bool, px_area_m2: float | None = None) -> Judged:
    """Threshold each oil-side contrast image (Otsu, never below ``max(min_contrast, k_sigma x noise)``)
    and sort its blobs; with ``opposite``, also sort the blobs of the other side (never oil) into decoys.
    ``px_area_m2``: sea area of one working pixel, when known (no vessel is larger than ``vessel_max_area_m2``)."""
    out = Judged([], [], {})
    for contrast in sides:
        out.noise = noise_rel(contrast, p.bounded_texture)
        guard = max(p.min_contrast, p.k_sigma * out.noise)
        out.threshold = otsu(contrast, guard)
        s, r, c = _side(contrast, raw, out.threshold, p, True, scale, guard if p.grow_to_guard else math.inf, px_area_m2)
        out.slicks += s
        out.rejected += r
        out.add([], c)
    if opposite:
        guard = max(p.decoy_min_contrast, p.k_sigma * out.noise)  # sea noise is symmetric; oil would inflate it here
        _, r, c = _side(-sides[0], raw, guard, replace(p, min_area_frac=p.min_area_frac / 4), False, scale,
                        px_area_m2=px_area_m2)
        out.add(r, c)
    return out
