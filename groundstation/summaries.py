"""One-line summaries of a vehicle's plan, for the CLI and the figure's title (no matplotlib here: `plan
--no-figure` does not pay for importing it)."""

from __future__ import annotations

import math
from typing import Any

from groundstation.model import BorderPlan, CoveragePlan


def _minutes(seconds: Any) -> str:
    """"18.0 min", or hours past two hours ("52.1 h")."""
    if not (isinstance(seconds, (int, float)) and math.isfinite(seconds)):
        return "?"
    return f"{seconds / 3600:.1f} h" if seconds >= 7200 else f"{seconds / 60:.1f} min"


def _percent(value: Any) -> str:
    return f"{100 * float(value):.1f} %" if isinstance(value, (int, float)) else "?"


def uav_summary(uav: CoveragePlan) -> str:
    """One line: method, swath, sorties, coverage, overspray, time."""
    m = uav.metrics
    n = len(uav.sorties)
    return (f"UAV {uav.vehicle_id} ({uav.method}, swath {uav.swath_width_m:.1f} m): {n} sortie{'s' if n != 1 else ''}, "
            f"coverage {_percent(m.get('coverage'))}, overspray {_percent(m.get('overspray'))}, "
            f"{_minutes(m.get('total_time_s', m.get('mission_time_s')))}")


def asv_summary(asv: BorderPlan) -> str:
    """One line: method, loop length, waypoints, time, clearance, status."""
    m = asv.metrics
    status = "loop completed" if asv.completed else ("STALLED" if asv.stalled else "loop NOT completed")
    if asv.entered_oil:
        status += ", ENTERED OIL"
    clearance = m.get("clearance_min_m")
    clearance_text = f", clearance min {clearance:.1f} m" if isinstance(clearance, (int, float)) else ""
    time_text = f", {_minutes(m['mission_time_s'])}" if "mission_time_s" in m else ""
    return (f"ASV {asv.vehicle_id} (method {asv.method}): {asv.path.length:.0f} m, {len(asv.waypoints)} waypoints"
            f"{time_text}{clearance_text}, {status}")
