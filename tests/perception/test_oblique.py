"""The ``oblique`` modality: colour photos looking obliquely, sky possible (perception/oblique.py)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from shapely.geometry import Polygon
from support import shared_path

from groundstation.model import CameraModel, CameraPose
from groundstation.perception import camera as cam
from groundstation.perception.detect import detect, otsu_baseline_mask, slick_mask
from groundstation.sim.render import Scene, decoy_scene, random_slick, render_frame
from groundstation.sim.render import slick_mask as true_mask

SMALL = CameraModel(320, 240, 142.06, 142.06, 160.0, 120.0)
SQUARE = CameraModel(256, 256, 142.06, 142.06, 128.0, 128.0)

#: Mean IoU of the oblique modality on the 25 aerial photos when it was landed (bench_perception.json)
MEASURED_AERIAL_IOU = 0.1595


def _iou(a: np.ndarray, b: np.ndarray) -> float:
    union = np.count_nonzero(a | b)
    return 1.0 if union == 0 else np.count_nonzero(a & b) / union


def _oblique_pose(rng: np.random.Generator) -> CameraPose:
    """Looking 28 to 50 deg below the horizon: the top of a 320 x 240 frame shows sky."""
    return CameraPose(0.0, 0.0, rng.uniform(40, 120), rng.uniform(-5, 5), rng.uniform(45, 60), rng.uniform(0, 360))


def _sky(frame: np.ndarray, scene: Scene) -> np.ndarray:
    return np.all(np.abs(frame.astype(int) - scene.sky_bgr) <= 12, axis=2)


def test_oblique_frames_slick_found_and_sky_rejected() -> None:
    skies = 0
    for seed in range(12):
        rng = np.random.default_rng(seed)
        pose = _oblique_pose(rng)
        (centre,) = cam.pixels_to_sea([[160, 170]], pose, SMALL)
        scene = decoy_scene(rng, pose, SMALL, (random_slick(rng, (centre[0], centre[1]), 0.3 * pose.alt_m),))
        frame = render_frame(scene, pose, SMALL, seed)
        det = detect(frame, "oblique")
        truth = true_mask(scene, pose, SMALL).astype(bool)
        assert _iou(slick_mask(det).astype(bool), truth) >= 0.9, f"seed {seed}: {det.counts} {det.note}"
        sky = [r for r in det.rejected if r.kind == "sky"]
        if _sky(frame, scene).mean() > 0.05:
            skies += 1
            assert sky and sky[0].reason.startswith("sky"), f"seed {seed}: sky not rejected {det.counts}"
            assert not (slick_mask(det).astype(bool) & _sky(frame, scene)).any(), f"seed {seed}: oil in the sky"
    assert skies >= 8


def test_oblique_frames_without_oil_report_no_slick() -> None:
    for seed in range(40):
        rng = np.random.default_rng(500 + seed)
        pose = _oblique_pose(rng)
        det = detect(render_frame(decoy_scene(rng, pose, SMALL), pose, SMALL, seed), "oblique")
        assert not det.slicks, f"seed {seed}: false slick(s) {[round(s.area_px) for s in det.slicks]} {det.counts}"
        assert det.note


@pytest.mark.parametrize("pitch_deg,radius_frac", [(0.0, 0.54), (50.0, 0.35)])
def test_slick_filling_most_of_the_view_is_not_taken_for_the_water(pitch_deg: float, radius_frac: float) -> None:
    pose = CameraPose(0.0, 0.0, 60.0, 0.0, pitch_deg, 0.0)
    (centre,) = cam.pixels_to_sea([[128, 160 if pitch_deg else 128]], pose, SQUARE)
    size = cam.footprint(pose, SQUARE).area ** 0.5
    scene = Scene(slicks=(random_slick(np.random.default_rng(3), (centre[0], centre[1]), radius_frac * size),))
    frame = render_frame(scene, pose, SQUARE, 1)
    truth = true_mask(scene, pose, SQUARE).astype(bool)
    assert truth.mean() >= 0.55
    det = detect(frame, "oblique")
    assert _iou(slick_mask(det).astype(bool), truth) >= 0.9, det.counts


def test_border_partial_and_polygons_in_full_resolution_pixels() -> None:
    pose = CameraPose(0.0, 0.0, 100.0)
    fp = cam.footprint(pose, CameraModel())
    edge = Polygon([(fp.bounds[2] - 30, -20), (fp.bounds[2] + 30, -20), (fp.bounds[2] + 30, 20), (fp.bounds[2] - 30, 20)])
    inner = random_slick(np.random.default_rng(2), (-40.0, 0.0), 15.0)
    det = detect(render_frame(Scene(slicks=(edge, inner), glint=0.0), pose, CameraModel(), 1), "oblique")
    assert (det.width_px, det.height_px) == (1288, 964)
    assert sorted((s.polygon.centroid.x > 644, s.partial) for s in det.slicks) == [(False, False), (True, True)]


@pytest.mark.parametrize("frame,match", [
    (np.zeros((240, 320, 3), np.uint8), "no contrast"),
    (np.full((240, 320, 3), 255, np.uint8), "no contrast"),
    (np.random.default_rng(0).integers(0, 256, (240, 320, 3), dtype=np.uint8), "no region"),
    (np.random.default_rng(1).integers(0, 256, (240, 320), dtype=np.uint8), "no region"),
    (np.random.default_rng(1).integers(0, 65536, (240, 320), dtype=np.uint16), "8-bit"),
    (np.full((240, 320, 3), (235, 225, 215), np.uint8), "no contrast"),
])
def test_degenerate_frames_give_an_empty_result_with_a_reason(frame: np.ndarray, match: str) -> None:
    det = detect(frame, "oblique")
    assert not det.slicks and match in det.note, det.note


def test_bgra_and_grey_frames_are_accepted() -> None:
    pose = CameraPose(0, 0, 60)
    scene = Scene(slicks=(random_slick(np.random.default_rng(3), (0.0, 0.0), 14.0),))
    bgr = render_frame(scene, pose, SMALL, 0)
    truth = true_mask(scene, pose, SMALL).astype(bool)
    for frame in (bgr, cv2.cvtColor(bgr, cv2.COLOR_BGR2BGRA), cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY)):
        assert _iou(slick_mask(detect(frame, "oblique")).astype(bool), truth) >= 0.85


def test_real_aerial_photos_do_not_regress() -> None:
    """The 25 OilSpillNet test photos (never used to set a value; see docs/perception.md).

    The modality beats the old ``visible`` figure (0.05) but NOT plain Otsu on grey (0.25): the
    acceptance target (Otsu + 0.15) is not met. This guards the measured figure against regression.
    """
    folder = shared_path("data", "images", "aerial-oilspillnet")
    ours, visible, otsu = [], [], []
    for img_path in sorted((folder / "images").glob("image_*.jpg")):
        mask = cv2.imread(str(folder / "masks" / img_path.name.replace("image_", "mask_").replace(".jpg", ".png")), 0) > 127
        img = cv2.imread(str(img_path), cv2.IMREAD_UNCHANGED)
        ours.append(_iou(slick_mask(detect(img, "oblique")) > 0, mask))
        visible.append(_iou(slick_mask(detect(img, "visible")) > 0, mask))
        otsu.append(_iou(otsu_baseline_mask(img) > 0, mask))
    assert len(ours) == 25
    mean, mean_visible, mean_otsu = float(np.mean(ours)), float(np.mean(visible)), float(np.mean(otsu))
    assert mean >= MEASURED_AERIAL_IOU - 0.01, (mean, mean_otsu)
    assert mean >= mean_visible + 0.08, (mean, mean_visible)
    assert 0.2 <= mean_otsu <= 0.3  # the baseline measured in the same run is the one the docs quote
