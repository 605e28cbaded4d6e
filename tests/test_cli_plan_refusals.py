"""`groundstation plan` as a real subprocess: the out-of-reach refusal in degrees and what works, --no-figure."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

from shapely.geometry import box, mapping
from support import ROOT

from groundstation.geo import leixoes


def groundstation(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "groundstation", *args], capture_output=True, text=True, timeout=300)


def _long_slick(tmp_path: Path) -> Path:
    """A 40 m x 3 km strip off Leixoes: its far end is out of a 25 min sortie's reach from the default launch."""
    frame = leixoes()
    strip = frame.geom_to_wgs84(box(-20.0, 0.0, 20.0, 3000.0))
    path = tmp_path / "strip.geojson"
    path.write_text(json.dumps({"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": {"name": "strip"}, "geometry": mapping(strip)}]}))
    return path


def test_an_out_of_reach_slick_says_where_in_degrees_and_the_endurance_that_plans_it(tmp_path: Path) -> None:
    spill = _long_slick(tmp_path)
    refused = groundstation("plan", str(spill), "--out", str(tmp_path / "a"), "--no-asv", "--no-figure",
                            "--launch", "fixed")
    assert refused.returncode == 2, refused.stderr
    lines = refused.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in refused.stderr, refused.stderr
    assert re.search(r"^error: the UAV cannot reach the slick at 41\.\d{5},-8\.\d{5} \(lat,lon\), \d+\.\d\d km from "
                     r"its launch point 41\.\d{5},-8\.\d{5}, and come back within its endurance \(25 min", lines[0])
    minutes = re.search(r"a UAV with (\d+) min endurance", lines[0])[1]
    assert "or launch each sortie from a support vessel near its work" in lines[0]
    planned = groundstation("plan", str(spill), "--out", str(tmp_path / "b"), "--no-asv", "--no-figure",
                            "--endurance-min", minutes, "--launch", "fixed")
    assert planned.returncode == 0, planned.stderr
    assert json.loads((tmp_path / "b" / "report.json").read_text())["uav"][0]["metrics"]["coverage"] >= 0.99


def test_no_figure_skips_plan_png_and_writes_the_rest(tmp_path: Path) -> None:
    blob = ROOT / "missions" / "thesis-blob.geojson"
    result = groundstation("plan", str(blob), "--out", str(tmp_path / "without"), "--no-figure")
    assert result.returncode == 0, result.stderr
    out = tmp_path / "without"
    assert not (out / "plan.png").exists()
    for name in ("uav.plan", "asv.waypoints", "plan.geojson", "plan.kml", "report.json"):
        assert (out / name).stat().st_size > 0, name
    assert list((out / "sorties").glob("*.plan"))
    assert "figure" not in json.loads((out / "report.json").read_text())["files"]
    assert "plan.png" not in result.stdout and "report.json" in result.stdout

    result = groundstation("plan", str(blob), "--out", str(tmp_path / "with"))
    assert result.returncode == 0, result.stderr
    assert (tmp_path / "with" / "plan.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "plan.png" in result.stdout
