"""The ``oblique`` modality: colour photos taken looking obliquely over the sea, sky possible.

The ``visible`` detector expects a nadir view of open water where oil is darker than the
sea. Photos taken from an aircraft or a drone looking towards the horizon differ: part of
the frame is sky, the water's colour drifts from the near field to the horizon, and oil
shows in its own colours as much as in its darkness. This detector keeps the rest of the
pipeline (thresholding, morphology, decoy rules, polygons with holes, partial flags) and
changes what a pixel's oil evidence is. Nothing in it was fitted to a labelled real image:
the constants come from the physics below and were checked on frames rendered by
:mod:`groundstation.sim.render` and, by eye, on the unlabelled real drone video.

1. **Colour**: the working image (decimated as for every modality, lightly smoothed) in
   CIELAB, where a step of 1 is about one just-noticeable difference in any direction.
2. **Oil axis**: the Bonn Agreement Oil Appearance Code's thick classes (discontinuous and
   continuous *true colour*, emulsions) are brown to black: darker than the water (lower
   L*), redder (higher a*) and yellower (higher b*) than blue or green water. A pixel's
   coordinate along that direction, ``(-L* + a* + b*) / sqrt(3)``, weighs the three equally
   (no preference is known without labelled data). Sky, foam, white hulls and glint lie on
   the other side (brighter, bluer or neutral).
3. **Sky**: the bright class of L* (Otsu) where it forms a region that touches the top of the
   frame, not its bottom, covers at least ``_SKY_MIN_AREA`` of the frame, is brighter across its
   lower outline (the horizon is an edge: skylight is several times what the sea reflects away
   from grazing angles, while the far sea brightens gradually) by ``_SKY_MIN_STEP`` L*, and is not further along the oil axis than the rest (a beach, a sand bank
   or oil would be: their a* and b* rise more than their L*). It is
   left out of everything below and reported as a ``sky`` decoy.
4. **Water background**, for each of two cues, the oil axis and darkness alone (-L*: thick
   black oil on turbid, yellowish water is darker but less yellow than it, so the axis
   misses it): on a coarse grid of block medians of the water (sky excluded), a plane plus a
   smooth correction, refitted while dropping cells on the oil side by more than 1.5 sigma or
   half the minimum evidence, as the ``visible`` background does with grey levels. The first
   fit starts from the sea-side population when the cells form two clearly separated ones
   (a slick filling most of the view is not the water).
5. **Evidence** = the larger of the two departures from their backgrounds, each scaled to its
   own noise guard; then the shared pipeline (:func:`~groundstation.perception.judge.judge`):
   Otsu's threshold on the positive evidence, never below ``max(min_contrast, k_sigma x noise)``,
   with hysteresis down to that guard (a slick thins from its core to sheen at its edges); a
   wide closing (the Bonn Agreement reports a slick as the outline of its patches, not the
   patches: ``close_px``), small holes dropped, minimum area, decoy rules (glint, thin/foam,
   and white hulls, foam, glint on the bright side). Dark hulls are not told from thick oil by
   colour, so the vessel-by-contrast rule is off in this modality.

Measured on the 25 real photos of ``aerial-oilspillnet`` (docs/perception.md: four design
variants, each evaluated once): mean IoU 0.16 against 0.25 for plain Otsu on grey. The target
(Otsu + 0.15) is not met.

:func:`detect_segmented` is the other detector of this modality: the trained segmenter
(:mod:`groundstation.perception.segmenter`) turned into the same :class:`Detection` (outlines with
holes, partial flags, no decoy rules). ``groundstation detect --modality oblique`` uses it by default
(``--oblique-detector colour-axis`` for the one above); :func:`~groundstation.perception.detect.detect`
keeps the colour-axis one, whose behaviour on the simulator's frames the tests pin down.
"""

from __future__ import annotations

import math
from dataclasses import replace

import cv2
import numpy as np

from groundstation.perception.background import normalised_smooth, sea_side_sigma
from groundstation.perception.blobs import Blob
from groundstation.perception.detection import Detection, PixelSlick, Rejected
from groundstation.perception.judge import judge
from groundstation.perception.outlines import component_polygons, to_full
from groundstation.perception.params import DetectorParams
from groundstation.perception.segmenter import Segmenter
from groundstation.perception.segmenter import load as load_segmenter
from groundstation.perception.segmenter import probability as segmenter_probability
from groundstation.perception.threshold import noise_rel
from groundstation.perception.working_image import decimate, flat_note

