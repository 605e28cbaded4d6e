"""The demo's command-line options (argparse only: the CLI reads them without starting anything)."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from groundstation.commands.arguments import numbers

#: The demo slick's default drift: 0.1 m/s toward the north-east.
DEFAULT_DRIFT_EN_MPS = (0.1 * math.sin(math.radians(45.0)), 0.1 * math.cos(math.radians(45.0)))


def drift_vector(text: str) -> tuple[float, float]:
    """``EAST,NORTH`` in m/s, toward (as ``plan --drift-mps``); one number, the older form: that speed toward
    the north-east."""
    if "," not in text:
        (speed,) = numbers(text, 1, "a speed in m/s or EAST,NORTH", "0.1 or 0.07,0.07")
        return speed * math.sin(math.radians(45.0)), speed * math.cos(math.radians(45.0))
    east, north = numbers(text, 2, "EAST,NORTH in m/s", "0.07,0.07 or -0.05,0.02")
    return east, north


def add_demo_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--headless", action="store_true", help="no browser; run to completion and exit")
    parser.add_argument("--speed", type=float, default=5.0, help="simulated seconds per wall second (default 5)")
    parser.add_argument("--report", type=Path, help="write the JSON mission report here")
    parser.add_argument("--port", type=int, default=8080, help="service port (0 = any free port; default 8080)")
    parser.add_argument("--no-browser", action="store_true", help="do not open the dashboard")
    parser.add_argument("--slick", type=Path, help="slick outline (GeoJSON, WGS84) instead of the synthetic blob")
    parser.add_argument("--seed", type=int, default=3, help="seed of the synthetic slick (default 3)")
    parser.add_argument("--radius-m", type=float, default=50.0, help="radius of the synthetic slick (default 50)")
    parser.add_argument("--drift-mps", type=drift_vector, default=DEFAULT_DRIFT_EN_MPS, metavar="EAST,NORTH",
                        help="the slick's drift, m/s toward (default 0.0707,0.0707: 0.1 m/s to the north-east); "
                             "one number: that speed toward the north-east")
    parser.add_argument("--drift-model", choices=("forecast", "estimate", "none"), default="forecast",
                        help="what the service knows of the drift: the forecast current (the simulator's own; "
                             "default), only what it measures with the camera, or nothing (it then plans as if the "
                             "slick stood still)")
    parser.add_argument("--application-rate-kg-per-ha", "--rate-kg-per-ha", dest="rate_kg_per_ha", type=float,
                        default=4.0,
                        help="powder application rate (default 4 kg/ha: one 4.9 kg load covers the demo slick)")
    parser.add_argument("--data-dir", type=Path, help="service data directory (default: a temporary one)")
    parser.add_argument("--timeout-s", "--timeout", dest="timeout", type=float, default=280.0, metavar="S",
                        help="give up after this many wall seconds (default 280)")
