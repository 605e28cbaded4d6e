"""Detector rules on seeded synthetic frames: decoys, every slick > 1 % found, holes, partial, modalities, bad input."""

from __future__ import annotations

import numpy as np
import pytest
from shapely.geometry import Polygon

from groundstation.errors import PerceptionError
from groundstation.model import CameraModel, CameraPose
from groundstation.perception import camera as cam
from groundstation.perception.detect import Detection, detect, params_for, slick_mask
from groundstation.sim.render import (Scene, Vessel, asv_vessel, decoy_scene, random_slick, random_slicks_in_view,
                                      random_view, render_frame, separate_truth_masks)
from groundstation.sim.render import slick_mask as true_mask

SMALL = CameraModel(320, 240, 142.06, 142.06, 160.0, 120.0)


def _random_view(rng: np.random.Generator) -> CameraPose:
    return random_view(rng)


def _scene(rng: np.random.Generator, pose: CameraPose, slicks: tuple[Polygon, ...] = ()) -> Scene:
    return decoy_scene(rng, pose, SMALL, slicks)


def test_200_seeded_frames_without_oil_report_no_slick() -> None:
    kinds: dict[str, int] = {}
    for seed in range(200):
        rng = np.random.default_rng(seed)
        pose = _random_view(rng)
        det = detect(render_frame(_scene(rng, pose), pose, SMALL, seed), "visible")
        assert not det.slicks, f"seed {seed}: false slick(s) {[round(s.area_px) for s in det.slicks]} {det.counts}"
        assert det.note  # an empty result says why
        for r in det.rejected:
            kinds[r.kind] = kinds.get(r.kind, 0) + 1
    # the decoys were there and were recognised as such, not merely missed
    assert kinds.get("vessel", 0) >= 100 and kinds.get("foam", 0) >= 100 and kinds.get("glint", 0) >= 100, kinds


def _iou(a: np.ndarray, b: np.ndarray) -> float:
    union = np.count_nonzero(a | b)
    return 1.0 if union == 0 else np.count_nonzero(a & b) / union


def test_with_oil_every_slick_over_one_percent_is_found() -> None:
    checked = 0
    for seed in range(60):
        rng = np.random.default_rng(1000 + seed)
        pose = _random_view(rng)
        slicks = random_slicks_in_view(rng, pose, SMALL)
        scene = _scene(rng, pose, slicks)
        det = detect(render_frame(scene, pose, SMALL, seed), "visible")
        found = slick_mask(det).astype(bool)
        truth_all = true_mask(scene, pose, SMALL).astype(bool)
        for truth in separate_truth_masks(slicks, pose, SMALL):
            if truth.mean() <= 0.01:
                continue
            overlapping = np.zeros_like(found)
            for p in det.slicks:
                m = slick_mask(Detection((p,), (), det.width_px, det.height_px, "visible")).astype(bool)
                if (m & truth).any():
                    overlapping |= m
            iou = _iou(overlapping, truth)
            assert iou >= 0.9, f"seed {seed}: slick of {truth.mean():.1%} found with IoU {iou:.3f} {det.counts}"
            checked += 1
        assert np.count_nonzero(found & ~truth_all) <= 0.02 * found.size, f"seed {seed}: oil outside the slicks"
    assert checked >= 50


def test_slick_with_hole_is_one_polygon_with_a_hole() -> None:
    pose = CameraPose(0, 0, 100)
    slick = random_slick(np.random.default_rng(4), (0.0, 0.0), 35.0, with_hole=True)
    det = detect(render_frame(Scene(slicks=(slick,)), pose, CameraModel(), 1))
    assert len(det.slicks) == 1
    assert len(det.slicks[0].polygon.interiors) == 1
    assert not det.slicks[0].partial


def test_slick_cut_by_the_border_is_flagged_partial() -> None:
    pose = CameraPose(0, 0, 100)
    fp = cam.footprint(pose, CameraModel())
    edge_slick = Polygon([(fp.bounds[2] - 30, -20), (fp.bounds[2] + 30, -20), (fp.bounds[2] + 30, 20), (fp.bounds[2] - 30, 20)])
    inner = random_slick(np.random.default_rng(2), (-40.0, 0.0), 15.0)
    det = detect(render_frame(Scene(slicks=(edge_slick, inner), glint=0.0), pose, CameraModel(), 1))
    flags = sorted((s.polygon.centroid.x > 644, s.partial) for s in det.slicks)
    assert flags == [(False, False), (True, True)]


