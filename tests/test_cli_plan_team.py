"""`groundstation plan --uavs N --asvs M` as a real subprocess, measured from the files it writes."""

from __future__ import annotations

import itertools
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import shapely
from plan_measure import Metric, slick_wgs84, sprayed_legs, swath_union, wpl_points
from shapely.geometry import LineString, Point
from support import ROOT

BLOB = ROOT / "missions" / "thesis-blob.geojson"


def groundstation(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "groundstation", *args], capture_output=True, text=True, timeout=600)


def test_three_uavs_and_two_asvs_share_the_slick(tmp_path: Path) -> None:
    out = tmp_path / "team"
    result = groundstation("plan", str(BLOB), "--uavs", "3", "--asvs", "2", "--out", str(out), "--no-figure")
    assert result.returncode == 0, result.stderr
    report = json.loads((out / "report.json").read_text())
    names = sorted(p.name for p in out.iterdir())
    assert {"uav1.plan", "uav2.plan", "uav3.plan", "asv1.waypoints", "asv2.waypoints"} <= set(names)
    assert "uav.plan" not in names and "asv.waypoints" not in names
    sorties = sorted(p.name for p in (out / "sorties").iterdir())
    assert {s.split("-")[0] for s in sorties} == {"uav1", "uav2", "uav3"}

    wgs = slick_wgs84(report, out)
    c = wgs.centroid
    metric = Metric(c.y, c.x)
    oil = metric.geom(wgs)
    swath = report["uav"][0]["swath_width_m"]
    strips = [swath_union(sprayed_legs(out / f"uav{k}.plan", metric), swath) for k in (1, 2, 3)]
    together = shapely.union_all(strips)
    assert oil.intersection(together).area >= 0.99 * oil.area
    for a, b in itertools.combinations(strips, 2):
        assert oil.intersection(a).intersection(b).area <= 0.05 * oil.area
    for strip in strips:
        assert oil.intersection(strip).area > 0.10 * oil.area
    # the sortie files hold the same legs as the all-sorties files
    per_sortie = shapely.union_all([swath_union(sprayed_legs(f, metric), swath) for f in (out / "sorties").iterdir()])
    assert per_sortie.symmetric_difference(together).area < 1e-3 * oil.area

    boats = [wpl_points(out / f"asv{k}.waypoints", metric) for k in (1, 2)]
    for pts in boats:
        assert len(pts) >= 3
        assert np.hypot(*np.diff(pts, axis=0).T).min() >= 30.0 * 0.999
        assert min(LineString(pts[i:i + 2]).distance(oil) for i in range(len(pts) - 1)) >= 5.0
    # together they surround the slick: every ray from its centroid meets one of their legs
    arcs = shapely.union_all([LineString(p) for p in boats])
    centre = oil.centroid
    reach = 10 * math.sqrt(oil.area)
    for bearing in np.radians(np.arange(0, 360, 5)):
        ray = LineString([centre, Point(centre.x + reach * math.sin(bearing), centre.y + reach * math.cos(bearing))])
        assert ray.intersects(arcs), math.degrees(bearing)

    cap = report["capacity"]
    assert cap["time_to_treat_h"] > 0 and cap["hectares_per_day"] > 0
    assert cap["sorties"] == sum(u["metrics"]["sorties"] for u in report["uav"]) == len(sorties)
    assert "capacity: slick at 41." in result.stdout and "ha a day" in result.stdout


def test_one_vehicle_of_a_kind_keeps_todays_file_names(tmp_path: Path) -> None:
    result = groundstation("plan", str(BLOB), "--out", str(tmp_path), "--no-figure")
    assert result.returncode == 0, result.stderr
    assert (tmp_path / "uav.plan").is_file() and (tmp_path / "asv.waypoints").is_file()
    assert all(p.name[0].isdigit() for p in (tmp_path / "sorties").iterdir())
    report = json.loads((tmp_path / "report.json").read_text())
    assert report["capacity"]["sorties"] == report["uav"][0]["metrics"]["sorties"]
    assert set(report["launch_points"]) == {"uav_home", "asv_start"}


def test_team_options_say_what_is_wrong(tmp_path: Path) -> None:
    for extra, words in ((["--uavs", "0"], "--uavs 0 must be 1 to 20"),
                         (["--uavs", "2", "--uav-home", "41.17,-8.72", "--uav-home", "41.17,-8.71",
                           "--uav-home", "41.17,-8.70"], "3 --uav-home points for --uavs 2"),
                         (["--operating-hours-per-day", "30"], "--operating-hours-per-day 30.0 must be in (0, 24]")):
        result = groundstation("plan", str(BLOB), "--out", str(tmp_path / "x"), *extra)
        assert result.returncode == 2 and words in result.stderr, result.stderr
        assert len(result.stderr.strip().splitlines()) == 1
