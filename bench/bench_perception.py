"""Perception benchmark: accuracy (synthetic georeferencing, decoys, real images with masks) and speed.

Run: ``.venv/bin/python bench/bench_perception.py`` (or ``python -m bench bench_perception``).
Writes ``bench/results/bench_perception.json``. Speed figures are the best of several
repeats (the machine is shared); each is compared with a reference measured in the
same run (plain Otsu on grey + findContours at the same resolution; video decode only).
"""

from __future__ import annotations

import glob
import math
import sys
import time
from pathlib import Path
from typing import Any, Callable

import cv2
import numpy as np
from shapely.geometry import MultiPolygon

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.common import SHARED, write_result  # noqa: E402
from groundstation.errors import PerceptionError  # noqa: E402
from groundstation.geo import leixoes  # noqa: E402
from groundstation.model import CameraModel, CameraPose  # noqa: E402
from groundstation.perception import camera as cam  # noqa: E402
from groundstation.perception.detect import Detection, detect, otsu_baseline_mask, slick_mask  # noqa: E402
from groundstation.perception.fusion import georeference, spill_iou  # noqa: E402
from groundstation.sim import render  # noqa: E402

REPEATS = 3
SMALL = CameraModel(320, 240, 142.06, 142.06, 160.0, 120.0)


def best_rate(fn: Callable[[], int], repeats: int = REPEATS, clock: Callable[[], float] = time.perf_counter) -> float:
    """Items per second of ``fn`` (which returns how many items it did), best of ``repeats``.

    ``clock`` = ``time.process_time`` gives the rate per CPU second of this process, which the
    other jobs on a shared machine disturb much less than the wall clock (single-threaded runs).
    """
    best = 0.0
    for _ in range(repeats):
        t0 = clock()
        n = fn()
        best = max(best, n / max(clock() - t0, 1e-9))
    return best


def _iou(a: np.ndarray, b: np.ndarray) -> float:
    union = np.count_nonzero(a | b)
    return 1.0 if union == 0 else np.count_nonzero(a & b) / union


# ----------------------------------------------------------------------------- accuracy


def georeferencing() -> dict[str, Any]:
    """Known poses (nadir, tilt up to 20 deg, 20-150 m): IoU and centroid error of the detected slick."""
    camera = CameraModel()
    rows = []
    for alt in (20.0, 60.0, 100.0, 150.0):
        for roll, pitch in ((0, 0), (20, 0), (0, 20), (-14, 14), (20, -20)):
            pose = CameraPose(300.0, -200.0, alt, roll, pitch, 37.0 * len(rows))
            (centre,) = cam.pixels_to_sea([[644, 482]], pose, camera)
            truth = render.random_slick(np.random.default_rng(len(rows)), (centre[0], centre[1]), 0.2 * alt)
            frame = render.render_frame(render.Scene(slicks=(truth,)), pose, camera, seed=len(rows))
            spill = georeference(detect(frame), pose, camera, leixoes())
            iou = spill_iou(spill.geometry, MultiPolygon([truth]))
            err = spill.geometry.centroid.distance(truth.centroid) if spill.polygons else math.inf
            rows.append({"alt_m": alt, "roll_deg": roll, "pitch_deg": pitch, "iou": round(iou, 4),
                         "centroid_error_pct_alt": round(100 * err / alt, 4)})
    return {"cases": rows, "min_iou": min(r["iou"] for r in rows),
            "max_centroid_error_pct_alt": max(r["centroid_error_pct_alt"] for r in rows),
            "target": "IoU >= 0.95, centroid error <= 0.5 % of altitude"}


