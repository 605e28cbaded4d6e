"""What the drift model is worth: the headless demo (mock PX4 + mock ASV + synthetic camera + the real
service) on a slick drifting at ``--drift-mps``, with the service told the forecast current, measuring the
drift with the camera, or knowing nothing. Measured against the simulator's truth (the demo's report):
UAV coverage of the slick in its own frame, the ASV's smallest clearance from the oil, loop closed.

``python bench/bench_drift.py [--seeds 3,4] [--drift-mps 0.1] [--jobs 2]`` (about a minute per run, two at once).
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.common import ROOT, write_result  # noqa: E402

MODES = ("forecast", "estimate", "none")


def run_demo(mode: str, seed: int, drift_mps: float, speed: float) -> dict[str, Any]:
    with tempfile.TemporaryDirectory(prefix="bench-drift-") as tmp:
        report = Path(tmp) / "report.json"
        proc = subprocess.run(
            [sys.executable, "-m", "groundstation.demo", "--headless", "--port", "0", "--speed", str(speed),
             "--seed", str(seed), "--drift-mps", str(drift_mps), "--drift-model", mode, "--report", str(report),
             "--data-dir", str(Path(tmp) / "data"), "--timeout", "400"],
            cwd=ROOT, capture_output=True, text=True, timeout=460)
        if proc.returncode != 0 or not report.exists():
            return {"mode": mode, "seed": seed, "completed": False, "error": proc.stderr[-800:]}
        r = json.loads(report.read_text())
    used = (r.get("plan") or {}).get("drift") or {}
    return {"mode": mode, "seed": seed, "completed": r["completed"], "uav_coverage": r["uav_coverage"],
            "asv_min_clearance_m": r["asv_min_clearance_m"], "asv_loop_closed": r["asv_loop_closed"],
            "drift_used_mps": [used.get("east_mps"), used.get("north_mps")], "drift_source": used.get("source"),
            "sim_time_s": r["sim_time_s"], "wall_time_s": r["wall_time_s"]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", default="3,4", help="synthetic slick seeds (default 3,4)")
    parser.add_argument("--drift-mps", type=float, default=0.1)
    parser.add_argument("--speed", type=float, default=10.0, help="simulated seconds per wall second")
    parser.add_argument("--jobs", type=int, default=2)
    args = parser.parse_args()
    seeds = [int(s) for s in args.seeds.split(",")]
    runs = [(m, s) for s in seeds for m in MODES]
    with ThreadPoolExecutor(args.jobs) as pool:
        results = list(pool.map(lambda ms: run_demo(ms[0], ms[1], args.drift_mps, args.speed), runs))
    summary = {}
    for mode in MODES:
        mine = [r for r in results if r["mode"] == mode and r["completed"]]
        summary[mode] = {
            "runs": len(mine), "failed": sum(1 for r in results if r["mode"] == mode and not r["completed"]),
            "uav_coverage_min": min((r["uav_coverage"] for r in mine), default=None),
            "uav_coverage_mean": statistics.fmean(r["uav_coverage"] for r in mine) if mine else None,
            "asv_min_clearance_m": min((r["asv_min_clearance_m"] for r in mine), default=None),
            "asv_loops_closed": sum(1 for r in mine if r["asv_loop_closed"]),
        }
        print(f"{mode:9s} {summary[mode]}", flush=True)
    write_result("bench_drift", {"drift_mps": args.drift_mps, "toward_deg": 45.0, "speed": args.speed,
                                 "seeds": seeds, "summary": summary, "runs": results})


if __name__ == "__main__":
    main()
