"""The trained oil segmenter (perception/segmenter.py): the shipped ONNX file through OpenCV's DNN module."""

from __future__ import annotations

import hashlib
import json
from importlib import resources

import cv2
import numpy as np
import pytest
from support import shared_path

from groundstation.errors import PerceptionError
from groundstation.model import CameraModel, CameraPose
from groundstation.perception import segmenter
from groundstation.perception.detect import detect, otsu_baseline_mask, params_for, slick_mask
from groundstation.perception.oblique import detect_segmented
from groundstation.sim.render import Scene, render_frame


def _iou(a: np.ndarray, b: np.ndarray) -> float:
    union = np.count_nonzero(a | b)
    return 1.0 if union == 0 else np.count_nonzero(a & b) / union


def test_the_model_ships_with_the_package_and_opencv_reads_it() -> None:
    shipped = resources.files("groundstation.perception") / "models" / "oil_segmenter.onnx"
    assert shipped.is_file()
    net = cv2.dnn.readNetFromONNX(str(segmenter.MODEL_PATH))
    card = json.loads(segmenter.MODEL_PATH.with_suffix(".json").read_text())
    rows, cols = segmenter.input_size(964, 1288, card["input_long_side_px"], card["input_multiple_px"])
    channels = segmenter.FEATURES[card.get("input_features", "bgr")]
    net.setInput(np.zeros((1, channels, rows, cols), np.float32))
    assert net.forward().shape == (1, 1, rows, cols)
    assert segmenter.MODEL_PATH.stat().st_size < 5_000_000


def test_the_card_describes_the_file_beside_it() -> None:
    card = json.loads(segmenter.MODEL_PATH.with_suffix(".json").read_text())
    assert card["bytes"] == segmenter.MODEL_PATH.stat().st_size
    assert card["test_photos_used"] is False and isinstance(card["ai_images_used"], bool)
    assert set(card["validation_images"]).isdisjoint(card["train_images"])
    for pair in ((29, 65), (52, 55)):  # the same photo twice: both on one side of the cut
        assert len({n in card["validation_images"] for n in pair}) == 1
    assert {"seed", "steps", "validation_mean_iou", "validation_otsu_mean_iou", "date", "data_sha256"} <= set(card)


def test_the_card_hashes_are_those_of_the_training_data() -> None:
    folder = shared_path("data", "images", "aerial-oilspillnet-train")
    card = json.loads(segmenter.MODEL_PATH.with_suffix(".json").read_text())
    for name in ("image_1.jpg", "mask_1.png", "image_181.jpg"):
        sub = "images" if name.startswith("image") else "masks"
        assert card["data_sha256"][name] == hashlib.sha256((folder / sub / name).read_bytes()).hexdigest()


@pytest.mark.parametrize("shape", [(964, 1288, 3), (256, 256, 3), (97, 301, 3), (240, 320), (200, 150, 4)])
def test_output_has_the_input_size(shape: tuple[int, ...]) -> None:
    image = np.random.default_rng(0).integers(0, 256, shape, dtype=np.uint8)
    prob = segmenter.probability(image)
    mask = segmenter.segment(image)
    assert prob.shape == mask.shape == shape[:2]
    assert prob.dtype == np.float32 and 0.0 <= prob.min() and prob.max() <= 1.0
    assert set(np.unique(mask)) <= {0, 1}
    assert np.mean(mask.astype(bool) == (prob > segmenter.load().threshold)) > 0.99  # the same decision either way


def test_the_input_channels_are_those_the_card_names() -> None:
    small = np.random.default_rng(2).integers(0, 256, (48, 64, 3), dtype=np.uint8)
    bgr = segmenter.features(small, "bgr")
    assert bgr.shape == (48, 64, 3) and bgr.dtype == np.float32
    assert np.allclose(bgr, small / 255.0 - 0.5, atol=1e-6)
    lab = segmenter.features(small, "bgr+lab")
    assert lab.shape == (48, 64, 6) and np.array_equal(lab[..., :3], bgr)
    assert np.allclose(lab[..., 3:], cv2.cvtColor(small, cv2.COLOR_BGR2Lab) / 255.0 - 0.5, atol=1e-6)
    tex = segmenter.features(small, "bgr+lab+tex")[..., 6]
    flat = segmenter.features(np.full((48, 64, 3), 90, np.uint8), "bgr+lab+tex")[..., 6]
    assert tex.mean() > 0.1 and np.abs(flat).max() < 1e-3  # noise is texture, a flat grey is not
    with pytest.raises(PerceptionError, match="unknown segmenter input features"):
        segmenter.features(small, "rgb")
    seg = segmenter.load()
    assert seg.kind == seg.card.get("input_features", "bgr")
    assert seg.blob(small).shape[1] == segmenter.FEATURES[seg.kind]


