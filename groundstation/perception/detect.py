"""Frame -> slick polygons in pixels, plus the decoys it rejected and why (thesis 5.3, improved).

Pipeline (one :class:`DetectorParams` per modality, never per image):

1. **Validate** the frame: 8-bit BGR / BGRA / grey, 16-bit grey (thermal or SAR).
   Anything else raises :class:`~groundstation.errors.PerceptionError` saying what it was.
2. **Working image**: the frame decimated by an integer factor (area averaging, or
   bilinear for factors >= 3, which is 10x cheaper) so its longest side is about
   ``working_size_px``, then the oil channel (grey luminance) (detection cost no longer depends on the
   sensor's resolution), then a light Gaussian to tame speckle and sensor noise.
3. **Robust background**: on a coarse grid of block medians, a plane plus a smooth local correction
   (normalised convolution), refitted iteratively while dropping samples on the oil
   side by more than 1.5 sigma or half the minimum contrast (so a slick covering most
   of the frame does not drag it) and bright outliers (glint, foam, hulls). It
   follows illumination gradients and sun sheen.
4. **Contrast** = (background - value) / background for dark oil (mirrored for
   bright). The threshold is Otsu's on the positive contrast, never below a guard:
   ``max(min_contrast, k_sigma * noise)``, where the noise is measured on the sea side
   of the background. Pure sea, pure noise, flat frames: no region passes -> an empty
   result whose ``note`` says why.
5. **Morphology** (open, close), connected components (largest first; costly
   statistics only when a rule asks), contours with holes (``RETR_CCOMP``),
   simplification (``approxPolyDP``), grown half a pixel onto the pixels' edges and
   scaled back to full-resolution pixel coordinates.
6. **Decoys**, in this order: *glint* (small and saturated), *thin* (mean width of a
   few pixels), *vessel* (compact and solid with a much higher peak contrast than
   oil, or a compact hull around a bright superstructure), *shading* (the contrast
   step across the outline is a small fraction of the contrast inside: swell, sheen,
   cloud shadow). Opposite-polarity blobs (glint specks, foam streaks, white hulls in
   the visible) are sorted into glint / foam / vessel / patch by size, elongation and
   solidity and reported. Contours touching the image border are flagged ``partial``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from functools import cached_property
from typing import Literal

import cv2
import numpy as np
import shapely
from shapely.geometry import Polygon
from shapely.geometry.polygon import orient

from groundstation.errors import PerceptionError

Modality = Literal["visible", "sar", "thermal", "oblique"]
Polarity = Literal["dark", "bright", "both"]

_MIN_SIDE_PX = 16
_MAX_REPORTED = 50
_MAX_DECOY_BLOBS = 8  # opposite-polarity blobs classified per frame (largest first); the rest are counted


@dataclass(frozen=True)
class DetectorParams:
    """One modality's detector settings (fractions are of the working image's area)."""

    modality: Modality
    polarity: Polarity = "dark"
    working_size_px: int = 384
    smooth_sigma_px: float = 1.0
    min_contrast: float = 0.08
    k_sigma: float = 3.0
    open_px: int = 3
    close_px: int = 5
    min_area_frac: float = 1e-3
    min_hole_frac: float = 2e-4
    simplify_px: float = 0.7
    saturated_level: float = 250.0
    glint_max_area_frac: float = 5e-4
    vessel_max_area_frac: float = 0.06
    vessel_min_solidity: float = 0.6
    vessel_min_contrast: float = 0.45
    foam_max_width_px: float | None = 2.5
    decoy_min_contrast: float = 0.2
    min_edge_step: float = 0.28
    grow_to_guard: bool = False  # hysteresis: blobs above Otsu's level grow through pixels above the guard


#: The one parameter set per modality.
PARAMS: dict[str, DetectorParams] = {
    "visible": DetectorParams("visible", min_contrast=0.12, k_sigma=3.5),
    "sar": DetectorParams("sar", smooth_sigma_px=1.5, min_contrast=0.15, k_sigma=4.0, open_px=0, close_px=3,
                          min_area_frac=4e-4, working_size_px=256, foam_max_width_px=None,
                          vessel_min_contrast=0.9, decoy_min_contrast=0.6),
    "thermal": DetectorParams("thermal", polarity="bright", min_contrast=0.01, k_sigma=4.0,
                              vessel_min_contrast=0.12, decoy_min_contrast=0.008),
    # colour photos looking obliquely, sky possible (perception/oblique.py): contrasts are CIELAB
    # units along the oil axis; wide closing and few holes, as a slick's reported outline is
    "oblique": DetectorParams("oblique", min_contrast=8.0, k_sigma=3.0, open_px=3, close_px=15,
                              min_area_frac=5e-3, min_hole_frac=5e-3, simplify_px=1.0,
                              vessel_min_contrast=math.inf, decoy_min_contrast=10.0, min_edge_step=0.0,
                              grow_to_guard=True),
}


@dataclass(frozen=True)
class PixelSlick:
    """A detected slick: polygon with holes in full-resolution pixel coordinates."""

    polygon: Polygon
    contrast: float
    partial: bool
    area_px: float


@dataclass(frozen=True)
class Rejected:
    """A region that is not oil: ``kind`` is glint, vessel, foam, thin, shading or patch; ``reason`` says why."""

    polygon: Polygon
    kind: str
    reason: str


@dataclass(frozen=True)
class Detection:
    """What one frame shows. ``note`` explains an empty result."""

    slicks: tuple[PixelSlick, ...]
    rejected: tuple[Rejected, ...]
    width_px: int
    height_px: int
    modality: str
    threshold: float = math.nan
    noise: float = math.nan
    note: str = ""
    counts: dict[str, int] = field(default_factory=dict)

    @property
    def found(self) -> bool:
        return bool(self.slicks)


def params_for(modality: str, polarity: Polarity | None = None) -> DetectorParams:
    """The modality's parameter set, optionally with another polarity (thermal: warm or cold oil)."""
    if modality not in PARAMS:
        raise PerceptionError(f"unknown modality {modality!r}: expected one of {', '.join(PARAMS)}")
    base = PARAMS[modality]
    return replace(base, polarity=polarity) if polarity else base


