"""``groundstation demo``: the whole operation hands-free against the mock vehicles (see
:mod:`groundstation.demo`, which wires them to the service from outside), or with ``--plan-only`` just
the planning demo on the thesis' slick (missions/thesis-blob.geojson) into out/demo.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from groundstation.errors import SpillFormatError

ROOT = Path(__file__).resolve().parents[2]
DEMO_SPILL = ROOT / "missions" / "thesis-blob.geojson"
DEMO_OUT = Path("out") / "demo"


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``demo`` to the CLI."""
    from groundstation.commands.arguments import accept_negative_values
    from groundstation.demo.options import add_demo_arguments

    p = accept_negative_values(subparsers.add_parser(
        "demo", help="run the whole operation with mock vehicles and the dashboard (or --plan-only)",
        description=("Run the whole operation hands-free: a simulated world at Leixoes with a drifting slick, a mock "
                     "PX4 UAV and a mock ASV on MAVLink/UDP, the service in auto mode and the dashboard. Without "
                     "--headless it prints the dashboard URL and keeps serving until Ctrl+C. With --plan-only it "
                     "just plans the thesis' slick into out/demo."),
        formatter_class=argparse.RawDescriptionHelpFormatter))
    add_demo_arguments(p)
    p.add_argument("--plan-only", action="store_true",
                   help="only plan the thesis' slick into --out (no service, no vehicles)")
    p.add_argument("--out", type=Path, default=DEMO_OUT, metavar="DIR",
                   help="output folder of --plan-only (default: out/demo)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """The service demo, or the planning demo with ``--plan-only``."""
    if args.plan_only:
        return run_plan_demo(args.slick or DEMO_SPILL, args.out)
    from groundstation.demo.run import run_demo

    return run_demo(args)


def run_plan_demo(spill: Path, out: Path) -> int:
    """Run the plan command on the demo slick and say where everything went."""
    from groundstation.cli import build_parser

    if not spill.exists():
        raise SpillFormatError(f"demo slick not found: {spill}; run from a full checkout (missions/ is needed)")
    plan_args = build_parser().parse_args(["plan", str(spill), "--out", str(out)])
    status = int(plan_args.func(plan_args))
    where = out.resolve()
    print(f"demo: open {where / 'plan.png'} (figure), upload {where / 'uav.plan'} in QGroundControl and "
          f"{where / 'asv.waypoints'} to the ASV; details in {where / 'report.json'}")
    return status