def decoys(n_frames: int = 200, first_seed: int = 0) -> dict[str, Any]:
    """Seeded frames with glint, foam, vessels: without oil (false slicks) and with oil (every slick > 1 % found)."""
    false_frames = 0
    kinds: dict[str, int] = {}
    for seed in range(first_seed, first_seed + n_frames):
        rng = np.random.default_rng(seed)
        pose = render.random_view(rng)
        det = detect(render.render_frame(render.decoy_scene(rng, pose, SMALL), pose, SMALL, seed))
        false_frames += bool(det.slicks)
        for r in det.rejected:
            kinds[r.kind] = kinds.get(r.kind, 0) + 1
    ious = []
    for seed in range(first_seed, first_seed + (n_frames // 2 if first_seed == 0 else n_frames)):
        rng = np.random.default_rng(1000 + seed)
        pose = render.random_view(rng)
        slicks = render.random_slicks_in_view(rng, pose, SMALL)
        scene = render.decoy_scene(rng, pose, SMALL, slicks)
        det = detect(render.render_frame(scene, pose, SMALL, seed))
        for truth in render.separate_truth_masks(slicks, pose, SMALL):
            if truth.mean() <= 0.01:
                continue
            found = np.zeros_like(truth)
            for p in det.slicks:
                m = slick_mask(Detection((p,), (), det.width_px, det.height_px, "visible")).astype(bool)
                if (m & truth).any():
                    found |= m
            ious.append(_iou(found, truth))
    return {"frames_without_oil": n_frames, "frames_with_false_slick": false_frames, "rejected_by_kind": kinds,
            "slicks_over_1pct": len(ious), "found_iou_ge_0.9": int(sum(i >= 0.9 for i in ious)),
            "min_iou": round(min(ious), 4), "mean_iou": round(float(np.mean(ious)), 4), "frame_px": "320x240"}


def sea_state() -> dict[str, Any]:
    """Issue 12: tests/perception/flat_sea.py's grid (3 seas x 3 oils x 9 poses, swell 3-8 m, 10-15 grey levels):
    georeferenced IoU per sea, with the pixels' size known (``metres_per_px``) and in pixels alone."""
    from tests.perception import flat_sea as fs
    from tests.perception import test_sea_state as grid

    out: dict[str, Any] = {}
    cases = []
    for i in range(27):
        sea, oil, pose, swell = grid._case(i)
        scene, truth = grid._scene(i, sea, oil, pose, swell)
        cases.append((sea, pose, fs.render(scene, pose, grid.CAMERA, seed=i), truth))
    for name, with_gsd in (("with_metres_per_px", True), ("pixels_only", False)):
        per: dict[str, list[float]] = {}
        for sea, pose, img, truth in cases:
            det = detect(img, metres_per_px=cam.ground_sample_distance_m(pose, grid.CAMERA) if with_gsd else None)
            iou = spill_iou(georeference(det, pose, grid.CAMERA, leixoes()).geometry, MultiPolygon([truth]))
            per.setdefault(sea, []).append(iou)
        out[name] = {sea: {"min_iou": round(min(v), 4), "mean_iou": round(float(np.mean(v)), 4),
                           "iou_ge_0.9": int(sum(x >= 0.9 for x in v)), "cases": len(v)} for sea, v in per.items()}
    return out


AERIAL_MODALITY = "oblique"  # the one modality chosen for that set: colour photos looking obliquely, sky possible


def _scores(pairs: list[tuple[str, np.ndarray, np.ndarray]], modalities: tuple[str, ...]) -> dict[str, Any]:
    """Per set: mean IoU of each modality, of plain Otsu on grey (dark class) and of predicting every pixel,
    all measured in this run; per-image IoUs of the first modality and of Otsu."""
    ious: dict[str, list[float]] = {m: [] for m in (*modalities, "otsu", "all_pixels")}
    errors: dict[str, str] = {}
    for _, img, mask in pairs:
        for m in modalities:
            try:
                ious[m].append(_iou(slick_mask(detect(img, m)) > 0, mask))
            except PerceptionError as exc:  # e.g. a modality whose model file is not there: say so, measure the rest
                errors[m] = str(exc)
                ious[m].append(math.nan)
        ious["otsu"].append(_iou(otsu_baseline_mask(img) > 0, mask))
        ious["all_pixels"].append(_iou(np.ones_like(mask), mask))
    mean = {k: round(float(np.mean(v)), 4) for k, v in ious.items()}
    main = modalities[0]
    out: dict[str, Any] = {"images": len(pairs), "modality": main, "mean_iou": mean[main],
                           "otsu_mean_iou": mean["otsu"], "gain": round(mean[main] - mean["otsu"], 4),
                           "all_pixels_mean_iou": mean["all_pixels"]}
    out.update({f"{m}_mean_iou": mean[m] for m in modalities[1:]})
    if errors:
        out["errors"] = errors
    out["per_image"] = {name: {main: round(ious[main][i], 4), "otsu": round(ious["otsu"][i], 4)}
                        for i, (name, _, _) in enumerate(pairs)}
    return out


def aerial_pairs() -> list[tuple[str, np.ndarray, np.ndarray]]:
    """(name, image as decoded, mask as bool) of the aerial set; empty without ../shared."""
    aerial = SHARED / "data" / "images" / "aerial-oilspillnet"
    pairs = []
    for img_path in sorted((aerial / "images").glob("image_*.jpg"), key=lambda p: int(p.stem.split("_")[1])):
        mask_path = aerial / "masks" / img_path.name.replace("image_", "mask_").replace(".jpg", ".png")
        pairs.append((img_path.stem, cv2.imread(str(img_path), cv2.IMREAD_UNCHANGED), cv2.imread(str(mask_path), 0) > 127))
    return pairs


def real_images() -> dict[str, Any]:
    """Mean IoU per set against the masks; plain Otsu on grey (dark class) and all pixels measured alongside."""
    out: dict[str, Any] = {}
    aerial = aerial_pairs()
    if aerial:
        out["aerial-oilspillnet"] = _scores(aerial, (AERIAL_MODALITY, "visible"))
    sar = []
    for path in sorted(glob.glob(str(SHARED / "data" / "images" / "sar-mcan" / "*.jpg"))):
        both = cv2.imread(path, cv2.IMREAD_GRAYSCALE)
        sar.append((Path(path).stem, np.ascontiguousarray(both[:, :256]), both[:, 256:] < 128))
    if sar:
        out["sar-mcan"] = _scores(sar, ("sar",))
    return out


# ----------------------------------------------------------------------------- speed


def _scaled_camera(width: int, height: int) -> CameraModel:
    f = 568.238 * width / 1288.0
    return CameraModel(width, height, f, f, width / 2.0, height / 2.0)


def _frames(camera: CameraModel, n: int = 4) -> list[tuple[np.ndarray, CameraPose]]:
    out = []
    for seed in range(n):
        rng = np.random.default_rng(seed)
        pose = CameraPose(0, 0, 100, rng.uniform(-10, 10), rng.uniform(-10, 10), rng.uniform(0, 360))
        slick = render.random_slick(rng, (rng.uniform(-20, 20), rng.uniform(-20, 20)), 30.0, with_hole=seed % 2 == 0)
        scene = render.Scene(slicks=(slick,), vessels=(render.Vessel(-60, 30, 20.0),), glint=0.5, foam=0.3)
        out.append((render.render_frame(scene, pose, camera, seed), pose))
    return out


def _otsu_contours(frame: np.ndarray) -> int:
    mask = otsu_baseline_mask(frame)
    contours, _ = cv2.findContours(mask, cv2.RETR_CCOMP, cv2.CHAIN_APPROX_SIMPLE)
    return len(contours)


def speed() -> dict[str, Any]:
    frame_ref = leixoes()
    out: dict[str, Any] = {"cv2_threads": cv2.getNumThreads()}
    for name, (w, h) in {"1288x964": (1288, 964), "3840x2160": (3840, 2160)}.items():
        camera = _scaled_camera(w, h) if (w, h) != (1288, 964) else CameraModel()
        frames = _frames(camera)
        loops = 60 if w < 2000 else 20

        def ours() -> int:
            for i in range(loops):
                img, pose = frames[i % len(frames)]
                georeference(detect(img), pose, camera, frame_ref)
            return loops

        def reference() -> int:
            for i in range(loops):
                _otsu_contours(frames[i % len(frames)][0])
            return loops

        def oblique() -> int:
            for i in range(loops):
                img, pose = frames[i % len(frames)]
                georeference(detect(img, "oblique"), pose, camera, frame_ref)
            return loops

        threads = cv2.getNumThreads()
        row = {"detect_georef_fps": round(best_rate(ours), 1),
               "reference_otsu_contours_fps": round(best_rate(reference), 1)}
        try:
            row["oblique_detect_georef_fps"] = round(best_rate(oblique), 1)
        except PerceptionError as exc:
            row["oblique_error"] = str(exc)
        cv2.setNumThreads(1)
        row.update({"one_thread_detect_georef_fps": round(best_rate(ours), 1),
                    "one_thread_detect_georef_fps_per_cpu_second": round(best_rate(ours, clock=time.process_time), 1),
                    "one_thread_reference_fps_per_cpu_second": round(best_rate(reference, clock=time.process_time), 1)})
        cv2.setNumThreads(threads)
        out[name] = row
    out["target"] = (">= 200 fps at 1288x964, >= 40 fps at 3840x2160 (detect + georeference, one process, "
                     "visible modality; oblique reported alongside, no target)")
    return out


def render_speed() -> dict[str, Any]:
    out = {}
    for name, camera in {"640x480": _scaled_camera(640, 480), "1288x964": CameraModel()}.items():
        scene = render.Scene(slicks=(render.random_slick(np.random.default_rng(0), (0.0, 0.0), 25.0),),
                             vessels=(render.Vessel(-40, 20, 30),), glint=0.6, foam=0.4)
        pose = CameraPose(0, 0, 100, 3, -4, 20)
        def frames() -> int:
            for seed in range(20):
                render.render_frame(scene, pose, camera, seed)
            return 20

        out[name] = round(best_rate(frames), 1)
        out[f"{name}_per_cpu_second"] = round(best_rate(frames, clock=time.process_time), 1)
    return {"render_fps": out}


def drone_video() -> dict[str, Any]:
    """The real drone video decoded and processed end to end (decode + detect + georeference)."""
    from groundstation.perception.video import open_source

    path = SHARED / "data" / "video" / "drone_footage_oil_spill_original.mp4"
    if not path.exists():
        return {"skipped": f"{path} not found"}
    camera = CameraModel(1280, 720, 568.238, 568.238, 640.0, 360.0)
    pose = CameraPose(0, 0, 120.0, 0, -30.0, 0)

    def decode_only() -> int:
        return sum(1 for _ in open_source(path))

    def end_to_end() -> int:
        n = 0
        for _, frame in open_source(path):
            georeference(detect(frame), pose, camera, leixoes())
            n += 1
        return n

    frames = decode_only()
    with_oil = sum(bool(detect(f).slicks) for _, f in open_source(path))
    return {"frames": frames, "frames_with_slicks": with_oil, "decode_fps": round(best_rate(decode_only, 2), 1),
            "end_to_end_fps": round(best_rate(end_to_end, 2), 1), "resolution": "1280x720"}


def main() -> None:
    results = {"georeferencing": georeferencing(), "decoys": decoys(),
               "decoys_held_out_seeds_600_999": decoys(400, first_seed=600), "sea_state": sea_state(),
               "real_images": real_images(),
               "speed": speed(), **render_speed(), "drone_video": drone_video()}
    for k, v in results.items():
        print(k, v if k != "georeferencing" else {kk: vv for kk, vv in v.items() if kk != "cases"})
    write_result("bench_perception", results)


if __name__ == "__main__":
    main()
