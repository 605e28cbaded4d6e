"""The nadir detector on a second, independent renderer (``flat_sea``): flat sea colours with swell.

Issue 12: with a regular swell the old noise estimate (MAD of the sea side) measured the swell's
amplitude as noise, and 3.5 times it put the guard above a slick half as bright as the sea. Each
case renders the thesis camera (1288 x 964) at a pose, detects, georeferences and compares the
outline with the true ENU polygon.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from shapely.geometry import MultiPolygon

from groundstation.geo import leixoes
from groundstation.model import CameraModel, CameraPose
from groundstation.perception import camera as cam
from groundstation.perception.detect import detect
from groundstation.perception.fusion import georeference, spill_iou
from tests.perception import flat_sea as fs

CAMERA = CameraModel()
SEA_NAMES = tuple(fs.SEAS)
OIL_NAMES = tuple(fs.OILS)
#: (alt, roll, pitch, yaw): nadir to 15 deg of tilt, 60-120 m, any heading
POSES = ((80.0, 0.0, 0.0, 0.0), (70.0, -5.0, 6.0, 250.0), (70.0, -5.0, 6.0, 130.0), (60.0, 15.0, 0.0, 40.0),
         (120.0, 0.0, -15.0, 300.0), (95.0, -10.0, 10.0, 185.0), (110.0, 12.0, 12.0, 75.0),
         (60.0, -15.0, -8.0, 345.0), (100.0, 7.0, -14.0, 220.0))
WAVELENGTHS_M = (3.0, 6.0, 12.0)


def _case(i: int) -> tuple[str, str, CameraPose, fs.Swell]:
    """Case i of the grid: every sea x oil pair three times, each time at another pose, swell and amplitude."""
    sea, oil = SEA_NAMES[i % 3], OIL_NAMES[(i // 3) % 3]
    alt, roll, pitch, yaw = POSES[(i + i // 9) % len(POSES)]
    swell = fs.Swell(WAVELENGTHS_M[i // 9], (47.0 * i) % 360.0, 10.0 if i % 2 else 15.0, phase=0.3 * i)
    return sea, oil, CameraPose(10.0 * i, -7.0 * i, alt, roll, pitch, yaw), swell


def _scene(i: int, sea: str, oil: str, pose: CameraPose, swell: fs.Swell, with_oil: bool = True) -> tuple[fs.FlatSea, object]:
    rng = np.random.default_rng(i)
    e, n = fs.view_centre(pose, CAMERA)
    slick = fs.irregular_slick(rng, (e + rng.uniform(-5, 5), n + rng.uniform(-5, 5)))
    assert fs.in_view(slick, pose, CAMERA), "the grid is meant to have the slick fully in view"
    colour, noise = fs.SEAS[sea]
    swells = (swell, fs.Swell(1.5, swell.direction_deg + 70.0, 5.0)) if sea == "choppy" else (swell,)
    # decoys beside the slick (never on it): a glint, a white vessel, a foam streak
    ang = rng.uniform(0, 2 * math.pi)
    d = 0.22 * pose.alt_m + 22.0
    glint = (e + d * math.cos(ang), n + d * math.sin(ang), 0.7)
    vessel = fs.Vessel(e - d * math.cos(ang), n - d * math.sin(ang), 11.0, 4.0, rng.uniform(0, 360))
    foam = fs.Foam((e + d * math.sin(ang), n - d * math.cos(ang)), (e + d * math.sin(ang) + 9.0, n - d * math.cos(ang) + 5.0))
    scene = fs.FlatSea(colour, noise, swells, (slick,) if with_oil else (), fs.OILS[oil],
                       glints=(glint,) if i % 2 == 0 else (), vessels=(vessel,) if i % 3 != 1 else (),
                       foam=(foam,) if i % 4 == 0 else ())
    return scene, slick


def _detect_georef(img: np.ndarray, pose: CameraPose) -> tuple[object, object]:
    det = detect(img, metres_per_px=cam.ground_sample_distance_m(pose, CAMERA))
    return det, georeference(det, pose, CAMERA, leixoes())


@pytest.mark.parametrize("i", range(27))
def test_a_slick_in_swell_is_found_and_georeferenced_with_iou_090(i: int) -> None:
    sea, oil, pose, swell = _case(i)
    scene, truth = _scene(i, sea, oil, pose, swell)
    det, spill = _detect_georef(fs.render(scene, pose, CAMERA, seed=i), pose)
    iou = spill_iou(spill.geometry, MultiPolygon([truth]))
    assert iou >= 0.9, (f"{oil} oil on the {sea} sea, {pose}, swell {swell}: IoU {iou:.3f}; {det.note} "
                        f"{[r.reason for r in det.rejected]}")


def test_the_users_three_poses_black_slick_on_the_blue_sea() -> None:
    """The report in issue 12: nadir at 80 m and roll -5, pitch 6, yaw 250 at 70 m gave nothing; yaw 130 worked."""
    for k, (alt, roll, pitch, yaw) in enumerate(POSES[:3]):
        pose = CameraPose(0.0, 0.0, alt, roll, pitch, yaw)
        scene, truth = _scene(100 + k, "blue", "black", pose, fs.Swell(4.0, 30.0, 10.0))
        det, spill = _detect_georef(fs.render(scene, pose, CAMERA, seed=k), pose)
        iou = spill_iou(spill.geometry, MultiPolygon([truth]))
        assert iou >= 0.9, f"{pose}: IoU {iou:.3f}; {det.note}"
        assert det.noise < 0.06, f"the swell still counts as noise: {det.noise:.3f}"


@pytest.mark.parametrize("sea", SEA_NAMES)
@pytest.mark.parametrize("amplitude", (10.0, 15.0))
def test_a_sea_with_swell_glint_a_vessel_and_foam_but_no_oil_gives_no_slick(sea: str, amplitude: float) -> None:
    """Low and tilted (a swell trough is many pixels wide there) and at nadir; swell 3-12 m."""
    for k, (alt, roll, pitch, yaw) in enumerate((POSES[3], POSES[7], POSES[0])):
        pose = CameraPose(0.0, 0.0, alt, roll, pitch, yaw)
        swell = fs.Swell(WAVELENGTHS_M[k], 60.0 * k + amplitude, amplitude)
        scene, _ = _scene(0, sea, "black", pose, swell, with_oil=False)  # case 0 has every decoy
        assert scene.glints and scene.vessels and scene.foam
        det, _ = _detect_georef(fs.render(scene, pose, CAMERA, seed=k), pose)
        assert not det.slicks, f"{sea} sea, {pose}, swell {swell}: false slick {[s.polygon.bounds for s in det.slicks]}"
        assert {r.kind for r in det.rejected} & {"glint", "vessel", "foam"}, f"decoys not reported: {det.rejected}"
        assert det.note.startswith("no region darker")


def test_the_renderer_puts_the_slick_where_the_camera_model_says() -> None:
    """flat_sea's own check: the slick's vertices project onto dark pixels, its surroundings stay sea."""
    pose = CameraPose(5.0, -3.0, 90.0, 8.0, -6.0, 123.0)
    scene, truth = _scene(7, "blue", "black", pose, fs.Swell(5.0, 10.0, 0.0))
    img = fs.render(scene, pose, CAMERA, seed=1).astype(float).mean(axis=2)
    inner = np.asarray(truth.buffer(-1.0).exterior.coords)[:, :2]
    outer = np.asarray(truth.buffer(1.0).exterior.coords)[:, :2]
    for pts, lo, hi in ((inner, 0, 55), (outer, 70, 110)):
        uv = np.round(cam.sea_to_pixels(pts, pose, CAMERA)).astype(int)
        values = img[uv[:, 1], uv[:, 0]]
        assert np.all((values >= lo) & (values <= hi)), values
