"""The acceptance run: ``groundstation demo --headless --speed 10 --report FILE`` (mock vehicles over UDP)."""

from __future__ import annotations

import json
import math
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.e2e
@pytest.mark.timeout(330)
@pytest.mark.parametrize("drift_model", ["forecast", "estimate"])
def test_headless_demo_at_10x(tmp_path: Path, drift_model: str) -> None:
    """The slick drifts at 0.1 m/s (the demo's default). ``forecast``: the service is told the current;
    ``estimate``: it measures the drift with the UAV's camera while surveying and mapping."""
    report_path = tmp_path / "report.json"
    started = time.monotonic()
    proc = subprocess.run(
        [sys.executable, "-m", "groundstation.demo", "--headless", "--speed", "10", "--port", "0",
         "--drift-model", drift_model,
         "--report", str(report_path), "--data-dir", str(tmp_path / "data"), "--timeout", "290"],
        cwd=ROOT, capture_output=True, text=True, timeout=320)
    wall = time.monotonic() - started
    assert proc.returncode == 0, proc.stderr[-3000:]
    report = json.loads(report_path.read_text())
    assert report["completed"] is True
    assert wall < 300.0
    assert report["uav_coverage"] >= 0.95, report
    assert report["asv_min_clearance_m"] > 0.0, report       # the actual track never entered the oil
    assert report["asv_loop_closed"] is True, report
    assert report["uav_product_kg"] > 0 and report["product_kg"] >= report["uav_product_kg"]
    assert {"wall", "sim"} <= set(report["durations_s"])
    used = report["plan"]["drift"]
    assert used["source"] == ("forcing" if drift_model == "forecast" else "estimated")
    truth = report["drift_en_mps"]                 # what the simulated slick really did (EAST,NORTH)
    assert math.hypot(used["east_mps"] - truth[0], used["north_mps"] - truth[1]) <= 0.02, used
    # the UAV climbed over the reported position, mapped the slick at rest, and the plan ran
    assert list(report["operation"]["times_s"]) == ["surveying", "mapping", "planning", "awaiting_approval",
                                                    "running", "completed"]
    print(json.dumps({k: report[k] for k in ("uav_coverage", "asv_min_clearance_m", "asv_loop_closed",
                                             "product_kg", "wall_time_s")}))