_OIL_AXIS = np.array([-1.0, 1.0, 1.0]) / math.sqrt(3.0)  # (L*, a*, b*): darker, redder, yellower
_SKY_MIN_STEP = 12.0  # L* units the sky is brighter than the rest of the frame
_SKY_MIN_AREA = 0.02  # of the working frame
_GRID = (12, 16)
_BAND = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (7, 7))  # rows, cols of the background's block medians


def _lab(small: np.ndarray, sigma_px: float) -> np.ndarray:
    """float32 CIELAB (L* 0..100, a*, b* about -100..100) of an 8-bit grey / BGR / BGRA image, smoothed."""
    if small.ndim == 2:
        small = cv2.cvtColor(small, cv2.COLOR_GRAY2BGR)
    elif small.shape[2] == 4:
        small = cv2.cvtColor(small, cv2.COLOR_BGRA2BGR)
    bgr = small.astype(np.float32) * (1.0 / 255.0)
    if sigma_px > 0:
        bgr = cv2.GaussianBlur(bgr, (0, 0), sigma_px)
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2Lab)


def _cues(lab: np.ndarray, axis: np.ndarray) -> tuple[np.ndarray, ...]:
    """The directions oil departs from water in, in CIELAB units (higher = more oil-like): the oil
    axis (true colour: darker, redder, yellower together; white or neutral things, which are
    "less blue" than the water, do not reach it because they are brighter) and darkness alone
    (-L*: thick black oil on turbid, yellowish water is darker but less yellow than it)."""
    return axis, -lab[:, :, 0]


def sky_mask(lab: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """Bool mask of the sky (see the module's point 3); all False when there is none.

    The bright class of L* is split again (Otsu within it, up to three levels) while no region of
    it qualifies: with dark oil, sea and sky in one frame, the first split separates the oil.
    """
    lum = lab[:, :, 0]
    h, w = lum.shape
    lum8 = cv2.convertScaleAbs(lum, alpha=2.55)
    within = np.ones((h, w), bool)
    for _ in range(3):
        if within.sum() < _SKY_MIN_AREA * h * w:
            break
        t, _ = cv2.threshold(lum8[within].reshape(1, -1), 0, 255, cv2.THRESH_BINARY | cv2.THRESH_OTSU)
        within &= lum8 > t
        bright = cv2.morphologyEx(within.astype(np.uint8), cv2.MORPH_OPEN,
                                  cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (3, 3)))
        n, labels, stats, _ = cv2.connectedComponentsWithStats(bright, connectivity=4)
        sky = np.zeros((h, w), bool)
        for i in range(1, n):
            _, y, _, bh, area = (int(v) for v in stats[i])
            if y > 0 or y + bh >= h or area < _SKY_MIN_AREA * h * w:
                continue
            region = _fill_holes(labels == i)
            if _boundary_step(lum, region) >= _SKY_MIN_STEP and np.median(axis[region]) <= np.median(axis[~region]):
                sky |= region
        if sky.any():
            return sky
    return np.zeros((h, w), bool)


def _boundary_step(lum: np.ndarray, region: np.ndarray) -> float:
    """Median L* just inside the region's outline minus just outside it (3 px bands; the image's
    border is not outline). The horizon is an edge; the far sea brightening towards it is not."""
    grown = cv2.dilate(region.astype(np.uint8), _BAND).astype(bool)
    shrunk = cv2.erode(region.astype(np.uint8), _BAND, borderValue=1).astype(bool)
    inner, outer = region & ~shrunk, grown & ~region
    if not inner.any() or not outer.any():
        return 0.0
    return float(np.median(lum[inner]) - np.median(lum[outer]))


