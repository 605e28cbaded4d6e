"""Run every benchmark: ``python -m bench [--save] [--out DIR] [NAME ...]`` (or ``make bench``).

Each ``bench_*.py`` runs in a process of its own, one after the other, so one that exits (``sys.exit``),
fails or crashes is reported and the others still run; the exit status is 1 when any failed. Results go to
out/bench/ (or ``--out DIR``), and into the committed bench/results/ only with ``--save`` (or
``BENCH_SAVE=1``): see :mod:`bench.common`.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m bench", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("names", nargs="*", metavar="NAME", help="benchmarks to run (default: every bench_*.py)")
    p.add_argument("--save", action="store_true",
                   help="write the results into bench/results/ (the committed figures); also BENCH_SAVE=1")
    p.add_argument("--out", type=Path, metavar="DIR",
                   help="where results go when not saved (default: $BENCH_OUT or out/bench)")
    p.add_argument("--dir", type=Path, default=HERE, metavar="DIR", help="folder of the benchmarks (default bench/)")
    return p


def main(argv: list[str]) -> int:
    args = _parser().parse_args(argv)
    folder = args.dir.resolve()
    names = [n.removesuffix(".py") for n in args.names] or sorted(p.stem for p in folder.glob("bench_*.py"))
    missing = [n for n in names if not (folder / f"{n}.py").is_file()]
    if missing:
        known = ", ".join(sorted(p.stem for p in folder.glob("bench_*.py")))
        print(f"no benchmark {', '.join(missing)} in {folder}; there are: {known}", file=sys.stderr)
        return 2
    env = _environment(args)
    where = "bench/results (--save)" if env.get("BENCH_SAVE") == "1" else env["BENCH_OUT"]
    print(f"bench: {len(names)} benchmark(s); results into {where}", flush=True)
    outcomes: list[tuple[str, int, float]] = []
    for name in names:
        print(f"== {name}", flush=True)
        started = time.monotonic()
        status = subprocess.run([sys.executable, str(folder / f"{name}.py")], cwd=ROOT, env=env).returncode
        outcomes.append((name, status, time.monotonic() - started))
        if status != 0:
            print(f"== {name} FAILED (exit status {status}); going on with the others", flush=True)
    failed = [n for n, status, _ in outcomes if status != 0]
    print("bench: " + "; ".join(f"{n} {'ok' if s == 0 else f'FAILED ({s})'} in {t:.0f} s" for n, s, t in outcomes))
    if failed:
        print(f"bench: {len(failed)} of {len(outcomes)} failed: {', '.join(failed)}", file=sys.stderr)
        return 1
    return 0


def _environment(args: argparse.Namespace) -> dict[str, str]:
    """The benchmarks' environment: the repository importable (``bench.common``), where results go."""
    from bench.common import SCRATCH, saving

    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), *filter(None, [env.get("PYTHONPATH")])])
    if args.save or saving():
        env["BENCH_SAVE"] = "1"
    else:
        env.pop("BENCH_SAVE", None)
    env["BENCH_OUT"] = str((args.out or Path(env.get("BENCH_OUT") or SCRATCH)).resolve())
    return env


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
