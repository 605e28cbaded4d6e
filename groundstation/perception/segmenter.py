"""A trained oil segmenter for colour photos: a compact U-Net run through OpenCV's DNN module.

The network (``models/oil_segmenter.onnx``, 1.7 MB of float32 weights) was trained from
scratch by ``scripts/train_detector.py`` on the OilSpillNet training split (see
``models/oil_segmenter.json``, its card: data hashes, seed, steps, validation figures, and
docs/perception.md, "Trained segmenter"). It reads a BGR frame downscaled so its long side is
``long_side`` pixels (each side a multiple of ``2 ** poolings``, from the card) and gives a per-pixel oil
logit; the probability is upsampled back to the frame's size.

When the card names a pixel classifier (``pixel_model``: gradient-boosted trees on colour and
texture, :mod:`groundstation.perception.pixels`), the oil probability is the blend
``weight x trees + (1 - weight) x U-Net`` at the pixel classifier's working size, cut at the card's
``threshold``; weight and cut were chosen on the validation cut by the training script.

Pure functions of (frame, network): :func:`to_blob` (the input the network was trained on;
the training script uses the same function), :func:`probability`, :func:`segment`. The network
is loaded once per process and model path by :func:`load` (cached). OpenCV's ``dnn.Net`` is not
safe to share between threads, so :class:`Segmenter` serialises its calls with a lock.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import threading
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from groundstation.errors import PerceptionError
from groundstation.perception import pixels

MODEL_DIR = Path(__file__).resolve().parent / "models"
MODEL_PATH = MODEL_DIR / "oil_segmenter.onnx"
#: Long side of the network's input unless the model card says otherwise.
DEFAULT_LONG_SIDE = 160
#: Probability above which a pixel is oil (the training script's Dice/BCE loss is calibrated around it).
THRESHOLD = 0.5
DEFAULT_MULTIPLE = 16


def input_size(height: int, width: int, long_side: int = DEFAULT_LONG_SIDE,
               multiple: int = DEFAULT_MULTIPLE) -> tuple[int, int]:
    """(rows, cols) of the network input for a frame: long side about ``long_side``, aspect kept as
    nearly as sides that are multiples of ``multiple`` allow."""
    scale = long_side / max(height, width)
    rows = max(multiple, int(round(height * scale / multiple)) * multiple)
    cols = max(multiple, int(round(width * scale / multiple)) * multiple)
    return rows, cols


def as_bgr8(image: np.ndarray) -> np.ndarray:
    """An 8-bit grey / BGR / BGRA frame as 8-bit BGR; anything else raises PerceptionError saying what it was."""
    if not isinstance(image, np.ndarray) or image.dtype != np.uint8 or image.size == 0:
        what = f"{image.dtype} array" if isinstance(image, np.ndarray) else type(image).__name__
        raise PerceptionError(f"the segmenter needs an 8-bit grey, BGR or BGRA image, got {what}")
    if image.ndim == 2:
        return cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)
    if image.ndim == 3 and image.shape[2] == 4:
        return cv2.cvtColor(image, cv2.COLOR_BGRA2BGR)
    if image.ndim == 3 and image.shape[2] == 3:
        return image
    raise PerceptionError(f"the segmenter needs an 8-bit grey, BGR or BGRA image, got shape {image.shape}")


#: Input channel sets (the card's ``input_features``): the BGR frame, optionally with its CIE Lab
#: colour (OpenCV's 8-bit Lab) and a local-texture channel (standard deviation of grey in a 5 x 5 window).
FEATURES = {"bgr": 3, "bgr+lab": 6, "bgr+lab+tex": 7}


def features(small: np.ndarray, kind: str = "bgr") -> np.ndarray:
    """(rows, cols, channels) float32 network input for an already downscaled 8-bit BGR image:
    BGR / 255 - 0.5, then for ``bgr+lab`` Lab / 255 - 0.5, for ``bgr+lab+tex`` also 4 x the local
    standard deviation of grey / 255 (5 x 5 box). The training script calls this on its crops."""
    if kind not in FEATURES:
        raise PerceptionError(f"unknown segmenter input features {kind!r} (known: {', '.join(FEATURES)})")
    scale, half = np.float32(1.0 / 255.0), np.float32(0.5)
    planes = [small.astype(np.float32) * scale - half]
    if kind != "bgr":
        planes.append(cv2.cvtColor(small, cv2.COLOR_BGR2Lab).astype(np.float32) * scale - half)
    if kind == "bgr+lab+tex":
        grey = cv2.cvtColor(small, cv2.COLOR_BGR2GRAY).astype(np.float32) * scale
        mean, sq = cv2.blur(grey, (5, 5)), cv2.blur(grey * grey, (5, 5))
        planes.append((4.0 * np.sqrt(np.maximum(sq - mean * mean, 0.0)))[..., None])
    return planes[0] if len(planes) == 1 else np.concatenate(planes, axis=2)


def to_blob(image: np.ndarray, long_side: int = DEFAULT_LONG_SIDE, multiple: int = DEFAULT_MULTIPLE,
            kind: str = "bgr") -> np.ndarray:
    """The network's input: float32 NCHW (1, channels, rows, cols) from :func:`features` of the frame
    downscaled by area averaging (the training photos, 256 px, exactly so)."""
    bgr = as_bgr8(image)
    small = downscaled(bgr, *input_size(bgr.shape[0], bgr.shape[1], long_side, multiple))
    return np.ascontiguousarray(features(small, kind).transpose(2, 0, 1)[None])


def downscaled(bgr: np.ndarray, rows: int, cols: int) -> np.ndarray:
    """The frame area-averaged to (rows, cols) (unchanged when already that size). A large frame goes
    bilinear to twice the size first (cheap), then 2 x 2 area averaging (OpenCV's fast integer path):
    area averaging straight from 1288 x 964 costs about 10 ms, this under 1 ms."""
    if (rows, cols) == bgr.shape[:2]:
        return bgr
    if min(bgr.shape[0] / rows, bgr.shape[1] / cols) > 2.0:
        bgr = cv2.resize(bgr, (2 * cols, 2 * rows), interpolation=cv2.INTER_LINEAR)
    return cv2.resize(bgr, (cols, rows), interpolation=cv2.INTER_AREA)


@dataclass
class Segmenter:
    """A loaded network and its card; call :meth:`logits` (thread-safe)."""

    net: Any
    path: Path
    card: dict[str, Any]
    long_side: int = DEFAULT_LONG_SIDE
    multiple: int = DEFAULT_MULTIPLE
    kind: str = "bgr"
    #: The pixel classifier blended in (None: the U-Net alone), its weight, and the probability cut.
    pixels: Any = None
    blend_weight: float = 0.0
    threshold: float = THRESHOLD
    _lock: threading.Lock = field(default_factory=threading.Lock, repr=False)

    def network_alone(self) -> Segmenter:
        """The same network (and lock) without the pixel classifier's blend, cut at 0.5."""
        return dataclasses.replace(self, pixels=None, blend_weight=0.0, threshold=THRESHOLD)

    def blob(self, image: np.ndarray) -> np.ndarray:
        """The network's input for one frame (:func:`to_blob` at this network's size)."""
        return to_blob(image, self.long_side, self.multiple, self.kind)

    def logits(self, blob: np.ndarray) -> np.ndarray:
        """(rows, cols) float32 logits for one (1, channels, rows, cols) blob."""
        with self._lock:
            self.net.setInput(blob)
            out = self.net.forward()
        return np.asarray(out, np.float32).reshape(blob.shape[2], blob.shape[3])


@functools.lru_cache(maxsize=4)
def load(path: str | Path = MODEL_PATH) -> Segmenter:
    """The network at ``path`` (default: the shipped one) and its JSON card beside it, loaded once per process."""
    path = pixels.model_file(path, "the oil segmenter model")
    try:
        net = cv2.dnn.readNetFromONNX(str(path))
    except cv2.error as exc:
        raise PerceptionError(f"OpenCV cannot read the oil segmenter model {path}: {exc}") from exc
    card_path = path.with_suffix(".json")
    card = json.loads(card_path.read_text()) if card_path.is_file() else {}
    seg = Segmenter(net, path, card, int(card.get("input_long_side_px", DEFAULT_LONG_SIDE)),
                    int(card.get("input_multiple_px", DEFAULT_MULTIPLE)), str(card.get("input_features", "bgr")))
    blend = card.get("blend")
    if blend:
        seg.pixels = pixels.load(path.with_name(blend["pixel_model"]))
        seg.blend_weight, seg.threshold = float(blend["weight"]), float(blend["threshold"])
    return seg


def _sigmoid(x: np.ndarray) -> np.ndarray:
    return (1.0 / (1.0 + np.exp(-np.clip(x, -30.0, 30.0)))).astype(np.float32)


def _blended(bgr: np.ndarray, seg: Segmenter) -> np.ndarray:
    """The blend of the pixel classifier and the U-Net, at the classifier's working size."""
    rows, cols = pixels.work_size(*bgr.shape[:2])
    work = downscaled(bgr, rows, cols)
    unet = _sigmoid(cv2.resize(seg.logits(seg.blob(work)), (cols, rows), interpolation=cv2.INTER_LINEAR))
    weight = np.float32(seg.blend_weight)
    return weight * seg.pixels.probability(work) + (np.float32(1.0) - weight) * unet


def probability(image: np.ndarray, segmenter: Segmenter | None = None,
                size: tuple[int, int] | None = None) -> np.ndarray:
    """Per-pixel oil probability (float32 0..1) at the image's own size, or at ``size`` (cols, rows)."""
    seg = segmenter or load()
    bgr = as_bgr8(image)
    w, h = size or (bgr.shape[1], bgr.shape[0])
    if seg.pixels is not None:
        return cv2.resize(_blended(bgr, seg), (w, h), interpolation=cv2.INTER_LINEAR)
    logit = seg.logits(seg.blob(bgr))
    return _sigmoid(cv2.resize(logit, (w, h), interpolation=cv2.INTER_LINEAR))


def segment(image: np.ndarray, segmenter: Segmenter | None = None, threshold: float | None = None) -> np.ndarray:
    """The oil mask (uint8 0/1, the image's size): the probability upsampled, above ``threshold``
    (default: the card's cut, 0.5 for a U-Net alone).

    For a U-Net alone the upsampled logit is cut at the threshold's logit: the same as cutting the
    probability, without the exponential over every full-resolution pixel.
    """
    seg = segmenter or load()
    bgr = as_bgr8(image)
    h, w = bgr.shape[:2]
    cut_p = seg.threshold if threshold is None else threshold
    if seg.pixels is not None:
        return (probability(bgr, seg) > cut_p).astype(np.uint8)
    logit = seg.logits(seg.blob(bgr))
    cut = float(np.log(cut_p / (1.0 - cut_p)))
    full = cv2.resize(logit, (w, h), interpolation=cv2.INTER_LINEAR)
    return (full > cut).astype(np.uint8)
