"""`groundstation plan` end to end on the real outlines and the huge cases of issue #13, each its own process.

Per case: wall time, peak memory (the child's max RSS), exit status, sorties, coverage (the plan's), the
capacity, the last line on stderr for a refusal. The thesis blob is planned in the same run as the
reference (the ratio is what counts on this shared machine). Targets: the three real outlines plan at
the default vehicles; Shell Glider (152 km2) and a 50 km square end within 300 s with a plan or one line,
under 2 GB.

    python -m bench bench_real_slicks        # or: make bench BENCH_ARGS=bench_real_slicks
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from common import ROOT, SHARED, write_result

SLICKS = SHARED / "data" / "slicks"


def _square(folder: Path) -> Path:
    from shapely.geometry import box, mapping

    from groundstation.geo import leixoes

    wgs = leixoes().geom_to_wgs84(box(0.0, 1000.0, 50_000.0, 51_000.0))
    path = folder / "square-50km.geojson"
    path.write_text(json.dumps({"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": {"name": "50 km square"}, "geometry": mapping(wgs)}]}))
    return path


def _run(name: str, spill: Path, out: Path, *extra: str) -> dict:
    """One `plan` in a child process: wall, peak RSS of that child, what it wrote or said."""
    cmd = [sys.executable, "-c", "import resource, sys, runpy; sys.argv = ['groundstation'] + sys.argv[1:]; "
           "from groundstation.cli import main\ntry:\n    code = main()\nexcept SystemExit as e:\n    code = e.code\n"
           "print('MAXRSS_KB', resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, file=sys.stderr)\n"
           "sys.exit(code)", "plan", str(spill), "--out", str(out), "--no-figure", *extra]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=900, cwd=ROOT)
    wall = time.perf_counter() - t0
    lines = proc.stderr.strip().splitlines()
    rss = next((int(line.split()[1]) for line in lines if line.startswith("MAXRSS_KB")), None)
    said = [line for line in lines if not line.startswith("MAXRSS_KB")]
    row = {"case": name, "args": extra, "exit": proc.returncode, "wall_s": round(wall, 2),
           "peak_rss_mb": round(rss / 1024, 1) if rss else None,
           "progress_lines": sum(line.startswith("planning:") for line in said)}
    if proc.returncode == 0:
        report = json.loads((out / "report.json").read_text())
        row.update(sorties=report["capacity"]["sorties"], time_to_treat_h=report["capacity"]["time_to_treat_h"],
                   hectares_per_day=report["capacity"]["hectares_per_day"],
                   coverage=[u["metrics"]["coverage"] for u in report["uav"]],
                   launch=[u["metrics"].get("launch") for u in report["uav"]],
                   asv_waypoints=[a["waypoints"] for a in report["asv"]])
    else:
        row["said"] = [line for line in said if line.startswith("error:")][-1:] or said[-1:]
    print(f"{name:28s} exit {row['exit']}  {row['wall_s']:7.1f} s  {row['peak_rss_mb']} MB  "
          f"{row.get('sorties', row.get('said'))}", flush=True)
    return row


def main() -> None:
    if not SLICKS.is_dir():
        sys.exit(f"skipped: {SLICKS} is absent (the shared data)")
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        cases = [
            ("reference: thesis blob", ROOT / "missions" / "thesis-blob.geojson"),
            ("Taylor (NESDIS, 3.39 km2)", SLICKS / "noaa-nesdis" / "20190417_2351.shp"),
            ("KSAT (17.5 km2)", SLICKS / "ksat" / "RS2_20151116_Oil.gml"),
            ("May 14 overflight", SLICKS / "noaa-nesdis" / "Overflight1050_May14.shp"),
            ("Shell Glider (152 km2)", SLICKS / "noaa-nesdis" / "20160516_0013d.shp"),
            ("50 km square", _square(folder)),
        ]
        rows = [_run(name, spill, folder / f"out{k}") for k, (name, spill) in enumerate(cases)]
        rows.append(_run("Shell Glider, 2 UAVs", cases[4][1], folder / "out-sg2", "--uavs", "2"))
    reference = rows[0]["wall_s"]
    for row in rows:
        row["wall_vs_reference"] = round(row["wall_s"] / reference, 1)
    write_result("bench_real_slicks", {"load_avg_start": os.getloadavg(), "rows": rows,
                                       "reference_wall_s": reference})


if __name__ == "__main__":
    main()