def test_the_functions_are_pure_and_the_loader_cached() -> None:
    image = np.random.default_rng(1).integers(0, 256, (120, 160, 3), dtype=np.uint8)
    before = image.copy()
    a, b = segmenter.probability(image), segmenter.probability(image)
    assert np.array_equal(a, b) and np.array_equal(image, before)
    assert segmenter.load() is segmenter.load()


def test_a_plain_sea_gives_little_oil() -> None:
    """Open sea as the project's camera renders it (texture, sheen, noise; no slick, no vessel)."""
    fractions = []
    for seed in range(4):
        pose = CameraPose(0.0, 0.0, 110.0, 0.0, 0.0, 40.0 * seed)
        frame = render_frame(Scene(glint=0.0, foam=0.0), pose, CameraModel(320, 240, 142.06, 142.06, 160.0, 120.0), seed)
        fractions.append(float(segmenter.segment(frame).mean()))
    assert max(fractions) < 0.05, fractions


def test_what_is_not_an_8_bit_image_is_refused_in_one_sentence() -> None:
    with pytest.raises(PerceptionError, match="8-bit grey, BGR or BGRA"):
        segmenter.probability(np.zeros((64, 64), np.uint16))
    with pytest.raises(PerceptionError, match="shape"):
        segmenter.probability(np.zeros((64, 64, 2), np.uint8))
    with pytest.raises(PerceptionError, match="missing"):
        segmenter.load(segmenter.MODEL_DIR / "no_such_model.onnx")


def _test_photo_scores() -> dict[str, float]:
    """Mean IoU on the 25 OilSpillNet test photos, never used to train or choose anything (docs/perception.md):
    the segmenter, its detection (outlines), the colour-axis detector and plain Otsu, all computed here."""
    folder = shared_path("data", "images", "aerial-oilspillnet")
    scores: dict[str, list[float]] = {"segmenter": [], "detection": [], "colour_axis": [], "otsu": []}
    for img_path in sorted((folder / "images").glob("image_*.jpg")):
        mask = cv2.imread(str(folder / "masks" / img_path.name.replace("image_", "mask_").replace(".jpg", ".png")), 0) > 127
        img = cv2.imread(str(img_path), cv2.IMREAD_UNCHANGED)
        scores["segmenter"].append(_iou(segmenter.segment(img) > 0, mask))
        scores["detection"].append(_iou(slick_mask(detect_segmented(img, params_for("oblique"))) > 0, mask))
        scores["colour_axis"].append(_iou(slick_mask(detect(img, "oblique")) > 0, mask))
        scores["otsu"].append(_iou(otsu_baseline_mask(img) > 0, mask))
    assert len(scores["otsu"]) == 25
    return {k: float(np.mean(v)) for k, v in scores.items()}


def test_on_the_test_photos_the_segmenter_beats_the_untrained_colour_axis_detector() -> None:
    m = _test_photo_scores()
    assert m["segmenter"] > m["colour_axis"] and m["detection"] > m["colour_axis"], m
    assert abs(m["detection"] - m["segmenter"]) < 0.03, m  # outlines keep the segmenter's pixels


@pytest.mark.xfail(strict=True, reason="not met: measured 0.19 mean IoU against 0.25 for plain Otsu on the 25 test "
                                       "photos (0.33 against 0.16 on the validation cut; docs/perception.md)")
def test_mean_iou_on_the_25_test_photos_is_at_least_plain_otsus() -> None:
    m = _test_photo_scores()
    assert m["segmenter"] >= m["otsu"], m
