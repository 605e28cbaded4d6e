"""The pixel classifier blended into the oil segmenter (perception/pixels.py): its features, the shipped
trees through onnxruntime, and the blend the card describes, recomputed on the validation cut."""

from __future__ import annotations

import json
from importlib import resources

import cv2
import numpy as np
import pytest
from support import shared_path

from groundstation.errors import PerceptionError
from groundstation.perception import pixels, segmenter

CARD = json.loads(segmenter.MODEL_PATH.with_suffix(".json").read_text())


def _iou(a: np.ndarray, b: np.ndarray) -> float:
    union = np.count_nonzero(a | b)
    return 1.0 if union == 0 else np.count_nonzero(a & b) / union


def test_features_are_one_row_per_grid_pixel_in_the_named_order() -> None:
    work = np.random.default_rng(0).integers(0, 256, (192, 256, 3), dtype=np.uint8)
    f = pixels.features(work)
    assert f.shape == (192 // pixels.STRIDE, 256 // pixels.STRIDE, len(pixels.NAMES)) and f.dtype == np.float32
    assert np.isfinite(f).all()
    names = list(pixels.NAMES)
    off = pixels.STRIDE // 2
    assert np.array_equal(f[..., names.index("R")], work[off::pixels.STRIDE, off::pixels.STRIDE, 2])
    assert f[..., names.index("row")].min() > 0 and f[..., names.index("row")].max() < 1
    ranks = f[..., [names.index(f"{c}_rank") for c in ("L", "a", "b", "S")]]
    assert 0 < ranks.min() and ranks.max() < 1


def test_rank_features_do_not_change_with_the_exposure_but_colour_does() -> None:
    """A darker photo of the same scene: colour moves, each pixel's rank in its photo stays."""
    rng = np.random.default_rng(1)
    work = cv2.GaussianBlur(rng.integers(40, 200, (128, 128, 3), dtype=np.uint8), (0, 0), 3)
    darker = (work.astype(np.float32) * 0.6).astype(np.uint8)
    a, b = pixels.features(work), pixels.features(darker)
    rank_l, value = pixels.NAMES.index("L_rank"), pixels.NAMES.index("V")
    assert np.corrcoef(a[..., rank_l].ravel(), b[..., rank_l].ravel())[0, 1] > 0.97
    assert np.abs(a[..., value] - b[..., value]).mean() > 30


def test_sides_that_are_not_multiples_of_the_stride_are_refused() -> None:
    with pytest.raises(PerceptionError, match="multiples of 4"):
        pixels.features(np.zeros((130, 128, 3), np.uint8))
    assert pixels.work_size(964, 1288) == (192, 256) and pixels.work_size(256, 256) == (256, 256)
    assert all(v % pixels.STRIDE == 0 for v in pixels.work_size(97, 301))


def test_the_card_describes_the_trees_beside_the_network() -> None:
    blend = CARD["blend"]
    path = segmenter.MODEL_DIR / blend["pixel_model"]
    assert (resources.files("groundstation.perception") / "models" / blend["pixel_model"]).is_file()
    assert blend["bytes"] == path.stat().st_size < 5_000_000
    assert blend["features"] == list(pixels.NAMES) and blend["stride_px"] == pixels.STRIDE
    assert blend["work_long_side_px"] == pixels.WORK_LONG_SIDE and blend["test_photos_used"] is False
    assert set(blend["train_images"]).isdisjoint(CARD["validation_images"])
    scored = {(r["weight"], r["threshold"]): r["validation_mean_iou"] for r in blend["scored"]}
    assert scored[(blend["weight"], blend["threshold"])] == max(scored.values()) == blend["validation_mean_iou"]
    seg = segmenter.load()
    assert seg.pixels is not None and (seg.blend_weight, seg.threshold) == (blend["weight"], blend["threshold"])
    model = pixels.load(path)
    prob = model.classify(np.zeros((5, len(pixels.NAMES)), np.float32))
    assert prob.shape == (5,) and ((0 <= prob) & (prob <= 1)).all()


def test_a_missing_or_broken_tree_file_is_one_sentence(tmp_path) -> None:
    with pytest.raises(PerceptionError, match="missing"):
        pixels.load(tmp_path / "none.onnx")
    broken = tmp_path / "broken.onnx"
    broken.write_bytes(b"not a model")
    with pytest.raises(PerceptionError, match="onnxruntime cannot read"):
        pixels.load(broken)


def test_the_blend_on_the_validation_cut_is_the_cards_and_beats_the_network_alone() -> None:
    """The shipped files through OpenCV and onnxruntime, on the validation photos named in the card:
    the figure the training script chose the blend by, and above the U-Net alone and plain Otsu."""
    folder = shared_path("data", "images", "aerial-oilspillnet-train")
    seg = segmenter.load()
    blended, alone = [], []
    unet = seg.network_alone()
    for n in CARD["validation_images"]:
        img = cv2.imread(str(folder / "images" / f"image_{n}.jpg"), cv2.IMREAD_COLOR)
        mask = cv2.imread(str(folder / "masks" / f"mask_{n}.png"), cv2.IMREAD_GRAYSCALE) > 127
        blended.append(_iou(segmenter.segment(img) > 0, mask))
        alone.append(_iou(segmenter.segment(img, unet) > 0, mask))
    assert abs(np.mean(blended) - CARD["blend"]["validation_mean_iou"]) < 0.005, np.mean(blended)
    assert abs(np.mean(alone) - CARD["validation_mean_iou"]) < 0.005, np.mean(alone)
    assert np.mean(blended) >= np.mean(alone) + 0.02 > CARD["validation_otsu_mean_iou"] + 0.02