def _fill_holes(region: np.ndarray) -> np.ndarray:
    """The region with every hole filled (what the sky encloses is not on the sea)."""
    contours, _ = cv2.findContours(region.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    return cv2.drawContours(np.zeros(region.shape, np.uint8), contours, -1, 1, thickness=-1).astype(bool)


def water_background(axis: np.ndarray, water: np.ndarray, min_evidence: float) -> np.ndarray:
    """Robust background of the oil axis over the water (bool mask), evaluated everywhere (see point 4)."""
    rows, cols = _GRID
    h, w = axis.shape
    cells = _water_block_medians(axis, water, rows, cols)
    valid = np.isfinite(cells)
    if valid.sum() < 6:  # too little water for a surface: its median, wherever it is
        return np.full_like(axis, float(np.median(axis[water])) if water.any() else float(np.median(axis)))
    z = np.where(valid, cells, 0.0)
    yy, xx = np.mgrid[0:rows, 0:cols]
    design = np.column_stack((np.ones(rows * cols), (xx.ravel() - (cols - 1) / 2) / (cols / 2),
                              (yy.ravel() - (rows - 1) / 2) / (rows / 2)))
    keep, corr, trend = _sea_side_population(cells, valid, min_evidence), np.zeros_like(z), np.zeros_like(z)
    for _ in range(3):
        coef, *_ = np.linalg.lstsq(design[keep.ravel()], (z - corr).ravel()[keep.ravel()], rcond=None)
        trend = (design @ coef).reshape(z.shape)
        resid = z - trend - corr
        sigma = sea_side_sigma(-resid, keep, "dark")  # oil is above the fit; the sea's spread is below it
        new_keep = valid & (resid < min(1.5 * sigma, 0.5 * min_evidence)) & (resid > -4.0 * sigma)
        if new_keep.sum() < 6:
            break
        keep = new_keep
        corr = normalised_smooth(z - trend, keep, 1.5)
    return cv2.resize((trend + corr).astype(np.float32), (w, h), interpolation=cv2.INTER_LINEAR)


def _water_block_medians(values: np.ndarray, water: np.ndarray, rows: int, cols: int) -> np.ndarray:
    """Median of the water pixels of each of rows x cols blocks (NaN where under half the block is water)."""
    h, w = values.shape
    bh, bw = max(1, h // rows), max(1, w // cols)
    blocks = np.where(water, values, np.nan)[:rows * bh, :cols * bw].reshape(rows, bh, cols, bw)
    flat = np.sort(blocks.transpose(0, 2, 1, 3).reshape(rows, cols, -1), axis=2)  # NaN (not water) sort last
    count = np.count_nonzero(water[:rows * bh, :cols * bw].reshape(rows, bh, cols, bw), axis=(1, 3))
    lo = np.take_along_axis(flat, np.maximum(count - 1, 0)[:, :, None] // 2, axis=2)[:, :, 0]
    hi = np.take_along_axis(flat, (count // 2)[:, :, None], axis=2)[:, :, 0]
    return np.where(count >= 0.5 * bh * bw, 0.5 * (lo.astype(np.float64) + hi), np.nan)


def _sea_side_population(cells: np.ndarray, valid: np.ndarray, min_evidence: float) -> np.ndarray:
    """The cells the first fit starts from: all valid ones, or, when they form two populations
    (Otsu) whose means differ by at least ``min_evidence``, those on the sea side, however few.

    Oil is what departs from the water towards oil's side, so of two populations the water is
    the less oil-like one, whichever covers more of the frame: a slick filling 85 % of the view
    would otherwise be taken for the water and the water for a bright patch.
    """
    values = cells[valid]
    lo, hi = float(values.min()), float(values.max())
    if hi - lo < min_evidence:
        return valid.copy()
    scaled = np.round((values - lo) * (255.0 / (hi - lo))).astype(np.uint8).reshape(1, -1)
    t, _ = cv2.threshold(scaled, 0, 255, cv2.THRESH_BINARY | cv2.THRESH_OTSU)
    cut = lo + t * (hi - lo) / 255.0
    low, high = values[values <= cut], values[values > cut]
    if low.size < 3 or high.size == 0 or float(high.mean() - low.mean()) < min_evidence:
        return valid.copy()
    return valid & (np.where(valid, cells, np.inf) <= cut)


def _sky_rejections(sky: np.ndarray, scale: tuple[float, float]) -> list[Rejected]:
    labels = sky.astype(np.int32)
    ys, xs = np.nonzero(sky)
    bbox = (int(xs.min()), int(ys.min()), int(xs.max() - xs.min() + 1), int(ys.max() - ys.min() + 1))
    blob = Blob(1, int(sky.sum()), bbox, 0.0, 0.0, labels, np.zeros(sky.shape, np.float32))
    reason = f"sky: bright region above the horizon ({sky.mean():.0%} of frame), left out of the water background"
    return [Rejected(to_full(rings, *scale, grow=False), "sky", reason)
            for rings in component_polygons(labels, blob, 0.0, 2.0)]


def detect_segmented(img: np.ndarray, p: DetectorParams, segmenter: Segmenter | None = None) -> Detection:
    """Slicks where the trained segmenter (:mod:`groundstation.perception.segmenter`) gives an oil
    probability above its card's cut: the probability at the working image's size, opened, components under
    the minimum area dropped, outlines with holes scaled to full resolution, border ones partial."""
    h, w = img.shape[:2]
    empty = Detection((), (), w, h, p.modality)
    if img.dtype != np.uint8:
        return replace(empty, note=f"the segmenter needs an 8-bit colour or grey frame, got {img.dtype}")
    small, sx, sy = decimate(img, p)
    grey = small if small.ndim == 2 else cv2.cvtColor(small, cv2.COLOR_BGRA2GRAY if small.shape[2] == 4
                                                      else cv2.COLOR_BGR2GRAY)
    if (note := flat_note(grey.astype(np.float32), grey, img.dtype)):
        return replace(empty, note=note)
    seg = segmenter or load_segmenter()
    sh, sw = small.shape[:2]
    prob = segmenter_probability(img, seg, (sw, sh))
    mask = (prob > seg.threshold).astype(np.uint8)
    if p.open_px > 1:
        mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (p.open_px,) * 2))
    n, labels, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
    slicks = []
    for i in range(1, n):
        x, y, bw, bh, area = (int(v) for v in stats[i])
        if area < p.min_area_frac * sh * sw:
            continue
        confidence = float(prob[labels == i].mean())
        blob = Blob(i, area, (x, y, bw, bh), confidence, 0.0, labels, prob)
        partial = x == 0 or y == 0 or x + bw >= sw or y + bh >= sh
        for rings in component_polygons(labels, blob, p.min_hole_frac * sh * sw, p.simplify_px):
            poly = to_full(rings, sx, sy, grow=True)
            if not poly.is_empty:
                slicks.append(PixelSlick(poly, confidence, partial, float(poly.area)))
    slicks.sort(key=lambda s: -s.area_px)
    note = "" if slicks else ("no region the trained segmenter gives an oil probability above 0.5 "
                              f"(largest probability {float(prob.max()):.2f}) over >= {p.min_area_frac:.1%} of the frame")
    return Detection(tuple(slicks), (), w, h, p.modality, 0.5, math.nan, note, {"slick": len(slicks)})


def detect_oblique(img: np.ndarray, p: DetectorParams) -> Detection:
    """The ``oblique`` modality's colour-axis detector on a validated frame (see the module's docstring)."""
    h, w = img.shape[:2]
    empty = Detection((), (), w, h, p.modality)
    if img.dtype != np.uint8:
        return replace(empty, note=f"the oblique modality needs an 8-bit colour or grey frame, got {img.dtype}")
    small, sx, sy = decimate(img, p)
    lab = _lab(small, p.smooth_sigma_px)
    lum = lab[:, :, 0] * 2.55  # 0..255, for the no-contrast and saturation checks
    if (note := flat_note(lum, lum, img.dtype)):
        return replace(empty, note=note)
    axis = (lab.reshape(-1, 3) @ _OIL_AXIS.astype(np.float32)).reshape(lab.shape[:2])
    sky = sky_mask(lab, axis)
    water = ~sky
    if water.mean() < 0.1:
        return replace(empty, note=f"frame is {sky.mean():.0%} sky: too little water to look at")
    evidence = np.full(axis.shape, -np.inf, np.float32)
    for cue in _cues(lab, axis):
        # each cue in units of its own guard (times min_contrast, so the threshold keeps CIELAB-like
        # units): the max of two noisy cues would otherwise hide the noise on the sea side
        departure = cue - water_background(cue, water, p.min_contrast)
        departure[sky] = 0.0
        guard = max(p.min_contrast, p.k_sigma * noise_rel(departure))
        np.maximum(evidence, departure * np.float32(p.min_contrast / guard), out=evidence)
    j = judge((evidence,), lum, p, (sx, sy), opposite=True)
    if sky.any():
        sky_rej = _sky_rejections(sky, (sx, sy))
        j.add(sky_rej, {"sky": len(sky_rej)})
    note = "" if j.slicks else (f"no region departing from the water's colour towards oil's (darker, browner) by "
                                f">= {j.threshold:.1f} (CIELAB units scaled to each cue's guard, noise {j.noise:.1f}) "
                                f"passed the decoy checks")
    return Detection(tuple(j.slicks), tuple(j.rejected), w, h, p.modality, j.threshold, j.noise, note, j.counts)
