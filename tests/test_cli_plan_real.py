"""The real slick outlines (NOAA/NESDIS, KSAT) plan at the default vehicles, measured from the written files."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from plan_measure import Metric, slick_wgs84, sprayed_legs, swath_union
from support import shared_path

REAL = {"taylor": ("noaa-nesdis", "20190417_2351.shp"), "ksat": ("ksat", "RS2_20151116_Oil.gml"),
        "may14": ("noaa-nesdis", "Overflight1050_May14.shp")}


@pytest.mark.cpu_heavy
@pytest.mark.parametrize("name", sorted(REAL))
def test_a_real_outline_plans_at_the_default_vehicles_and_its_sprayed_legs_cover_it(tmp_path: Path,
                                                                                     name: str) -> None:
    source = shared_path("data", "slicks", *REAL[name])
    out = tmp_path / name
    result = subprocess.run([sys.executable, "-m", "groundstation", "plan", str(source), "--out", str(out),
                             "--no-figure"], capture_output=True, text=True, timeout=900)
    assert result.returncode == 0, result.stderr
    assert "Traceback" not in result.stderr
    report = json.loads((out / "report.json").read_text())
    wgs = slick_wgs84(report, out)
    metric = Metric(wgs.centroid.y, wgs.centroid.x)
    oil = metric.geom(wgs)
    legs = sprayed_legs(out / "uav.plan", metric)
    covered = oil.intersection(swath_union(legs, report["uav"][0]["swath_width_m"])).area / oil.area
    assert covered >= 0.99, covered
    # beyond one launch point's reach: the sorties launch from a support vessel, and say so
    assert report["uav"][0]["metrics"]["launch"] == "vessel"
    assert any("launch from a support vessel" in w for w in report["warnings"])
    # the ASV's loop fits the autopilot's item limit (its spacing widened, and said so, where it must)
    assert all(a["waypoints"] < 2000 for a in report["asv"])
    cap = report["capacity"]
    assert cap["time_to_treat_h"] > 0 and cap["hectares_per_day"] > 0 and cap["sorties"] > 100
