"""`groundstation plan` says where the slick is and questions odd launch points (issue #14), as a subprocess.

A GeoJSON with latitude and longitude swapped was planned silently off East Africa; the README's Taylor
example launches inside the slick. `plan` now prints the centroid in degrees, the area and the launch
points, and warns (stderr and report.json) before planning.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest
from shapely.geometry import shape
from support import ROOT

from groundstation.geo import geodesic_area_m2

BLOB = ROOT / "missions" / "thesis-blob.geojson"


def plan(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "groundstation", "plan", *args], capture_output=True, text=True,
                          timeout=300)


def _outline():
    data = json.loads(BLOB.read_text())
    return shape(data["features"][0]["geometry"] if data.get("type") == "FeatureCollection" else data)


def _warnings(result: subprocess.CompletedProcess[str]) -> list[str]:
    return [line for line in result.stderr.splitlines() if line.startswith("warning: ")]


def test_prints_the_centroid_in_degrees_the_area_and_the_launch_points(tmp_path: Path) -> None:
    result = plan(str(BLOB), "--out", str(tmp_path), "--uav-home", "41.1770,-8.7160")
    assert result.returncode == 0, result.stderr
    outline = _outline()
    found = re.search(r"centroid (-?\d+\.\d+),(-?\d+\.\d+) \(lat,lon\), (\d+\.\d+) ha", result.stdout)
    assert found, result.stdout
    lat, lon, ha = (float(v) for v in found.groups())
    assert (lat, lon) == pytest.approx((outline.centroid.y, outline.centroid.x), abs=2e-5)
    assert ha == pytest.approx(geodesic_area_m2(outline) / 1e4, abs=0.01)
    assert "UAV launch/refill 41.17700,-8.71600 (given)" in result.stdout
    assert re.search(r"ASV start -?\d+\.\d+,-?\d+\.\d+ \(150 m south", result.stdout)
    assert result.stdout.index("centroid") < result.stdout.index("UAV uav1")  # said before the plan's lines
    report = json.loads((tmp_path / "report.json").read_text())
    assert report["spill"]["centroid"]["lat_deg"] == pytest.approx(lat, abs=1e-5)
    assert report["launch_points"]["uav_home"]["distance_m"] > 0
    assert not _warnings(result)


def test_warns_when_the_launch_point_is_inside_the_slick(tmp_path: Path) -> None:
    inside = _outline().representative_point()
    result = plan(str(BLOB), "--out", str(tmp_path), "--uav-home", f"{inside.y:.6f},{inside.x:.6f}")
    assert result.returncode == 0, result.stderr
    assert any("UAV launch point" in w and "is inside the slick" in w for w in _warnings(result)), result.stderr
    assert "inside the slick" in result.stdout
    assert any("inside the slick" in w for w in json.loads((tmp_path / "report.json").read_text())["warnings"])


def test_lat_lon_swapped_in_the_file_is_questioned(tmp_path: Path) -> None:
    """The slick at Leixoes written [lat, lon]: its centroid lands off East Africa, 5,000 km from the vessel."""
    outline = _outline()
    swapped = {"type": "Polygon", "coordinates": [[[y, x] for x, y in outline.exterior.coords]]}
    path = tmp_path / "swapped.geojson"
    path.write_text(json.dumps(swapped))
    result = plan(str(path), "--out", str(tmp_path / "out"), "--uav-home", "41.1770,-8.7160", "--no-asv")
    assert "centroid -8.7" in result.stdout and ",41.17" in result.stdout, result.stdout
    far = [w for w in _warnings(result) if "latitude and longitude swapped" in w]
    assert far and re.search(r"is [4-7],\d{3} km from the slick", far[0]), result.stderr
    assert "Traceback" not in result.stderr


def test_a_near_given_launch_point_is_not_questioned(tmp_path: Path) -> None:
    result = plan(str(BLOB), "--out", str(tmp_path), "--uav-home", "41.1700,-8.7150", "--no-asv")  # ~1 km south
    assert result.returncode == 0, result.stderr
    assert not [w for w in _warnings(result) if "swapped" in w or "inside" in w]


def test_a_drift_run_prints_short_lines(tmp_path: Path) -> None:
    """45 sorties each moved for the drift: one line per vehicle kind, not 45 entries on one line."""
    result = plan(str(BLOB), "--out", str(tmp_path), "--drift-mps", "0.05,0.02", "--payload-kg", "0.3")
    assert result.returncode == 0, result.stderr
    sorties = len(json.loads((tmp_path / "report.json").read_text())["uav"][0]["sorties"])
    assert sorties > 20
    assert f"{sorties} sortie file(s)" in result.stdout
    assert max(len(line) for line in result.stdout.splitlines()) < 300, result.stdout
