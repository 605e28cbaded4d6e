"""``make test``: the whole suite in two concurrent pytest lanes, so CI stays under 30 minutes.

Most of the real-autopilot tier (``sitl``) waits on the simulated clock: PX4 and ArduRover fly in
lockstep at ``--speed 4``, so a lane of them leaves most of the CPU to the rest. The lanes:

- ``core``: everything not marked ``sitl`` or ``cpu_heavy`` (its output streams live);
- ``sitl``: the tier, one autopilot test at a time: the PX4 half (the whole operation on real PX4
  first), then the ArduRover half (the whole operation with both autopilots real last), then the
  ``cpu_heavy`` tests of :data:`HEAVY_FILES` (once no autopilot runs).

Why not more lanes: a third (PX4 and ArduRover side by side) was tried on this 2-core machine and
starved the autopilots themselves (PX4's dataman timed out writing a 1,500-item mission, then its
mission check failed); a ground-station test suite must not make the autopilot it judges fail.

The two whole operations use the fixed ports the issues name (PX4 instance 0, 14540, 14541,
14550) and take a lock (``tests/sitl_support.fixed_ports``), so they never overlap with another
run on the machine. The SITL lane's output goes to a file, printed when it ends; the exit status is
the first failing lane's; each lane lists its 15 slowest tests. Arguments after ``--`` go to every
lane's pytest. ``TEST_LANES=1`` runs the whole suite as one pytest, as before.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PX4_FILES = ["tests/sitl/test_px4_operation.py", "tests/conformance/test_px4_conformance.py",
             "tests/sitl/test_px4_link.py", "tests/sitl/test_harness.py"]
BOAT_FILES = ["tests/sitl/test_ardurover.py", "tests/sitl/test_ardurover_signing.py",
              "tests/conformance/test_asv_conformance.py", "tests/sitl/test_asv_operation.py"]
#: Files holding ``cpu_heavy`` tests (planning the huge real slicks: 1-1.5 min each under load): the SITL lane
#: runs those tests after the autopilots, where the core lane would have had them on its critical path.
HEAVY_FILES = ["tests/planning/test_border_scale.py", "tests/planning/test_contour_properties.py",
               "tests/test_cli_plan_real.py"]


def lanes(extra: list[str]) -> dict[str, list[str]]:
    sitl = sorted(str(p.relative_to(ROOT)) for p in (ROOT / "tests").rglob("test_*.py")
                  if "sitl" in p.parts or p.parent.name == "conformance")
    unplaced = sorted(set(sitl) - set(PX4_FILES) - set(BOAT_FILES))    # a new SITL module: after the PX4 half
    base = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "--durations=15", *extra]
    return {
        "core": [*base, "-m", "not sitl and not cpu_heavy", "tests"],
        "sitl": [*base, "-m", "sitl or cpu_heavy", *PX4_FILES, *unplaced, *BOAT_FILES, *HEAVY_FILES],  # in this order
    }


def main(argv: list[str]) -> int:
    extra = argv[argv.index("--") + 1:] if "--" in argv else []
    if os.environ.get("TEST_LANES") == "1":
        return subprocess.call([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", *extra], cwd=ROOT)
    logs = Path(tempfile.mkdtemp(prefix="test-lanes-"))
    started = time.monotonic()
    procs: dict[str, subprocess.Popen[bytes]] = {}
    ended: dict[str, float] = {}
    for name, cmd in lanes(extra).items():
        out = None if name == "core" else open(logs / f"{name}.log", "wb")
        procs[name] = subprocess.Popen(cmd, cwd=ROOT, stdout=out, stderr=subprocess.STDOUT if out else None)
        print(f"[lanes] {name}: {' '.join(cmd[2:])}" + (f"  (output: {logs / name}.log)" if out else ""),
              flush=True)

    def watch(name: str) -> None:
        procs[name].wait()
        ended[name] = time.monotonic() - started
        if name != "core":
            print(f"\n[lanes] {name} ended ({procs[name].returncode}) after {ended[name] / 60:.1f} min", flush=True)

    threads = [threading.Thread(target=watch, args=(n,), daemon=True) for n in procs]
    for t in threads:
        t.start()
    try:
        for t in threads:
            t.join()
    except KeyboardInterrupt:
        for p in procs.values():
            p.terminate()
        raise
    status = 0
    for name, proc in procs.items():
        if name != "core":
            print(f"\n========== lane {name} ==========", flush=True)
            sys.stdout.write((logs / f"{name}.log").read_text(errors="replace"))
        if proc.returncode not in (0,) and status == 0:
            status = proc.returncode
    print("\n[lanes] " + ", ".join(f"{n}: {'ok' if procs[n].returncode == 0 else f'FAILED ({procs[n].returncode})'} "
                                    f"in {ended[n] / 60:.1f} min" for n in procs)
          + f"; wall {(time.monotonic() - started) / 60:.1f} min", flush=True)
    return status


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
