"""``groundstation detect ... --out DIR`` writes masks: DIR/mask.png for an image, DIR/masks/<stem>.png per folder image."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
from support import shared_path

from groundstation.cli import main
from groundstation.commands.detect_masks import COLUMNS, LABEL_H, PER_SHEET, TILE_H, TILE_W, MaskWriter
from groundstation.model import CameraModel, CameraPose
from groundstation.sim.render import Scene, random_slick, render_frame
from groundstation.sim.render import slick_mask as true_mask

SMALL = CameraModel(320, 240, 142.06, 142.06, 160.0, 120.0)


def _iou(a: np.ndarray, b: np.ndarray) -> float:
    union = np.count_nonzero(a | b)
    return 1.0 if union == 0 else np.count_nonzero(a & b) / union


def _scene_frame(seed: int, camera: CameraModel = SMALL) -> tuple[np.ndarray, np.ndarray]:
    pose = CameraPose(0.0, 0.0, 60.0)
    scene = Scene(slicks=(random_slick(np.random.default_rng(seed), (0.0, 0.0), 15.0),), glint=0.0)
    return render_frame(scene, pose, camera, seed), true_mask(scene, pose, camera).astype(bool)


def test_an_image_gives_mask_png_of_its_size_with_the_slick(tmp_path: Path) -> None:
    frame, truth = _scene_frame(3)
    cv2.imwrite(str(tmp_path / "frame.png"), frame)
    assert main(["detect", str(tmp_path / "frame.png"), "--out", str(tmp_path / "out")]) == 0
    mask = cv2.imread(str(tmp_path / "out" / "mask.png"), cv2.IMREAD_UNCHANGED)
    assert mask.shape == frame.shape[:2] and mask.dtype == np.uint8
    assert set(np.unique(mask)) <= {0, 255}
    assert _iou(mask > 0, truth) >= 0.9
    assert not (tmp_path / "out" / "masks").exists()


def test_a_folder_gives_one_mask_per_image_and_a_bad_file_does_not_stop_the_batch(tmp_path: Path) -> None:
    folder = tmp_path / "photos"
    folder.mkdir()
    a, truth_a = _scene_frame(1)
    b, _ = _scene_frame(2, CameraModel(256, 192, 113.6, 113.6, 128.0, 96.0))
    cv2.imwrite(str(folder / "a_first.png"), a)
    cv2.imwrite(str(folder / "c_third.jpg"), b)
    (folder / "b_broken.jpg").write_bytes(b"\xff\xd8 this is not a JPEG")
    (folder / "notes.txt").write_text("not an image")
    out = tmp_path / "out"
    result = subprocess.run([sys.executable, "-m", "groundstation", "detect", str(folder), "--out", str(out)],
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    assert sorted(p.name for p in (out / "masks").iterdir()) == ["a_first.png", "c_third.png"]
    first = cv2.imread(str(out / "masks" / "a_first.png"), cv2.IMREAD_UNCHANGED)
    third = cv2.imread(str(out / "masks" / "c_third.png"), cv2.IMREAD_UNCHANGED)
    assert first.shape == (240, 320) and third.shape == (192, 256)
    assert _iou(first > 0, truth_a) >= 0.9
    progress = [line for line in result.stderr.splitlines() if line.startswith("[")]
    assert len(progress) == 3, result.stderr
    assert progress[0].startswith("[1/3] a_first.png: 1 slick(s)") and "masks" in progress[0]
    assert progress[1].startswith("[2/3] b_broken.jpg:") and "skipped" in progress[1]
    assert progress[2].startswith("[3/3] c_third.jpg:")

    # the overview: one sheet, the three files in order; the first image's oil tinted red where its mask is
    overview = cv2.imread(str(out / "masks_overview.jpg"), cv2.IMREAD_COLOR)
    assert overview is not None and overview.shape == (TILE_H + LABEL_H, 3 * TILE_W, 3), overview.shape
    assert "overview of 3 image(s)" in result.stderr
    tile = overview[:TILE_H, :TILE_W].astype(int)
    thumb_mask = cv2.resize(first, (TILE_W, TILE_W * 240 // 320), interpolation=cv2.INTER_NEAREST) > 0
    top = (TILE_H - thumb_mask.shape[0]) // 2
    redness = tile[..., 2] - tile[..., :2].mean(axis=2)
    oil, sea = redness[top:top + thumb_mask.shape[0]][thumb_mask], redness[top:top + thumb_mask.shape[0]][~thumb_mask]
    assert oil.mean() > sea.mean() + 40, (oil.mean(), sea.mean())
    broken = overview[:TILE_H, TILE_W:2 * TILE_W].astype(int)
    assert abs(np.median(broken) - 96) < 20  # grey: no mask for the unreadable file


def test_a_large_folder_gets_several_overview_sheets_and_memory_for_one(tmp_path: Path) -> None:
    """Past PER_SHEET images the sheets are numbered; each sheet is written when full, not at the end."""
    writer = MaskWriter(tmp_path / "masks", False, PER_SHEET + 3)
    (tmp_path / "masks").mkdir()
    for k in range(PER_SHEET + 3):
        writer.skipped(tmp_path / f"p{k}.jpg", "test")
        assert len(writer.tiles) < PER_SHEET
    sheets = writer.finish()
    assert [p.name for p in sheets] == ["masks_overview_1.jpg", "masks_overview_2.jpg"]
    first, second = (cv2.imread(str(p)) for p in sheets)
    assert first.shape == (6 * (TILE_H + LABEL_H), COLUMNS * TILE_W, 3) and second.shape[1] == 3 * TILE_W


def test_oblique_masks_of_real_photos_are_the_segmenters_at_the_photos_size(tmp_path: Path) -> None:
    folder = shared_path("data", "images", "aerial-oilspillnet", "images")
    photos = tmp_path / "photos"
    photos.mkdir()
    for name in ("image_1.jpg", "image_2.jpg", "image_3.jpg"):
        (photos / name).symlink_to(folder / name)
    out = tmp_path / "out"
    assert main(["detect", str(photos), "--modality", "oblique", "--out", str(out)]) == 0
    from groundstation.perception import segmenter

    for name in ("image_1", "image_2", "image_3"):
        mask = cv2.imread(str(out / "masks" / f"{name}.png"), cv2.IMREAD_UNCHANGED)
        image = cv2.imread(str(folder / f"{name}.jpg"), cv2.IMREAD_UNCHANGED)
        assert mask.shape == image.shape[:2] and set(np.unique(mask)) <= {0, 255}
        # the outlines of the segmenter's own mask (polygons, small specks dropped): nearly the same pixels
        own = segmenter.segment(image) > 0
        assert _iou(mask > 0, own) >= 0.8 if own.mean() > 0.01 else mask.mean() <= 0.01 * 255
