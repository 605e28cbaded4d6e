"""Option values as operators write them: negative numbers, the one naming convention and its old aliases.

Issue #14: ``--pose -33.8,151.2,60,0,0,0``, ``--uav-home -8.7,41.1`` and ``--drift-mps -0.1,0.05`` gave
"expected one argument". Parsed by the real CLI parser, and run end to end where it matters.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from support import ROOT

from groundstation.cli import build_parser, main

SLICK = str(ROOT / "missions" / "thesis-blob.geojson")


def parse(*argv: str):
    return build_parser().parse_args(list(argv))


@pytest.mark.parametrize(("argv", "dest", "value"), [
    (["plan", SLICK, "--out", "o", "--uav-home", "-8.7,41.1"], "uav_home", [(-8.7, 41.1)]),  # repeatable: a list
    (["plan", SLICK, "--out", "o", "--asv-start", "-33.85,-151.2"], "asv_start", [(-33.85, -151.2)]),
    (["plan", SLICK, "--out", "o", "--drift-mps", "-0.05,0.02"], "drift_mps", (-0.05, 0.02)),
    (["plan", SLICK, "--out", "o", "--current-mps", "-.05,-1e-2"], "current_mps", (-0.05, -0.01)),
    (["plan", SLICK, "--out", "o", "--wind-mps", "-6,0"], "wind_mps", (-6.0, 0.0)),
    (["plan", SLICK, "--out", "o", "--tangential-force", "-1"], "tangential_force", -1.0),
    (["detect", "x.png", "--out", "o", "--pose", "-33.85,151.21,60,0,0,0"], "pose", (-33.85, 151.21, 60, 0, 0, 0)),
    (["detect", "x.png", "--out", "o", "--pose", "33.85,-151.21,60,-2,-5,-90"], "pose",
     (33.85, -151.21, 60, -2, -5, -90)),
    (["detect", "x.png", "--out", "o", "--time-offset-s", "-2.5"], "time_offset_s", -2.5),
    (["sim", "--uav-home", "-33.85,151.21"], "uav_home", (-33.85, 151.21)),
    (["sim", "--home", "-33.85,151.21"], "uav_home", (-33.85, 151.21)),
    (["sim", "--asv-start", "-33.86,151.2"], "asv_start", (-33.86, 151.2)),
    (["sim", "--wind-mps", "-3,-4"], "wind_mps", (-3.0, -4.0)),
    (["sim", "--current-mps", "-0.2,0.1"], "current_mps", (-0.2, 0.1)),
    (["demo", "--drift-mps", "-0.05,0.02"], "drift_mps", (-0.05, 0.02)),
])
def test_negative_values_are_taken_as_written(argv: list[str], dest: str, value: object) -> None:
    args = parse(*argv)
    got = getattr(args, dest)
    if isinstance(value, list):  # a repeatable option: one entry per use
        assert len(got) == len(value) and all(g == pytest.approx(v) for g, v in zip(got, value))
    else:
        assert got == pytest.approx(value)


def test_a_real_option_after_a_negative_value_is_still_an_option() -> None:
    args = parse("plan", SLICK, "--uav-home", "-8.7,41.1", "--out", "o", "--no-asv")
    assert args.uav_home == [(-8.7, 41.1)] and args.no_asv and str(args.out) == "o"
    with pytest.raises(SystemExit):  # an option with no value is still refused
        parse("plan", SLICK, "--out", "o", "--uav-home", "--no-asv")


@pytest.mark.parametrize(("old", "new", "dest", "value"), [
    (["plan", SLICK, "--out", "o", "--application-rate-kg-ha", "3"],
     ["plan", SLICK, "--out", "o", "--application-rate-kg-per-ha", "3"], "application_rate_kg_per_ha", 3.0),
    (["detect", "x", "--out", "o", "--time-offset", "5"], ["detect", "x", "--out", "o", "--time-offset-s", "5"],
     "time_offset_s", 5.0),
    (["detect", "x", "--out", "o", "--hfov", "90"], ["detect", "x", "--out", "o", "--hfov-deg", "90"], "hfov_deg", 90.0),
    (["sim", "--duration", "4"], ["sim", "--duration-s", "4"], "duration_s", 4.0),
    (["sim", "--loss", "10"], ["sim", "--loss-pct", "10"], "loss_pct", 10.0),
    (["sim", "--latency", "0.05"], ["sim", "--latency-s", "0.05"], "latency_s", 0.05),
    (["sim", "--battery", "20"], ["sim", "--battery-pct", "20"], "battery_pct", 20.0),
    (["sim", "--home", "41,-8"], ["sim", "--uav-home", "41,-8"], "uav_home", (41.0, -8.0)),
    (["demo", "--rate-kg-per-ha", "3"], ["demo", "--application-rate-kg-per-ha", "3"], "rate_kg_per_ha", 3.0),
    (["demo", "--timeout", "90"], ["demo", "--timeout-s", "90"], "timeout", 90.0),
    # the demo's older one-number drift: that speed toward the north-east, as EAST,NORTH
    (["demo", "--drift-mps", "0.1"], ["demo", "--drift-mps", "0.0707107,0.0707107"], "drift_mps", (0.0707107, 0.0707107)),
])
def test_old_spellings_stay_as_aliases(old: list[str], new: list[str], dest: str, value: object) -> None:
    assert getattr(parse(*old), dest) == pytest.approx(value) == getattr(parse(*new), dest)


def test_sim_wind_as_east_north_equals_the_older_speed_and_bearing() -> None:
    from groundstation.commands.sim import build_world

    polar = build_world(parse("sim", "--wind", "5,270", "--current", "0.2,180"))
    cartesian = build_world(parse("sim", "--wind-mps", "-5,0", "--current-mps", "0,-0.2"))
    assert (polar.wind.east, polar.wind.north) == pytest.approx((cartesian.wind.east, cartesian.wind.north), abs=1e-9)
    assert (polar.current.east, polar.current.north) == pytest.approx((0.0, -0.2), abs=1e-9)
    with pytest.raises(SystemExit):
        parse("sim", "--wind", "5,270", "--wind-mps", "-5,0")


def test_plan_with_a_westward_drift_runs_end_to_end(tmp_path: Path) -> None:
    result = subprocess.run([sys.executable, "-m", "groundstation", "plan", SLICK, "--out", str(tmp_path),
                             "--drift-mps", "-0.05,0.02", "--outline-age-min", "10"],
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    drift = json.loads((tmp_path / "report.json").read_text())["drift"]
    assert (drift["east_mps"], drift["north_mps"]) == pytest.approx((-0.05, 0.02))
    assert "moved with the slick's drift" in result.stdout


def test_detect_in_the_southern_and_western_hemispheres(tmp_path: Path) -> None:
    import cv2
    import numpy as np

    from groundstation.model import CameraModel, CameraPose
    from groundstation.sim.render import Scene, random_slick, render_frame

    slick = random_slick(np.random.default_rng(11), (8.0, -4.0), 30.0)
    image = tmp_path / "frame.png"
    cv2.imwrite(str(image), render_frame(Scene(slicks=(slick,)), CameraPose(0.0, 0.0, 120.0), CameraModel(), seed=2))
    assert main(["detect", str(image), "--pose", "-33.85,-151.21,120,0,0,0", "--out", str(tmp_path / "o")]) == 0
    ring = json.loads((tmp_path / "o" / "slick.geojson").read_text())["features"][0]["geometry"]["coordinates"][0]
    lon, lat = np.mean(np.asarray(ring), axis=0)
    assert lat == pytest.approx(-33.85, abs=0.001) and lon == pytest.approx(-151.21, abs=0.001)
