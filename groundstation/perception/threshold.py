"""Step 4 of the detector, thresholding the contrast: sea-side noise, Otsu's level above a guard,
hysteresis, and the morphology that cleans the mask."""

from __future__ import annotations

import cv2
import numpy as np

from groundstation.perception.params import DetectorParams


def _sea_side(contrast: np.ndarray) -> np.ndarray:
    sub = contrast[::3, ::3]
    return -sub[sub <= 0]


def _q99_and_mad_sigmas(sea_side: np.ndarray) -> tuple[float, float]:
    k = int(0.99 * (sea_side.size - 1))
    return float(np.partition(sea_side, k)[k]) / 2.576, float(np.median(sea_side) / 0.6745)


def bounded_texture(contrast: np.ndarray, ratio: float = 0.8) -> bool:
    """Whether the sea side's spread looks like swell: its 99th percentile / 2.576 below ``ratio`` times its
    MAD estimate (1.0 for Gaussian noise, more for heavy tails, about 0.4 for a sinusoid)."""
    sea_side = _sea_side(contrast)
    if sea_side.size < 16:
        return False
    q99, mad = _q99_and_mad_sigmas(sea_side)
    return q99 < ratio * mad


def noise_rel(contrast: np.ndarray, bounded_texture: bool = False) -> float:
    """Noise of the relative contrast, measured on the sea side (contrast < 0 is never oil).

    The guard multiplies it by ``k_sigma``, which assumes Gaussian tails: MAD / 0.6745. With
    ``bounded_texture`` the spread may instead come from the 99th percentile of the sea side divided
    by 2.576 (the same figure for Gaussian noise), whichever is smaller. Swell is a sinusoid: its
    MAD estimate is about its amplitude, so ``k_sigma`` of it puts the guard at 3.5 amplitudes
    where no swell trough ever reaches, and a slick half as bright as the sea falls below it; its
    99th percentile is its amplitude, so the guard becomes 1.36 amplitudes. Heavy tails (speckle,
    glint, foam on the sea side) only raise the percentile, so the MAD figure stays the bound.
    """
    sea_side = _sea_side(contrast)
    if sea_side.size < 16:
        return float(np.std(contrast))
    q99, mad = _q99_and_mad_sigmas(sea_side) if bounded_texture else (np.inf, float(np.median(sea_side) / 0.6745))
    return min(mad, q99)


def otsu(contrast: np.ndarray, guard: float) -> float:
    """Otsu's threshold on the positive contrast (scaled to 8 bits), never below ``guard``."""
    sample = contrast[::2, ::2]  # a quarter of the pixels: the histogram is the same
    top = float(np.percentile(sample[::2, ::2], 99.8))
    if top <= guard:
        return guard
    scaled = cv2.convertScaleAbs(np.maximum(sample, 0.0), alpha=255.0 / top)
    t, _ = cv2.threshold(scaled, 0, 255, cv2.THRESH_BINARY | cv2.THRESH_OTSU)
    return max(guard, float(t) * top / 255.0)


def hysteresis(contrast: np.ndarray, high: float, low: float) -> np.ndarray:
    """uint8 mask of the connected regions above ``low`` that reach ``high`` somewhere."""
    seeds = contrast >= high
    if low >= high or not seeds.any():
        return seeds.astype(np.uint8)
    _, labels = cv2.connectedComponents((contrast >= low).astype(np.uint8), connectivity=8)
    reached = np.zeros(int(labels.max()) + 1, np.uint8)
    reached[np.unique(labels[seeds])] = 1
    reached[0] = 0
    return reached[labels]


def morph(mask: np.ndarray, params: DetectorParams) -> np.ndarray:
    if params.open_px > 1:
        mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (params.open_px,) * 2))
    if params.close_px > 1:
        mask = cv2.morphologyEx(mask, cv2.MORPH_CLOSE, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (params.close_px,) * 2))
    return mask