def _check_frame(frame: object) -> np.ndarray:
    """The frame as a 2-D float32 oil channel at full resolution, or PerceptionError."""
    if not isinstance(frame, np.ndarray):
        raise PerceptionError(f"frame must be a numpy array, got {type(frame).__name__}")
    if frame.size == 0:
        raise PerceptionError(f"frame is empty (shape {frame.shape})")
    if frame.dtype not in (np.uint8, np.uint16):
        raise PerceptionError(f"frame dtype {frame.dtype} is not supported: expected uint8 (BGR or grey) or uint16 grey")
    if frame.ndim == 3 and frame.shape[2] == 1:
        frame = frame[:, :, 0]
    if frame.ndim not in (2, 3) or (frame.ndim == 3 and frame.shape[2] not in (3, 4)):
        raise PerceptionError(f"frame shape {frame.shape} is not H x W (grey) or H x W x 3/4 (BGR/BGRA)")
    if frame.ndim == 3 and frame.dtype != np.uint8:
        raise PerceptionError(f"colour frames must be 8-bit, got {frame.dtype} with shape {frame.shape}")
    if min(frame.shape[:2]) < _MIN_SIDE_PX:
        raise PerceptionError(f"frame {frame.shape[1]} x {frame.shape[0]} is too small (min side {_MIN_SIDE_PX} px)")
    return frame