def test_decoys_are_reported_with_reasons() -> None:
    pose = CameraPose(0, 0, 80)
    scene = Scene(vessels=(Vessel(-20, 10, 30), asv_vessel(25, -15, 100)), glint=1.0, foam=0.8)
    det = detect(render_frame(scene, pose, CameraModel(), 5))
    kinds = {r.kind for r in det.rejected}
    assert not det.slicks
    assert {"vessel", "foam"} <= kinds
    assert all(r.reason.startswith(r.kind) or r.kind in ("patch",) for r in det.rejected)


@pytest.mark.parametrize("oil_contrast,polarity", [(0.06, "bright"), (-0.06, "dark"), (0.06, "both"), (-0.06, "both")])
def test_thermal_16_bit_with_configurable_polarity(oil_contrast: float, polarity: str) -> None:
    pose = CameraPose(0, 0, 60)
    slick = random_slick(np.random.default_rng(8), (5.0, 0.0), 15.0)
    scene = Scene(slicks=(slick,), vessels=(Vessel(-25, 15, 0, 12, 4),), thermal=True, oil_thermal_contrast=oil_contrast)
    frame = render_frame(scene, pose, SMALL, 2)
    assert frame.dtype == np.uint16 and frame.ndim == 2
    det = detect(frame, params=params_for("thermal", polarity))  # type: ignore[arg-type]
    truth = true_mask(scene, pose, SMALL).astype(bool)
    assert len(det.slicks) == 1 and _iou(slick_mask(det).astype(bool), truth) >= 0.9
    wrong = "dark" if oil_contrast > 0 else "bright"
    assert not detect(frame, params=params_for("thermal", wrong)).slicks  # type: ignore[arg-type]


def test_8_bit_grey_and_bgra_are_accepted() -> None:
    import cv2

    pose = CameraPose(0, 0, 60)
    scene = Scene(slicks=(random_slick(np.random.default_rng(3), (0.0, 0.0), 14.0),))
    bgr = render_frame(scene, pose, SMALL, 0)
    truth = true_mask(scene, pose, SMALL).astype(bool)
    for frame in (cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY), cv2.cvtColor(bgr, cv2.COLOR_BGR2BGRA)):
        assert _iou(slick_mask(detect(frame)).astype(bool), truth) >= 0.9


@pytest.mark.parametrize("frame,match", [
    (np.zeros((0, 0, 3), np.uint8), "empty"),
    (np.zeros((100, 100, 3), np.float64), "dtype"),
    (np.zeros((100, 100, 2), np.uint8), "shape"),
    (np.zeros((5, 5), np.uint8), "too small"),
    (np.zeros((2, 100, 100, 3), np.uint8), "shape"),
    ([[1, 2], [3, 4]], "numpy"),
])
def test_unusable_frames_raise_a_clear_error(frame: object, match: str) -> None:
    with pytest.raises(PerceptionError, match=match):
        detect(frame)  # type: ignore[arg-type]


@pytest.mark.parametrize("name,frame", [
    ("black", np.zeros((240, 320, 3), np.uint8)),
    ("white", np.full((240, 320, 3), 255, np.uint8)),
    ("noise", np.random.default_rng(0).integers(0, 256, (240, 320, 3), dtype=np.uint8)),
    ("grey noise 16 bit", np.random.default_rng(1).integers(0, 65536, (240, 320), dtype=np.uint16)),
])
def test_degenerate_frames_give_an_empty_result_with_a_reason(name: str, frame: np.ndarray) -> None:
    for modality in ("visible", "sar", "thermal", "oblique"):
        det = detect(frame, modality)
        assert not det.slicks, f"{name} / {modality}: {det.counts}"
        assert det.note


def test_unknown_modality_is_rejected() -> None:
    with pytest.raises(PerceptionError, match="modality"):
        detect(np.zeros((64, 64), np.uint8), "lidar")
