"""A per-pixel oil classifier for colour photos: gradient-boosted trees on colour and local texture.

The trees (``models/oil_pixels.onnx``, scikit-learn's ``HistGradientBoostingClassifier`` exported by
skl2onnx) were trained by ``scripts/train_detector.py --pixel-model`` on the same training split and
validation cut as the U-Net; :mod:`groundstation.perception.segmenter` blends the two probabilities
(weight and cut in the U-Net's card, chosen on the validation cut). OpenCV's DNN module has no tree
operators, so this model runs through onnxruntime.

Pure: :func:`features` (the classifier's input, also used by the training script), :func:`work_size`
(the working image's size). The model is loaded once per process by :func:`load`.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from groundstation.errors import PerceptionError

MODEL_PATH = Path(__file__).resolve().parent / "models" / "oil_pixels.onnx"
#: The features are computed on the frame area-downscaled to this long side (the training photos: 256 px).
WORK_LONG_SIDE = 256
#: The pixels classified: every ``STRIDE``-th of the working image in each direction, from ``STRIDE // 2``
#: (the rest interpolated: the masks are blobby); the coarse features are computed at that grid's size.
STRIDE = 4
#: Smoothing of the classified probability at the working size (pixels).
SMOOTH_SIGMA = 2.0
#: Scales (pixels at the working size) of the smoothed colour and local texture features; the first is
#: computed at the working size, the others on the image area-downscaled to the grid (scale / STRIDE).
SCALES = (2, 4, 8, 16)
#: Names of the feature planes, in order (36).
NAMES = (("B", "G", "R", "L", "a", "b", "S", "V")
         + tuple(f"{c}_{k}" for c in ("L", "a", "b", "S") for k in ("robust_z", "rank"))
         + tuple(f"{c}_{s}" for s in SCALES for c in ("L_smooth", "a_smooth", "b_smooth", "L_std"))
         + ("grad", "grad_6", "row", "col"))


def _rank(channel8: np.ndarray) -> np.ndarray:
    """Each pixel's mid-rank in its image (0..1), from the 8-bit histogram."""
    hist = np.bincount(channel8.ravel(), minlength=256).astype(np.float32)
    cdf = (np.cumsum(hist) - 0.5 * hist) / channel8.size
    return cdf[channel8]


def work_size(height: int, width: int, long_side: int = WORK_LONG_SIDE) -> tuple[int, int]:
    """(rows, cols) of the working image: long side ``long_side`` (a 256 px photo stays as it is), each
    side a multiple of :data:`STRIDE`."""
    scale = long_side / max(height, width)
    return (max(STRIDE, int(round(height * scale / STRIDE)) * STRIDE),
            max(STRIDE, int(round(width * scale / STRIDE)) * STRIDE))


def grid_sample(plane: np.ndarray) -> np.ndarray:
    """The grid pixels of a plane (or mask) at the working size: every STRIDE-th, from STRIDE // 2."""
    off = STRIDE // 2
    return plane[off::STRIDE, off::STRIDE]