def decimate(frame: np.ndarray, params: DetectorParams) -> tuple[np.ndarray, float, float]:
    """The frame decimated by an integer factor so its longest side is about ``working_size_px``;
    scales x and y back to full resolution."""
    h, w = frame.shape[:2]
    factor = max(1, math.ceil(max(h, w) / params.working_size_px - 0.15))  # integer: OpenCV's fast area path
    size = (max(_MIN_SIDE_PX, w // factor), max(_MIN_SIDE_PX, h // factor))
    # bilinear decimation (every pixel of the working image averages 2 x 2 source pixels) costs a
    # tenth of area averaging on big frames; the Gaussian that follows finishes the anti-aliasing
    small = cv2.resize(frame, size, interpolation=cv2.INTER_LINEAR if factor >= 3 else cv2.INTER_AREA) \
        if factor > 1 else frame
    return small, w / size[0], h / size[1]


def _working_channel(frame: np.ndarray, params: DetectorParams) -> tuple[np.ndarray, np.ndarray, float, float]:
    """(smoothed channel, raw channel) at working resolution, scales x and y to full resolution."""
    small, sx, sy = decimate(frame, params)
    if small.ndim == 3:
        small = cv2.cvtColor(small, cv2.COLOR_BGRA2GRAY if small.shape[2] == 4 else cv2.COLOR_BGR2GRAY)
    raw = small.astype(np.float32)
    if frame.dtype == np.uint16:
        raw *= 255.0 / 65535.0
    smooth = cv2.GaussianBlur(raw, (0, 0), params.smooth_sigma_px) if params.smooth_sigma_px > 0 else raw
    return smooth, raw, sx, sy


def _background(smooth: np.ndarray, polarity: Polarity, min_contrast: float) -> np.ndarray:
    """A robust background surface, evaluated at the working resolution.

    On a 32 x 24 grid of block medians: a planar trend plus a smooth local correction
    (normalised convolution of the residual over the samples kept as sea), refitted
    iteratively. Samples on the oil side of the current fit by more than 1.5 sigma (sea
    noise, measured on the sea side) or half the modality's minimum contrast are dropped,
    so slicks up to most of the frame do not drag it, while broad sheen and swell are
    followed.
    """
    coarse = _block_medians(smooth, 24, 32)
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
        sigma = _sea_side_sigma(resid, keep, polarity)
        # never keep a sample darker (dark oil) than half the minimum contrast, whatever sigma says:
        # a slick filling most of the frame inflates sigma, not the contrast of its oil
        cut = 0.5 * min_contrast * np.abs(trend + corr)
        keep = (resid > -np.minimum(low * sigma, cut if polarity != "bright" else np.inf)) \
            & (resid < np.minimum(high * sigma, cut if polarity != "dark" else np.inf))
        if keep.sum() < 24:
            keep = np.ones(coarse.shape, bool)
            corr[:] = 0.0
            break
        corr = _normalised_smooth(coarse - trend, keep, 1.5)
    surface = (trend + corr).astype(np.float32)
    return cv2.resize(surface, smooth.shape[::-1], interpolation=cv2.INTER_LINEAR)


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


def _sea_side_sigma(resid: np.ndarray, keep: np.ndarray, polarity: Polarity) -> float:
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


def _normalised_smooth(values: np.ndarray, weights: np.ndarray, sigma_cells: float) -> np.ndarray:
    """Gaussian smoothing of ``values`` that only listens to samples where ``weights`` is true."""
    w = weights.astype(np.float64)
    num = cv2.GaussianBlur(values * w, (0, 0), sigma_cells, borderType=cv2.BORDER_REFLECT)
    den = cv2.GaussianBlur(w, (0, 0), sigma_cells, borderType=cv2.BORDER_REFLECT)
    return np.where(den > 0.05, num / np.maximum(den, 1e-9), 0.0)


def _noise_rel(contrast: np.ndarray) -> float:
    """Noise of the relative contrast, measured on the sea side (contrast < 0 is never oil)."""
    sub = contrast[::3, ::3]
    sea_side = -sub[sub <= 0]
    if sea_side.size < 16:
        return float(np.std(contrast))
    return float(np.median(sea_side) / 0.6745)


def _otsu(contrast: np.ndarray, guard: float) -> float:
    """Otsu's threshold on the positive contrast (scaled to 8 bits), never below ``guard``."""
    sample = contrast[::2, ::2]  # a quarter of the pixels: the histogram is the same
    top = float(np.percentile(sample[::2, ::2], 99.8))
    if top <= guard:
        return guard
    scaled = cv2.convertScaleAbs(np.maximum(sample, 0.0), alpha=255.0 / top)
    t, _ = cv2.threshold(scaled, 0, 255, cv2.THRESH_BINARY | cv2.THRESH_OTSU)
    return max(guard, float(t) * top / 255.0)


def _morph(mask: np.ndarray, params: DetectorParams) -> np.ndarray:
    if params.open_px > 1:
        mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (params.open_px,) * 2))
    if params.close_px > 1:
        mask = cv2.morphologyEx(mask, cv2.MORPH_CLOSE, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (params.close_px,) * 2))
    return mask


@dataclass
class _Blob:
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


