"""The trained oil segmenter (perception/segmenter.py, ``--modality oblique``): speed and accuracy.

Run: ``.venv/bin/python bench/bench_segmenter.py`` (or ``python -m bench bench_segmenter``); results in
out/bench/bench_segmenter.json, in bench/results only with BENCH_SAVE=1.

* Speed at 1288 x 964 (wall clock, best of 3 repeats over the same frames, OpenCV's default
  threads): the segmenter end to end (BGR frame -> downscale -> network -> logits upsampled ->
  mask at the frame's size), the segmenter's detection (that plus outlines with holes), and
  plain Otsu on grey measured in the same run.
* Mean IoU on the validation cut of the training split (the images named in the model's card,
  never trained on) and on the 25 OilSpillNet test photos (never used to choose anything), plain
  Otsu on grey and the untrained colour-axis detector beside them.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path
from typing import Any, Callable

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.common import SHARED, write_result  # noqa: E402
from groundstation.model import CameraModel, CameraPose  # noqa: E402
from groundstation.perception import segmenter  # noqa: E402
from groundstation.perception.detect import detect, otsu_baseline_mask, params_for, slick_mask  # noqa: E402
from groundstation.perception.oblique import detect_segmented  # noqa: E402
from groundstation.sim.render import Scene, random_slick, render_frame  # noqa: E402

REPEATS = 3
FRAMES = 30


def _iou(a: np.ndarray, b: np.ndarray) -> float:
    union = np.count_nonzero(a | b)
    return 1.0 if union == 0 else np.count_nonzero(a & b) / union


def best_rate(fn: Callable[[np.ndarray], Any], frames: list[np.ndarray]) -> float:
    best = 0.0
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        for i in range(FRAMES):
            fn(frames[i % len(frames)])
        best = max(best, FRAMES / (time.perf_counter() - t0))
    return best


def speed() -> dict[str, Any]:
    camera = CameraModel()
    frames = []
    for seed in range(4):
        rng = np.random.default_rng(seed)
        scene = Scene(slicks=(random_slick(rng, (rng.uniform(-20, 20), rng.uniform(-20, 20)), 25.0),))
        frames.append(render_frame(scene, CameraPose(0.0, 0.0, 110.0, 0.0, 0.0, float(rng.uniform(0, 360))), camera, seed))
    seg, oblique = segmenter.load(), params_for("oblique")
    unet = seg.network_alone()
    segmenter.segment(frames[0], seg)  # first call: OpenCV allocates the network's buffers
    return {"frame_px": f"{camera.width_px}x{camera.height_px}", "network_input_px": "x".join(
                str(v) for v in segmenter.input_size(camera.height_px, camera.width_px, seg.long_side)[::-1]),
            "opencv_threads": cv2.getNumThreads(), "frames_per_repeat": FRAMES, "repeats": REPEATS,
            "segmenter_mask_fps": round(best_rate(lambda f: segmenter.segment(f, seg), frames), 1),
            "unet_alone_mask_fps": round(best_rate(lambda f: segmenter.segment(f, unet), frames), 1),
            "segmented_detection_fps": round(best_rate(lambda f: detect_segmented(f, oblique), frames), 1),
            "otsu_fps": round(best_rate(otsu_baseline_mask, frames), 1)}


def _pairs(folder: Path, numbers: list[int] | None = None) -> list[tuple[str, np.ndarray, np.ndarray]]:
    paths = sorted((folder / "images").glob("image_*.jpg"), key=lambda p: int(p.stem.split("_")[1]))
    if numbers is not None:
        paths = [p for p in paths if int(p.stem.split("_")[1]) in set(numbers)]
    return [(p.stem, cv2.imread(str(p), cv2.IMREAD_COLOR),
             cv2.imread(str(folder / "masks" / p.name.replace("image_", "mask_").replace(".jpg", ".png")), 0) > 127)
            for p in paths]


def scores(pairs: list[tuple[str, np.ndarray, np.ndarray]]) -> dict[str, Any]:
    seg, oblique = segmenter.load(), params_for("oblique")
    unet = seg.network_alone()
    rows = {name: {"segmenter": _iou(segmenter.segment(img, seg) > 0, mask),
                   "unet_alone": _iou(segmenter.segment(img, unet) > 0, mask),
                   "segmented_detection": _iou(slick_mask(detect_segmented(img, oblique, seg)) > 0, mask),
                   "otsu": _iou(otsu_baseline_mask(img) > 0, mask),
                   "colour_axis": _iou(slick_mask(detect(img, "oblique")) > 0, mask)}
            for name, img, mask in pairs}
    mean = {k: round(float(np.mean([r[k] for r in rows.values()])), 4) for k in next(iter(rows.values()))}
    return {"images": len(rows), **{f"{k}_mean_iou": v for k, v in mean.items()},
            "gain_over_otsu": round(mean["segmenter"] - mean["otsu"], 4),
            "per_image": {n: {k: round(v, 3) for k, v in r.items()} for n, r in rows.items()}}


def main() -> None:
    card = json.loads(segmenter.MODEL_PATH.with_suffix(".json").read_text())
    results: dict[str, Any] = {"model": {k: card.get(k) for k in ("model", "bytes", "parameters", "architecture",
                                                                 "input_long_side_px", "ai_images_used", "date")}
                                         | {"blend": {k: card["blend"][k] for k in ("pixel_model", "bytes", "weight",
                                                                                    "threshold", "runtime")}
                                            if card.get("blend") else None},
                               "speed": speed()}
    print("speed", results["speed"], flush=True)
    images = SHARED / "data" / "images"
    if (images / "aerial-oilspillnet-train").is_dir():
        results["validation_cut"] = scores(_pairs(images / "aerial-oilspillnet-train", card["validation_images"]))
    if (images / "aerial-oilspillnet").is_dir():
        results["test_photos"] = scores(_pairs(images / "aerial-oilspillnet"))
    for k in ("validation_cut", "test_photos"):
        if k in results:
            print(k, {kk: vv for kk, vv in results[k].items() if kk != "per_image"}, flush=True)
    write_result("bench_segmenter", results)


if __name__ == "__main__":
    main()