def features(work: np.ndarray) -> np.ndarray:
    """(rows / STRIDE, cols / STRIDE, len(NAMES)) float32 features of the grid pixels of an 8-bit BGR
    image at the working size (:func:`work_size`; sides multiples of STRIDE): colour (BGR, CIE Lab,
    HSV saturation and value), per image robust z-score and rank of L, a, b, S (so the exposure of the
    photo matters less), Lab smoothed at :data:`SCALES` less its image median and the local standard
    deviation of L there, the gradient magnitude (raw and smoothed), and the pixel's row and column as
    fractions of the image (oblique photos: sky at the top)."""
    rows, cols = work.shape[:2]
    if rows % STRIDE or cols % STRIDE:
        raise PerceptionError(f"pixel features need sides that are multiples of {STRIDE}, got {cols} x {rows}")
    lab_full = cv2.cvtColor(work, cv2.COLOR_BGR2Lab).astype(np.float32)
    coarse_bgr = cv2.resize(work, (cols // STRIDE, rows // STRIDE), interpolation=cv2.INTER_AREA)
    coarse_lab = cv2.cvtColor(coarse_bgr, cv2.COLOR_BGR2Lab).astype(np.float32)
    bgr8 = np.ascontiguousarray(grid_sample(work))
    lab8, hsv8 = cv2.cvtColor(bgr8, cv2.COLOR_BGR2Lab), cv2.cvtColor(bgr8, cv2.COLOR_BGR2HSV)
    bgr, lab, hsv = bgr8.astype(np.float32), lab8.astype(np.float32), hsv8.astype(np.float32)
    planes = [bgr[..., 0], bgr[..., 1], bgr[..., 2], lab[..., 0], lab[..., 1], lab[..., 2], hsv[..., 1], hsv[..., 2]]
    for ch, ch8 in ((lab[..., 0], lab8[..., 0]), (lab[..., 1], lab8[..., 1]), (lab[..., 2], lab8[..., 2]),
                    (hsv[..., 1], hsv8[..., 1])):
        med = np.float32(np.median(ch))
        mad = np.float32(np.median(np.abs(ch - med)) + 1.0)
        planes += [(ch - med) / mad, _rank(ch8)]
    medians = [np.float32(np.median(lab[..., k])) for k in range(3)]
    for s in SCALES:
        source, sigma = (lab_full, float(s)) if s == SCALES[0] else (coarse_lab, s / STRIDE)
        pick = grid_sample if source is lab_full else (lambda plane: plane)
        for k in range(3):
            planes.append(pick(cv2.GaussianBlur(source[..., k], (0, 0), sigma)) - medians[k])
        big_l = source[..., 0]
        mean, sq = cv2.GaussianBlur(big_l, (0, 0), sigma), cv2.GaussianBlur(big_l * big_l, (0, 0), sigma)
        planes.append(pick(np.sqrt(np.maximum(sq - mean * mean, 0.0))))
    smooth = cv2.GaussianBlur(lab_full[..., 0], (0, 0), 1.5)
    grad = grid_sample(cv2.magnitude(cv2.Sobel(smooth, cv2.CV_32F, 1, 0), cv2.Sobel(smooth, cv2.CV_32F, 0, 1)))
    planes += [grad, cv2.GaussianBlur(grad, (0, 0), 6.0 / STRIDE)]
    yy, xx = np.mgrid[STRIDE // 2:rows:STRIDE, STRIDE // 2:cols:STRIDE].astype(np.float32)
    planes += [yy / np.float32(rows), xx / np.float32(cols)]
    return np.stack(planes, -1)


@dataclass
class PixelModel:
    """A loaded classifier; :meth:`probability` is thread-safe (onnxruntime's ``run`` is)."""

    session: Any
    path: Path
    input_name: str
    output_name: str

    def classify(self, rows: np.ndarray) -> np.ndarray:
        """P(oil) for (n, features) float32 rows."""
        out = self.session.run([self.output_name], {self.input_name: np.ascontiguousarray(rows, np.float32)})[0]
        return np.asarray(out, np.float32)[:, 1]

    def probability(self, work: np.ndarray) -> np.ndarray:
        """P(oil), float32, at the size of ``work`` (an 8-bit BGR image at the working size): the grid
        classified, upsampled bilinearly and smoothed by :data:`SMOOTH_SIGMA`."""
        sampled = features(work)
        prob = self.classify(sampled.reshape(-1, sampled.shape[-1])).reshape(sampled.shape[:2])
        full = cv2.resize(prob, (work.shape[1], work.shape[0]), interpolation=cv2.INTER_LINEAR)
        return cv2.GaussianBlur(full, (0, 0), SMOOTH_SIGMA)


def model_file(path: str | Path, what: str) -> Path:
    """``path`` as a Path, or PerceptionError saying ``what`` is missing and how to get it back."""
    path = Path(path)
    if not path.is_file():
        raise PerceptionError(f"{what} {path} is missing: reinstall the package or run make train-detector")
    return path


@functools.lru_cache(maxsize=4)
def load(path: str | Path = MODEL_PATH) -> PixelModel:
    """The classifier at ``path`` (default: the shipped one), loaded once per process."""
    path = model_file(path, "the oil pixel classifier")
    try:
        import onnxruntime as ort
    except ImportError as exc:  # a runtime dependency; say so rather than fail obscurely
        raise PerceptionError("the oil pixel classifier needs onnxruntime (pip install onnxruntime)") from exc
    options = ort.SessionOptions()
    options.intra_op_num_threads = 1
    options.inter_op_num_threads = 1
    try:
        session = ort.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])
    except Exception as exc:  # onnxruntime raises its own exception types for a bad file
        raise PerceptionError(f"onnxruntime cannot read the oil pixel classifier {path}: {exc}") from exc
    outputs = [o.name for o in session.get_outputs()]
    output = "probabilities" if "probabilities" in outputs else outputs[-1]
    return PixelModel(session, path, session.get_inputs()[0].name, output)