def _blobs(mask: np.ndarray, contrast: np.ndarray, raw: np.ndarray, params: DetectorParams,
           min_area_px: float, max_blobs: int, threshold: float) -> tuple[list[_Blob], np.ndarray, int]:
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
        blobs.append(_Blob(int(i), int(area[i]), (x, y, w, h), float(mean_contrast), float(saturated),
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


Rings = tuple[np.ndarray, list[np.ndarray]]  # exterior (N, 2) and holes, working pixels


def _component_polygons(labels: np.ndarray, blob: _Blob, min_hole_px: float, simplify_px: float) -> list[Rings]:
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


def _classify(blob: _Blob, rings: Rings, params: DetectorParams, frame_area: float, oil_side: bool) -> tuple[str, str]:
    """('slick', '') or (decoy kind, reason)."""
    frac = blob.area / frame_area
    solidity, rect, width, elongation = _shape(rings)
    if not oil_side:
        return _classify_bright_decoy(blob, params, frac, (solidity, rect, width, elongation))
    if blob.saturated >= 0.2 and frac <= params.glint_max_area_frac * 4:
        return "glint", f"glint: small ({frac:.2%} of frame) and saturated ({blob.saturated:.0%} of pixels)"
    if params.foam_max_width_px is not None and width <= params.foam_max_width_px:
        kind = "thin" if oil_side else "foam"
        return kind, f"{kind}: thin/fragmented (mean width {width:.1f} px <= {params.foam_max_width_px})"
    if (frac <= params.vessel_max_area_frac and solidity >= params.vessel_min_solidity
            and abs(blob.peak) >= params.vessel_min_contrast):
        return "vessel", (f"vessel: compact ({frac:.2%} of frame), solid (solidity {solidity:.2f}, "
                          f"rectangularity {rect:.2f}), high contrast (peak {abs(blob.peak):.2f})")
    if frac <= params.vessel_max_area_frac and blob.bright_in_hull(rings[0]) >= 0.08:
        return "vessel", (f"vessel: compact ({frac:.2%} of frame) hull around a bright superstructure "
                          f"({blob.bright_in_hull(rings[0]):.0%} of its convex hull)")
    if oil_side and blob.edge_step < params.min_edge_step * max(abs(blob.contrast), 1e-9):
        return "shading", (f"shading: soft edges (step {blob.edge_step:.3f} across the outline for contrast "
                           f"{blob.contrast:.3f}), not a film boundary")
    return "slick", ""


def _classify_bright_decoy(blob: _Blob, params: DetectorParams, frac: float,
                           shape: tuple[float, float, float, float]) -> tuple[str, str]:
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
    if frac <= params.vessel_max_area_frac and solidity >= 0.85 and rect >= 0.7:
        return "vessel", (f"vessel: compact ({frac:.2%} of frame), solid (solidity {solidity:.2f}), "
                          f"rectangular ({rect:.2f}), bright hull or deck")
    return "patch", f"brighter than the sea, so not oil in this polarity (contrast {blob.contrast:+.2f})"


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


def _to_full(rings: Rings, sx: float, sy: float, grow: bool) -> Polygon:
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


def _hysteresis(contrast: np.ndarray, high: float, low: float) -> np.ndarray:
    """uint8 mask of the connected regions above ``low`` that reach ``high`` somewhere."""
    seeds = contrast >= high
    if low >= high or not seeds.any():
        return seeds.astype(np.uint8)
    _, labels = cv2.connectedComponents((contrast >= low).astype(np.uint8), connectivity=8)
    reached = np.zeros(int(labels.max()) + 1, np.uint8)
    reached[np.unique(labels[seeds])] = 1
    reached[0] = 0
    return reached[labels]


def _side(contrast: np.ndarray, raw: np.ndarray, threshold: float, params: DetectorParams,
          oil_side: bool, scale: tuple[float, float],
          low: float = math.inf) -> tuple[list[PixelSlick], list[Rejected], dict[str, int]]:
    """Threshold one side of the contrast (with hysteresis down to ``low`` if lower) and sort its blobs
    into slicks and decoys."""
    mask = _morph(_hysteresis(contrast, threshold, low), params)
    frame_area = float(contrast.size)
    blobs, labels, skipped = _blobs(mask, contrast, raw, params, params.min_area_frac * frame_area,
                                    _MAX_REPORTED if oil_side else _MAX_DECOY_BLOBS, threshold)
    h, w = contrast.shape
    slicks: list[PixelSlick] = []
    rejected: list[Rejected] = []
    counts: dict[str, int] = {"small": skipped} if skipped else {}
    for blob in blobs:
        for rings in _component_polygons(labels, blob, params.min_hole_frac * frame_area, params.simplify_px):
            kind, reason = _classify(blob, rings, params, frame_area, oil_side)
            counts[kind] = counts.get(kind, 0) + 1
            if kind != "slick" and len(rejected) >= _MAX_REPORTED:
                continue
            full = _to_full(rings, *scale, grow=kind == "slick")
            if kind == "slick":
                x, y, bw, bh = blob.bbox
                partial = x <= 0 or y <= 0 or x + bw >= w or y + bh >= h
                slicks.append(PixelSlick(full, blob.contrast, partial, float(full.area)))
            elif len(rejected) < _MAX_REPORTED:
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
        self.rejected += rejected[: max(0, _MAX_REPORTED - len(self.rejected))]
        for k, v in counts.items():
            self.counts[k] = self.counts.get(k, 0) + v


def judge(sides: tuple[np.ndarray, ...], raw: np.ndarray, p: DetectorParams, scale: tuple[float, float],
          opposite: bool) -> Judged:
    """Threshold each oil-side contrast image (Otsu, never below ``max(min_contrast, k_sigma x noise)``)
    and sort its blobs; with ``opposite``, also sort the blobs of the other side (never oil) into decoys."""
    out = Judged([], [], {})
    for contrast in sides:
        out.noise = _noise_rel(contrast)
        guard = max(p.min_contrast, p.k_sigma * out.noise)
        out.threshold = _otsu(contrast, guard)
        s, r, c = _side(contrast, raw, out.threshold, p, True, scale, guard if p.grow_to_guard else math.inf)
        out.slicks += s
        out.rejected += r
        out.add([], c)
    if opposite:
        guard = max(p.decoy_min_contrast, p.k_sigma * out.noise)  # sea noise is symmetric; oil would inflate it here
        _, r, c = _side(-sides[0], raw, guard, replace(p, min_area_frac=p.min_area_frac / 4), False, scale)
        out.add(r, c)
    return out


def detect(frame: np.ndarray, modality: str = "visible", params: DetectorParams | None = None) -> Detection:
    """Slick polygons (full-resolution pixels) and rejected decoys in one frame.

    Raises PerceptionError for a frame that is not an image; returns an empty
    Detection with a ``note`` for one that shows no oil (flat, pure sea, pure noise).
    """
    p = params or params_for(modality)
    img = _check_frame(frame)
    if p.modality == "oblique":
        from groundstation.perception.oblique import detect_oblique  # it builds on this module

        return detect_oblique(img, p)
    h, w = img.shape[:2]
    smooth, raw, sx, sy = _working_channel(img, p)
    empty = Detection((), (), w, h, p.modality)
    if (note := flat_note(smooth, raw, img.dtype)):
        return replace(empty, note=note)
    bg = _background(smooth, p.polarity, p.min_contrast)
    if float(np.median(bg[::8, ::8])) < 4.0:
        return replace(empty, note="frame is too dark to compare with a sea background")
    rel = (bg - smooth) / np.maximum(bg, 4.0)
    sides = {"dark": (rel,), "bright": (-rel,), "both": (rel, -rel)}[p.polarity]
    j = judge(sides, raw, p, (sx, sy), opposite=p.polarity != "both")
    note = "" if j.slicks else (f"no region {'darker' if p.polarity == 'dark' else 'brighter'} than the sea background "
                                f"by >= {j.threshold:.3f} (noise {j.noise:.3f}) passed the decoy checks")
    return Detection(tuple(j.slicks), tuple(j.rejected), w, h, p.modality, j.threshold, j.noise, note, j.counts)


def flat_note(smooth: np.ndarray, raw: np.ndarray, dtype: np.dtype) -> str:
    """Why a frame without contrast (1st to 99th percentile within 2 grey levels / 8 raw counts) shows nothing."""
    lo, hi = np.percentile(smooth[::3, ::3], (1, 99))
    if float(hi - lo) < (2.0 if dtype == np.uint8 else 8.0 * 255.0 / 65535.0):
        return f"frame has no contrast (values {raw.min():.0f}..{raw.max():.0f} of 255)"
    return ""


def slick_mask(detection: Detection) -> np.ndarray:
    """The detected slicks rasterised (uint8 0/1, full resolution, holes cleared)."""
    mask = np.zeros((detection.height_px, detection.width_px), np.uint8)
    for s in detection.slicks:
        _fill_polygon(mask, s.polygon)
    return mask


def _fill_polygon(mask: np.ndarray, poly: Polygon) -> None:
    shift = 4

    def pts(ring: object) -> np.ndarray:
        return np.round(np.asarray(ring.coords)[:, :2] * (1 << shift)).astype(np.int32)  # type: ignore[attr-defined]

    cv2.fillPoly(mask, [pts(poly.exterior)], 1, cv2.LINE_8, shift)
    for hole in poly.interiors:
        cv2.fillPoly(mask, [pts(hole)], 0, cv2.LINE_8, shift)


def otsu_baseline_mask(frame: np.ndarray, dark: bool = True) -> np.ndarray:
    """Plain Otsu on grey (the benchmark's baseline): uint8 0/1 mask of the dark (or bright) class."""
    img = _check_frame(frame)
    grey = img if img.ndim == 2 else cv2.cvtColor(img, cv2.COLOR_BGRA2GRAY if img.shape[2] == 4 else cv2.COLOR_BGR2GRAY)
    if grey.dtype != np.uint8:
        grey = cv2.normalize(grey, None, 0, 255, cv2.NORM_MINMAX).astype(np.uint8)
    t, _ = cv2.threshold(grey, 0, 255, cv2.THRESH_BINARY | cv2.THRESH_OTSU)
    return ((grey <= t) if dark else (grey > t)).astype(np.uint8)
