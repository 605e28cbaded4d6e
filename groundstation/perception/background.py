"""Step 3 of the detector: the robust sea background (block medians, a plane, a smooth correction)."""

from __future__ import annotations

import cv2
import numpy as np

from groundstation.perception.params import Polarity


def background(smooth: np.ndarray, polarity: Polarity, min_contrast: float, swell_cells: int = 0) -> np.ndarray:
    """:func:`background_fit`'s surface."""
    return background_fit(smooth, polarity, min_contrast, swell_cells)[0]


def background_fit(smooth: np.ndarray, polarity: Polarity, min_contrast: float,
                   swell_cells: int = 0) -> tuple[np.ndarray, float]:
    """A robust background surface, evaluated at the working resolution, and the fraction of cells it dropped.

    On a 32 x 24 grid of block medians: a planar trend plus a smooth local correction
    (normalised convolution of the residual over the samples kept as sea), refitted
    iteratively. Samples on the oil side of the current fit by more than 1.5 sigma (sea
    noise, measured on the sea side) or half the modality's minimum contrast are dropped,
    so slicks up to most of the frame do not drag it, while broad sheen and swell are
    followed.

    ``swell_cells`` (k > 1), for a sea with swell (the detector passes it when the contrast's sea side
    is bounded, :func:`~groundstation.perception.threshold.bounded_texture`): a swell a few cells long
    makes the block medians alternate; alone, its trough cells would be dropped as oil and the fit
    would ride the crests, so every trough would read as contrast. Each cell is first replaced by
    the median of its k x k cells.
    """
    coarse = _block_medians(smooth, 24, 32)
    if swell_cells > 1:
        coarse = cv2.medianBlur(coarse.astype(np.float32), swell_cells).astype(np.float64)
    yy, xx = np.mgrid[0:24, 0:32]
    x, y = (xx.ravel() - 15.5) / 16.0, (yy.ravel() - 11.5) / 12.0
    design = np.column_stack((np.ones_like(x), x, y))  # a plane: a quadratic would fit a slick band
    low, high = (1.5, 4.0) if polarity == "dark" else (4.0, 1.5) if polarity == "bright" else (2.0, 2.0)
    keep = np.ones(coarse.shape, bool)
    corr = np.zeros_like(coarse)
    trend = np.zeros_like(coarse)
    for _ in range(2):
        target = (coarse - corr).ravel()
        coef, *_ = np.linalg.lstsq(design[keep.ravel()], target[keep.ravel()], rcond=None)
        trend = (design @ coef).reshape(coarse.shape)
        resid = coarse - trend - corr
        sigma = sea_side_sigma(resid, keep, polarity)
        # never keep a sample darker (dark oil) than half the minimum contrast, whatever sigma says:
        # a slick filling most of the frame inflates sigma, not the contrast of its oil
        cut = 0.5 * min_contrast * np.abs(trend + corr)
        keep = (resid > -np.minimum(low * sigma, cut if polarity != "bright" else np.inf)) \
            & (resid < np.minimum(high * sigma, cut if polarity != "dark" else np.inf))
        if keep.sum() < 24:
            keep = np.ones(coarse.shape, bool)
            corr[:] = 0.0
            break
        corr = normalised_smooth(coarse - trend, keep, 1.5)
    surface = (trend + corr).astype(np.float32)
    return cv2.resize(surface, smooth.shape[::-1], interpolation=cv2.INTER_LINEAR), 1.0 - float(keep.mean())


def _block_medians(img: np.ndarray, rows: int, cols: int) -> np.ndarray:
    """Median of each of rows x cols blocks (float64): sparse foam and glint do not lift it, as they lift a mean."""
    h, w = img.shape
    bh, bw = max(1, h // rows), max(1, w // cols)
    if bh * rows > h or bw * cols > w:  # tiny frames: fall back to area averaging
        return cv2.resize(img, (cols, rows), interpolation=cv2.INTER_AREA).astype(np.float64)
    y0, x0 = (h - bh * rows) // 2, (w - bw * cols) // 2
    step = 2 if min(bh, bw) >= 4 else 1  # every other pixel is plenty for a median
    blocks = img[y0:y0 + bh * rows, x0:x0 + bw * cols].reshape(rows, bh, cols, bw)[:, ::step, :, ::step]
    values = blocks.transpose(0, 2, 1, 3).reshape(rows, cols, -1)
    k = values.shape[2] // 2
    return np.partition(values, k, axis=2)[:, :, k].astype(np.float64)


def sea_side_sigma(resid: np.ndarray, keep: np.ndarray, polarity: Polarity) -> float:
    """Noise of the residual measured on the side oil never is (above the fit for dark oil).

    A slick filling most of the frame pulls the first fit down; the residuals above it
    are still sea, so their spread stays the sea's and the oil drops out of the fit.
    """
    if polarity == "both":
        return float(1.4826 * np.median(np.abs(resid[keep]))) + 1e-6
    side = resid[keep & (resid > 0)] if polarity == "dark" else -resid[keep & (resid < 0)]
    if side.size < 8:
        return float(1.4826 * np.median(np.abs(resid[keep]))) + 1e-6
    return float(np.median(side) / 0.6745) + 1e-6


def normalised_smooth(values: np.ndarray, weights: np.ndarray, sigma_cells: float) -> np.ndarray:
    """Gaussian smoothing of ``values`` that only listens to samples where ``weights`` is true."""
    w = weights.astype(np.float64)
    num = cv2.GaussianBlur(values * w, (0, 0), sigma_cells, borderType=cv2.BORDER_REFLECT)
    den = cv2.GaussianBlur(w, (0, 0), sigma_cells, borderType=cv2.BORDER_REFLECT)
    return np.where(den > 0.05, num / np.maximum(den, 1e-9), 0.0)
