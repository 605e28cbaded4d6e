"""The thesis' table 5.1 for real: every ASV border method on one slick, side by side (pure).

``compare_methods`` runs methods I, II (at one or more tangential forces), III and the offset
planner from the same start and returns one row per run; ``format_compare_table`` prints
them. Distance travelled counts from the ASV's start (the offset plan: start -> first
waypoint + the loop); clearance is measured along the path from where it first comes
within 2 kappa of the oil (so the approach does not flatter the mean).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from groundstation.model import BorderParams, BorderPlan, Spill, VehicleProfile
from groundstation.planning.border import plan_border

#: The tangential forces the thesis tried for method II (section 5.5.2).
THESIS_TANGENTIAL_FORCES = (3.2, 16.2, 30.0)

#: Column key, header and format of the printed table, in order.
COLUMNS: tuple[tuple[str, str, str], ...] = (
    ("label", "method", "{}"),
    ("distance_travelled_m", "distance m", "{:.0f}"),
    ("completed", "loop", "{}"),
    ("stalled", "stall", "{}"),
    ("entered_oil", "in oil", "{}"),
    ("clearance_min_m", "clear min m", "{:.1f}"),
    ("clearance_mean_m", "clear mean m", "{:.1f}"),
    ("waypoints", "wps", "{}"),
    ("compute_time_s", "time ms", "{:.0f}"),
)


def _label(params: BorderParams) -> str:
    return f"II (U_t={params.tangential_force:g})" if params.method == "II" else params.method


def _row(plan: BorderPlan, params: BorderParams, start_enu: tuple[float, float]) -> dict[str, Any]:
    """One table row from a plan."""
    m = plan.metrics
    if plan.method == "offset":
        first = plan.waypoints[0]
        distance_m = math.hypot(first.east_m - start_enu[0], first.north_m - start_enu[1]) + plan.path.length
        clear_min, clear_mean = m["clearance_min_m"], m["clearance_mean_m"]
    else:
        distance_m = m["distance_travelled_m"]
        clear_min, clear_mean = m["path_clearance_min_m"], m["path_clearance_mean_m"]
    return {
        "method": plan.method,
        "label": _label(params),
        "tangential_force": params.tangential_force if params.method == "II" else None,
        "distance_travelled_m": float(distance_m),
        "completed": plan.completed,
        "stalled": plan.stalled,
        "entered_oil": plan.entered_oil,
        "clearance_min_m": float(clear_min),
        "clearance_mean_m": float(clear_mean),
        "waypoints": len(plan.waypoints),
        "compute_time_s": plan.compute_time_s,
        "note": plan.note,
    }


def compare_methods(spill: Spill, asv: VehicleProfile, params: BorderParams, start_enu: tuple[float, float],
                    tangential_forces: Sequence[float] | None = None) -> list[dict[str, Any]]:
    """Rows for methods I, II, III and offset, all from ``start_enu``: four rows by default.

    ``tangential_forces`` (e.g. :data:`THESIS_TANGENTIAL_FORCES`) gives one method II row per
    value instead of one at ``params.tangential_force``.
    """
    forces = [params.tangential_force] if tangential_forces is None else list(tangential_forces)
    runs = [dataclasses.replace(params, method="I")]
    runs += [dataclasses.replace(params, method="II", tangential_force=float(f)) for f in forces]
    runs += [dataclasses.replace(params, method="III"), dataclasses.replace(params, method="offset")]
    return [_row(plan_border(spill, asv, p, start_enu), p, start_enu) for p in runs]


def _cell(row: dict[str, Any], key: str, fmt: str) -> str:
    value = row[key]
    if isinstance(value, bool):
        return "yes" if value else "no"
    if key == "compute_time_s":
        value = value * 1000.0
    return fmt.format(value) if value is not None and not (isinstance(value, float) and np.isnan(value)) else "-"


def format_compare_table(rows: Sequence[dict[str, Any]]) -> str:
    """A Markdown table of ``compare_methods`` rows (renders in a terminal and in docs alike).

    >>> print(format_compare_table([{"label": "III", "distance_travelled_m": 1025.4, "completed": True,
    ...     "stalled": False, "entered_oil": False, "clearance_min_m": 4.44, "clearance_mean_m": 9.1,
    ...     "waypoints": 30, "compute_time_s": 0.0123}]))
    | method | distance m | loop | stall | in oil | clear min m | clear mean m | wps | time ms |
    |---|---|---|---|---|---|---|---|---|
    | III | 1025 | yes | no | no | 4.4 | 9.1 | 30 | 12 |
    """
    header = "| " + " | ".join(h for _, h, _ in COLUMNS) + " |"
    rule = "|" + "---|" * len(COLUMNS)
    body = ["| " + " | ".join(_cell(r, k, f) for k, _, f in COLUMNS) + " |" for r in rows]
    return "\n".join([header, rule, *body])


__all__ = ["compare_methods", "format_compare_table", "COLUMNS"]
