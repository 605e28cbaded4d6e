"""Frame -> slick polygons in pixels, plus the decoys it rejected and why (thesis 5.3, improved).

This module is the public entry (:func:`detect`, :func:`slick_mask`, the Otsu baseline) and re-exports
the detector's names; each step lives in the module named in brackets.

Pipeline (one :class:`DetectorParams` per modality, never per image; ``params``):

1. **Validate** the frame (``working_image``): 8-bit BGR / BGRA / grey, 16-bit grey (thermal or
   SAR). Anything else raises :class:`~groundstation.errors.PerceptionError` saying what it was.
2. **Working image** (``working_image``): the frame decimated by an integer factor (area
   averaging, or bilinear for factors >= 3, which is 10x cheaper) so its longest side is about
   ``working_size_px``, then the oil channel (grey luminance) (detection cost no longer depends on the
   sensor's resolution), then a light Gaussian to tame speckle and sensor noise.
3. **Robust background** (``background``): on a coarse grid of block medians, a plane plus a
   smooth local correction (normalised convolution), refitted iteratively while dropping samples on
   the oil side by more than 1.5 sigma or half the minimum contrast (so a slick covering most
   of the frame does not drag it) and bright outliers (glint, foam, hulls). It
   follows illumination gradients and sun sheen.
4. **Contrast** = (background - value) / background for dark oil (mirrored for
   bright). The threshold (``threshold``) is Otsu's on the positive contrast, never below a guard:
   ``max(min_contrast, k_sigma * noise)``, where the noise is measured on the sea side
   of the background. Pure sea, pure noise, flat frames: no region passes -> an empty
   result whose ``note`` says why.
5. **Morphology** (open, close; ``threshold``), connected components (``blobs``: largest first;
   costly statistics only when a rule asks), contours with holes (``outlines``: ``RETR_CCOMP``),
   simplification (``approxPolyDP``), grown half a pixel onto the pixels' edges and
   scaled back to full-resolution pixel coordinates.
6. **Decoys** (``decoys``), in this order: *glint* (small and saturated), *thin* (mean width of a
   few pixels), *vessel* (compact and solid with a much higher peak contrast than
   oil, or a compact hull around a bright superstructure), *shading* (the contrast
   step across the outline is a small fraction of the contrast inside: swell, sheen,
   cloud shadow). Opposite-polarity blobs (glint specks, foam streaks, white hulls in
   the visible) are sorted into glint / foam / vessel / patch by size, elongation and
   solidity and reported. Contours touching the image border are flagged ``partial``.

Steps 4 to 6 run in ``judge``, which the ``oblique`` modality (``oblique``) shares; the results'
value types are in ``detection``. Every module named here is ``groundstation.perception.<name>``.
"""

from __future__ import annotations

from dataclasses import replace

import cv2
import numpy as np
from shapely.geometry import Polygon

from groundstation.perception.background import background, background_fit
from groundstation.perception.detection import Detection, PixelSlick, Rejected
from groundstation.perception.judge import Judged, judge
from groundstation.perception.oblique import detect_oblique
from groundstation.perception.params import PARAMS, DetectorParams, Modality, Polarity, params_for
from groundstation.perception.threshold import bounded_texture
from groundstation.perception.working_image import check_frame, decimate, flat_note, working_channel

__all__ = ["PARAMS", "Detection", "DetectorParams", "Judged", "Modality", "PixelSlick", "Polarity", "Rejected",
           "decimate", "detect", "flat_note", "judge", "otsu_baseline_mask", "params_for", "slick_mask"]


def detect(frame: np.ndarray, modality: str = "visible", params: DetectorParams | None = None,
           metres_per_px: float | None = None) -> Detection:
    """Slick polygons (full-resolution pixels) and rejected decoys in one frame.

    ``metres_per_px``: the frame's ground sample distance at its centre, when the pose is known
    (``camera.ground_sample_distance_m``). A dark region then too large in square metres for a hull
    (``vessel_max_area_m2``) is never rejected as a vessel: in pixels alone a 1000 m2 slick from
    60-120 m is as compact, solid and dark as a hull from 30 m.

    Raises PerceptionError for a frame that is not an image; returns an empty
    Detection with a ``note`` for one that shows no oil (flat, pure sea, pure noise).
    """
    p = params or params_for(modality)
    img = check_frame(frame)
    if p.modality == "oblique":
        return detect_oblique(img, p)
    h, w = img.shape[:2]
    smooth, raw, sx, sy = working_channel(img, p)
    empty = Detection((), (), w, h, p.modality)
    if (note := flat_note(smooth, raw, img.dtype)):
        return replace(empty, note=note)
    bg, dropped = background_fit(smooth, p.polarity, p.min_contrast)
    if float(np.median(bg[::8, ::8])) < 4.0:
        return replace(empty, note="frame is too dark to compare with a sea background")
    rel = (bg - smooth) / np.maximum(bg, 4.0)
    if p.swell_cells > 1 and p.polarity == "dark":
        rel = _swell_proof(smooth, rel, dropped, p)
    sides = {"dark": (rel,), "bright": (-rel,), "both": (rel, -rel)}[p.polarity]
    px_area_m2 = None if metres_per_px is None else float(metres_per_px) ** 2 * sx * sy
    j = judge(sides, raw, p, (sx, sy), opposite=p.polarity != "both", px_area_m2=px_area_m2)
    note = "" if j.slicks else (f"no region {'darker' if p.polarity == 'dark' else 'brighter'} than the sea background "
                                f"by >= {j.threshold:.3f} (noise {j.noise:.3f}) passed the decoy checks")
    return Detection(tuple(j.slicks), tuple(j.rejected), w, h, p.modality, j.threshold, j.noise, note, j.counts)


def _swell_proof(smooth: np.ndarray, rel: np.ndarray, dropped: float, p: DetectorParams) -> np.ndarray:
    """The contrast against the background fitted on k x k cell medians when the sea shows swell: its sea
    side is bounded against either background (when the first fit rode the crests, only the second
    shows it; that fit dropped many cells, so the second is tried only then or when the first is bounded)."""
    bounded = bounded_texture(rel)
    if not bounded and dropped <= 0.15:
        return rel
    bg = background(smooth, p.polarity, p.min_contrast, p.swell_cells)
    rel_swell = (bg - smooth) / np.maximum(bg, 4.0)
    return rel_swell if bounded or bounded_texture(rel_swell) else rel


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
    img = check_frame(frame)
    grey = img if img.ndim == 2 else cv2.cvtColor(img, cv2.COLOR_BGRA2GRAY if img.shape[2] == 4 else cv2.COLOR_BGR2GRAY)
    if grey.dtype != np.uint8:
        grey = cv2.normalize(grey, None, 0, 255, cv2.NORM_MINMAX).astype(np.uint8)
    t, _ = cv2.threshold(grey, 0, 255, cv2.THRESH_BINARY | cv2.THRESH_OTSU)
    return ((grey <= t) if dark else (grey > t)).astype(np.uint8)
