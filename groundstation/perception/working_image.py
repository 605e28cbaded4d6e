"""Steps 1 and 2 of the detector: validate the frame, decimate it to the working image, take its oil channel."""

from __future__ import annotations

import math

import cv2
import numpy as np

from groundstation.errors import PerceptionError
from groundstation.perception.params import DetectorParams

MIN_SIDE_PX = 16


def check_frame(frame: object) -> np.ndarray:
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
    if min(frame.shape[:2]) < MIN_SIDE_PX:
        raise PerceptionError(f"frame {frame.shape[1]} x {frame.shape[0]} is too small (min side {MIN_SIDE_PX} px)")
    return frame


def decimate(frame: np.ndarray, params: DetectorParams) -> tuple[np.ndarray, float, float]:
    """The frame decimated by an integer factor so its longest side is about ``working_size_px``;
    scales x and y back to full resolution."""
    h, w = frame.shape[:2]
    factor = max(1, math.ceil(max(h, w) / params.working_size_px - 0.15))  # integer: OpenCV's fast area path
    size = (max(MIN_SIDE_PX, w // factor), max(MIN_SIDE_PX, h // factor))
    # bilinear decimation (every pixel of the working image averages 2 x 2 source pixels) costs a
    # tenth of area averaging on big frames; the Gaussian that follows finishes the anti-aliasing
    small = cv2.resize(frame, size, interpolation=cv2.INTER_LINEAR if factor >= 3 else cv2.INTER_AREA) \
        if factor > 1 else frame
    return small, w / size[0], h / size[1]


def working_channel(frame: np.ndarray, params: DetectorParams) -> tuple[np.ndarray, np.ndarray, float, float]:
    """(smoothed channel, raw channel) at working resolution, scales x and y to full resolution."""
    small, sx, sy = decimate(frame, params)
    if small.ndim == 3:
        small = cv2.cvtColor(small, cv2.COLOR_BGRA2GRAY if small.shape[2] == 4 else cv2.COLOR_BGR2GRAY)
    raw = small.astype(np.float32)
    if frame.dtype == np.uint16:
        raw *= 255.0 / 65535.0
    smooth = cv2.GaussianBlur(raw, (0, 0), params.smooth_sigma_px) if params.smooth_sigma_px > 0 else raw
    return smooth, raw, sx, sy


def flat_note(smooth: np.ndarray, raw: np.ndarray, dtype: np.dtype) -> str:
    """Why a frame without contrast (1st to 99th percentile within 2 grey levels / 8 raw counts) shows nothing."""
    lo, hi = np.percentile(smooth[::3, ::3], (1, 99))
    if float(hi - lo) < (2.0 if dtype == np.uint8 else 8.0 * 255.0 / 65535.0):
        return f"frame has no contrast (values {raw.min():.0f}..{raw.max():.0f} of 255)"
    return ""
