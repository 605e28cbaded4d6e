"""Issue 12 as the user met it: `groundstation detect frame.png --pose ...` on the second renderer's swell frames.

The CLI passes the frame's ground sample distance to the detector (a compact dark slick seen from 60-120 m is
then not taken for a hull); the outline written to slick.geojson is compared with the true one in ENU.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import cv2
import pytest
import shapely
from shapely.geometry import MultiPolygon, shape

from groundstation.geo import LEIXOES_LAT, LEIXOES_LON, leixoes
from groundstation.model import CameraPose
from groundstation.perception.fusion import spill_iou
from tests.perception import flat_sea as fs
from tests.perception.test_sea_state import CAMERA, POSES, _scene


@pytest.mark.parametrize("k", range(3))
def test_the_cli_finds_the_users_slick_in_swell_at_its_three_poses(tmp_path: Path, k: int) -> None:
    alt, roll, pitch, yaw = POSES[k]
    pose = CameraPose(0.0, 0.0, alt, roll, pitch, yaw)
    scene, truth = _scene(100 + k, "blue", "black", pose, fs.Swell(4.0, 30.0, 10.0))
    frame = tmp_path / "frame.png"
    assert cv2.imwrite(str(frame), fs.render(scene, pose, CAMERA, seed=k))
    out = tmp_path / "out"
    result = subprocess.run([sys.executable, "-m", "groundstation", "detect", str(frame), "--pose",
                             f"{LEIXOES_LAT},{LEIXOES_LON},{alt},{roll},{pitch},{yaw}", "--out", str(out)],
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    features = json.loads((out / "slick.geojson").read_text())["features"]
    found = shapely.union_all([leixoes().geom_to_enu(shape(f["geometry"])) for f in features])
    iou = spill_iou(found, MultiPolygon([truth]))
    assert iou >= 0.9, f"{pose}: IoU {iou:.3f}\n{result.stdout}\n{result.stderr}"
