"""`groundstation plan` and `groundstation demo` run as real subprocesses: files, loaders, exit codes, messages."""

from __future__ import annotations

import json
import math
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
from support import ROOT, SCENARIO_NAMES, shared_path

from groundstation.io.qgc import read_qgc_plan
from groundstation.model import MavCmd

MISSIONS = ROOT / "missions"


def groundstation(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "groundstation", *args], capture_output=True, text=True,
                          timeout=120, cwd=cwd)


def _check_outputs(out: Path) -> dict:
    """Every file is there and loads; returns the report."""
    from pymavlink import mavwp

    report = json.loads((out / "report.json").read_text())
    uav = report["uav"][0]
    mission = read_qgc_plan(out / "uav.plan")
    rtl = [i for i in mission.items if i.command == MavCmd.NAV_RETURN_TO_LAUNCH]
    assert len(rtl) == len(uav["sorties"]) == uav["metrics"]["sorties"] >= 1
    sortie_files = sorted((out / "sorties").glob("*.plan"))
    assert len(sortie_files) == len(uav["sorties"])
    assert sum(len(read_qgc_plan(f).items) for f in sortie_files) == len(mission.items)
    loader = mavwp.MAVWPLoader()
    assert loader.load(str(out / "asv.waypoints")) == report["files"]["asv_items"] + 1  # + home row
    kinds = {f["properties"]["kind"] for f in json.loads((out / "plan.geojson").read_text())["features"]}
    assert {"slick", "uav_path", "spray_leg", "swath", "asv_path", "asv_waypoint", "launch"} <= kinds
    assert (out / "plan.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (out / "plan.kml").read_text().lstrip().startswith("<?xml")
    return report


@pytest.mark.parametrize("name", SCENARIO_NAMES)
def test_every_scenario_plans_end_to_end(tmp_path: Path, name: str) -> None:
    result = groundstation("plan", str(MISSIONS / f"{name}.geojson"), "--out", str(tmp_path))
    assert result.returncode == 0, result.stderr
    report = _check_outputs(tmp_path)
    uav, asv = report["uav"][0], report["asv"][0]
    assert uav["metrics"]["coverage"] >= 0.995
    assert asv["completed"] and not asv["entered_oil"]
    assert asv["metrics"]["spacing_min_m"] >= 30.0 - 1e-6
    assert f"{len(uav['sorties'])} sorties" in result.stdout or len(uav["sorties"]) == 1
    assert "coverage" in result.stdout and "wrote" in result.stdout
    assert report["parameters"]["border_offset_m"] == 10.0
    if name == "large-slick":  # 268.5 ha x 5 kg/ha at 4.9 kg a sortie: at least 274 sorties, said plainly
        assert len(uav["sorties"]) >= math.ceil(268.5 * 5.0 / 4.9)
        assert f"{len(uav['sorties'])} sorties" in result.stdout


def test_parameters_reach_the_files(tmp_path: Path) -> None:
    result = groundstation("plan", str(MISSIONS / "u-shape.geojson"), "--out", str(tmp_path),
                           "--uav-method", "layers", "--swath-width-m", "12", "--sprayer-command", "actuator",
                           "--sprinkler-servo", "5", "--payload-kg", "50",
                           "--uav-home", "41.1770,-8.7160", "--border-offset-m", "15")
    assert result.returncode == 0, result.stderr
    report = json.loads((tmp_path / "report.json").read_text())
    assert report["uav"][0]["method"] == "layers" and report["uav"][0]["swath_width_m"] == 12.0
    mission = read_qgc_plan(tmp_path / "uav.plan")
    assert mission.home.lat_deg == pytest.approx(41.1770) and mission.home.lon_deg == pytest.approx(-8.7160)
    actuator = [i for i in mission.items if i.command == MavCmd.DO_SET_ACTUATOR]
    assert actuator and {i.param1 for i in actuator} == {0.0, 1.0} and all(i.frame == 2 for i in actuator)
    assert not any(i.command == MavCmd.DO_SET_SERVO for i in mission.items)  # PX4 v1.16 refuses it
    launch = report["launch_points"]
    assert launch["uav_home"]["source"] == "given"
    assert (launch["uav_home"]["lat_deg"], launch["uav_home"]["lon_deg"]) == pytest.approx((41.1770, -8.7160), abs=1e-9)
    rows = (tmp_path / "asv.waypoints").read_text().splitlines()[2:]
    assert any(r.split("\t")[3] == "183" and r.split("\t")[4].startswith("5.") for r in rows)
    assert report["asv"][0]["metrics"]["waypoint_offset_error_mean_m"] <= 1.5


def test_report_gives_the_wgs84_launch_points_used_when_defaulted(tmp_path: Path) -> None:
    result = groundstation("plan", str(MISSIONS / "thesis-blob.geojson"), "--out", str(tmp_path))
    assert result.returncode == 0, result.stderr
    report = json.loads((tmp_path / "report.json").read_text())
    assert report["parameters"]["uav_home"] is None  # the input: not given
    launch = report["launch_points"]
    home = read_qgc_plan(tmp_path / "uav.plan").home
    assert launch["uav_home"]["source"].startswith("150 m south")
    assert (launch["uav_home"]["lat_deg"], launch["uav_home"]["lon_deg"]) == pytest.approx(
        (home.lat_deg, home.lon_deg), abs=1e-7)
    assert launch["uav_home"]["north_m"] < 0 and math.isfinite(launch["asv_start"]["lat_deg"])
    south = json.loads((tmp_path / "report.json").read_text())["spill"]["frame"]["lat0_deg"]
    assert launch["uav_home"]["lat_deg"] < south


def test_drift_moves_the_missions_and_keeps_the_plan_as_seen(tmp_path: Path) -> None:
    """A slick seen 30 min ago, drifting 0.2 m/s east; the vehicles start in 5 min. Every waypoint of the
    files moves east by at least 0.2 x 35 min, later ones further; the ASV's still >= 30 m apart;
    plan.geojson keeps the plan as seen."""
    import numpy as np
    from pymavlink import mavwp

    from groundstation.geo import LocalFrame

    still, moving = tmp_path / "still", tmp_path / "moving"
    assert groundstation("plan", str(MISSIONS / "thesis-blob.geojson"), "--out", str(still)).returncode == 0
    result = groundstation("plan", str(MISSIONS / "thesis-blob.geojson"), "--out", str(moving),
                           "--drift-mps", "0.2,0", "--outline-age-min", "30", "--start-in-min", "5")
    assert result.returncode == 0, result.stderr
    assert "moved with the slick's drift (0.20 m/s toward 90 deg)" in result.stdout
    report = json.loads((moving / "report.json").read_text())
    frame = LocalFrame(report["spill"]["frame"]["lat0_deg"], report["spill"]["frame"]["lon0_deg"])

    def nav_en(items: list) -> np.ndarray:
        e, n = frame.to_enu([i.lon_deg for i in items], [i.lat_deg for i in items])
        return np.column_stack([e, n])

    def uav_waypoints(out: Path) -> np.ndarray:
        return nav_en([i for i in read_qgc_plan(out / "uav.plan").items if i.command == MavCmd.NAV_WAYPOINT])

    shift = uav_waypoints(moving) - uav_waypoints(still)
    assert np.all(shift[:, 0] >= 0.2 * 35 * 60 - 0.01) and np.abs(shift[:, 1]).max() < 0.01
    assert np.all(np.diff(shift[:, 0]) >= -1e-6) and shift[-1, 0] > shift[0, 0] + 10.0
    loader = mavwp.MAVWPLoader()
    loader.load(str(moving / "asv.waypoints"))
    rows = [p for p in loader.wpoints[1:] if p.command == MavCmd.NAV_WAYPOINT]
    e, n = frame.to_enu([p.y for p in rows], [p.x for p in rows])
    asv = np.column_stack([e, n])
    assert np.hypot(*np.diff(asv, axis=0).T).min() >= 30.0
    assert report["drift"]["asv_spacing_m"] > 30.0
    assert len(report["drift"]["missions"]) == len(report["uav"][0]["sorties"]) + 1   # each sortie file + the ASV
    assert report["drift"]["missions"][0]["shift_first_m"] == pytest.approx(shift[0, 0], abs=0.01)
    # the plan as seen: the GeoJSON slick is the same in both
    def slick(out: Path) -> list:
        return [f["geometry"] for f in json.loads((out / "plan.geojson").read_text())["features"]
                if f["properties"]["kind"] == "slick"]
    assert slick(moving) == slick(still)


def test_compare_prints_the_four_methods(tmp_path: Path) -> None:
    result = groundstation("plan", str(MISSIONS / "u-shape.geojson"), "--out", str(tmp_path), "--compare")
    assert result.returncode == 0, result.stderr
    rows = [line for line in result.stdout.splitlines() if line.startswith("| ")]
    methods = [line.split("|")[1].strip() for line in rows[1:]]
    assert [m.split()[0] for m in methods] == ["I", "II", "III", "offset"]
    report = json.loads((tmp_path / "report.json").read_text())
    assert len(report["compare"]) == 4
    assert result.stdout.index("wrote") < result.stdout.index("| method")


def test_help_states_the_defaults() -> None:
    result = groundstation("plan", "--help")
    assert result.returncode == 0
    text = " ".join(result.stdout.split())
    for phrase in ("--uav-home", "150 m south", "--asv-start", "(default: boustrophedon)", "(default: 10.0)",
                   "--compare", "(default: actuator)", "PX4 flies it only up to the first RTL, where it lands and "
                   "disarms", "upload and fly these one by one", "the WGS84 launch points used"):
        assert phrase in text


def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


@pytest.mark.parametrize(("case", "extra", "match"), [
    ("missing", [], "not found"),
    ("unknown", [], "unknown slick format"),
    ("empty", [], "no polygon"),
    ("nan", [], "NaN"),
    ("range", [], "out of range"),
    ("absurd", [], "larger than"),
    ("good", ["--border-offset-m", "0"], "border.offset"),
    ("good", ["--border-offset-m", "-5"], "border.offset"),
    ("good", ["--payload-kg", "0"], "--payload-kg must be a positive"),
    ("good", ["--uav-speed-mps", "40"], "above its maximum"),
    ("good", ["--drift-mps", "0.1,0", "--current-mps", "0.1,0"], "either --drift-mps or"),
    ("good", ["--drift-mps", "0.1,0", "--outline-age-min", "-5"], "--outline-age-min -5.0 must be >= 0"),
    ("good", ["--drift-mps", "3,0"], "cannot follow the slick"),
    ("good", ["--sprayer-command", "servo"], r"--sprayer-command servo: PX4 v1.16 refuses DO_SET_SERVO \(183\) as a "
                                             r"mission item .*DO_SET_ACTUATOR \(187\).*--sprayer-command actuator"),
])
def test_bad_input_exits_2_with_one_clear_line(tmp_path: Path, case: str, extra: list[str], match: str) -> None:
    files = {
        "missing": tmp_path / "nowhere.geojson",
        "unknown": _write(tmp_path / "slick.csv", "lat,lon\n"),
        "empty": _write(tmp_path / "empty.geojson", '{"type": "FeatureCollection", "features": []}'),
        "nan": _write(tmp_path / "nan.geojson",
                      '{"type": "Polygon", "coordinates": [[[-8.7, 41.1], [NaN, 41.1], [-8.6, 41.2], [-8.7, 41.1]]]}'),
        "range": _write(tmp_path / "range.geojson",
                        '{"type": "Polygon", "coordinates": [[[-8.7, 41.1], [-8.6, 141.1], [-8.6, 41.2], [-8.7, 41.1]]]}'),
        "absurd": _write(tmp_path / "absurd.geojson",
                         '{"type": "Polygon", "coordinates": [[[-10, 40], [0, 40], [0, 45], [-10, 40]]]}'),
        "good": MISSIONS / "thesis-blob.geojson",
    }
    result = groundstation("plan", str(files[case]), "--out", str(tmp_path / "out"), *extra)
    assert result.returncode == 2, result.stdout + result.stderr
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: "), result.stderr
    assert re.search(match, lines[0]), lines[0]
    assert "Traceback" not in result.stderr


def test_self_intersection_is_repaired_with_a_warning_line(tmp_path: Path) -> None:
    bowtie = _write(tmp_path / "bowtie.geojson", json.dumps({"type": "Polygon", "coordinates": [[
        [-8.716, 41.178], [-8.714, 41.180], [-8.714, 41.178], [-8.716, 41.180], [-8.716, 41.178]]]}))
    result = groundstation("plan", str(bowtie), "--out", str(tmp_path / "out"))
    assert result.returncode == 0, result.stderr
    warning_lines = [line for line in result.stderr.splitlines() if line.startswith("warning: ")]
    assert any("make_valid" in line for line in warning_lines)
    report = json.loads((tmp_path / "out" / "report.json").read_text())
    assert any("make_valid" in w for w in report["warnings"])


def test_real_nesdis_shapefile_plans(tmp_path: Path) -> None:
    shp = shared_path("data", "slicks", "noaa-nesdis", "20190417_2351.shp")
    # the slick is 8 km long: STORK I's 25 min cannot reach its far end from a vessel 150 m south
    result = groundstation("plan", str(shp), "--out", str(tmp_path), "--swath-width-m", "30", "--no-asv",
                           "--launch", "fixed")
    assert result.returncode == 2 and "endurance" in result.stderr
    result = groundstation("plan", str(shp), "--out", str(tmp_path), "--swath-width-m", "30", "--no-asv",
                           "--endurance-min", "90", "--uav-speed-mps", "10", "--payload-kg", "100")
    assert result.returncode == 0, result.stderr
    report = json.loads((tmp_path / "report.json").read_text())
    assert report["spill"]["area_m2_geodesic"] == pytest.approx(3.39e6, rel=0.01)
    assert report["uav"][0]["metrics"]["coverage"] >= 0.995


def test_plan_only_demo_writes_into_out_demo(tmp_path: Path) -> None:
    result = groundstation("demo", "--plan-only", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert (tmp_path / "out" / "demo" / "plan.png").exists()
    assert "plan.png" in result.stdout and "uav.plan" in result.stdout


def test_plan_shows_every_stage_through_the_writing_when_asked_from_the_start(tmp_path: Path) -> None:
    """GROUNDSTATION_PROGRESS_AFTER_S=0: the operator sees planning and each file being written, in order
    (on a real outline these lines come by themselves after 3 s: writing thousands of sortie files is most
    of a big plan's time)."""
    proc = subprocess.run([sys.executable, "-m", "groundstation", "plan", str(ROOT / "missions/thesis-blob.geojson"),
                           "--out", str(tmp_path / "p")], capture_output=True, text=True, timeout=300,
                          env={**os.environ, "GROUNDSTATION_PROGRESS_AFTER_S": "0"}, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    stages = [line for line in proc.stderr.splitlines() if line.startswith("planning: ")]
    wanted = ["planning: uav1 sortie missions 0/3", "planning: writing uav1's sortie files 0/3",
              "planning: writing plan.geojson", "planning: writing plan.kml", "planning: drawing plan.png",
              "planning: writing report.json"]
    assert [s for s in stages if s in wanted] == wanted, stages
    bad = subprocess.run([sys.executable, "-m", "groundstation", "plan", str(ROOT / "missions/thesis-blob.geojson"),
                          "--out", str(tmp_path / "q")], capture_output=True, text=True, timeout=300,
                         env={**os.environ, "GROUNDSTATION_PROGRESS_AFTER_S": "soon"}, cwd=ROOT)
    assert bad.returncode == 2 and "GROUNDSTATION_PROGRESS_AFTER_S='soon' is not a number" in bad.stderr, bad.stderr
    assert "Traceback" not in bad.stderr
