"""Helpers shared by benchmarks: machine description, result files, the shared data folder.

Results go to bench/results/ (the committed figures) only when asked: ``BENCH_SAVE=1`` (what
``python -m bench --save`` sets); otherwise to ``BENCH_OUT`` when set, else out/bench/ (not tracked).
:func:`write_result` says where it wrote.
"""

from __future__ import annotations

import json
import os
import platform
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("GROUNDSTATION_SHARED", ROOT.parent / "shared"))
RESULTS = ROOT / "bench" / "results"
#: Where results go when not saved into bench/results (git-ignored).
SCRATCH = ROOT / "out" / "bench"


def saving() -> bool:
    """Whether results are to be written into bench/results (``BENCH_SAVE`` set to 1, true or yes)."""
    return os.environ.get("BENCH_SAVE", "").strip().lower() in ("1", "true", "yes")


def results_dir() -> Path:
    """bench/results when :func:`saving`, else ``BENCH_OUT`` or out/bench."""
    if saving():
        return RESULTS
    return Path(os.environ.get("BENCH_OUT") or SCRATCH)


def machine() -> dict[str, Any]:
    cpu = platform.processor() or ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"cpu": cpu, "cores": os.cpu_count(), "python": platform.python_version(),
            "system": f"{platform.system()} {platform.machine()}"}


def write_result(name: str, data: dict[str, Any]) -> Path:
    """Write ``<name>.json`` into :func:`results_dir` and say where (and how to keep it)."""
    folder = results_dir()
    folder.mkdir(parents=True, exist_ok=True)
    out = folder / f"{name}.json"
    payload = {"benchmark": name, "when": time.strftime("%Y-%m-%d %H:%M:%S"), "machine": machine(), **data}
    out.write_text(json.dumps(payload, indent=2, default=float) + "\n")
    hint = "" if saving() else " (not saved into bench/results: BENCH_SAVE=1 or python -m bench --save does)"
    print(f"wrote {out}{hint}", flush=True)
    return out
