"""The demo's mission report, measured against the simulator's truth, never the plan.

- ``uav_coverage``: share of the true slick that received product according to the mock's spray
  log, in the slick's own frame (each drop is moved back by the drift since t = 0);
  ``uav_coverage_half_rate``: the same, counting only cells that got at least half the planned rate;
- ``asv_min_clearance_m``: the smallest distance from the ASV's actual track (sampled from the
  mock) to the slick at that moment (negative = inside the oil);
- ``asv_loop_closed``: the actual track passed every loop waypoint it was given (as planned, or moved
  with the drift when the service knows it) within the acceptance radius and came back to the first;
- durations (wall and simulated) and the product used.
"""

from __future__ import annotations

import argparse
import math
from typing import Any

import numpy as np
from shapely.geometry import Point, Polygon

from groundstation.demo.scene import Scenario, Truth
from groundstation.sim.world import DoseMap


def uav_coverage(world: Any, slick0: Polygon, drift: tuple[float, float], vehicle_id: str = "uav1",
                 min_kg_per_m2: float = 1e-9) -> float:
    """Share of the slick (in its own frame) that got at least ``min_kg_per_m2``, from the mock's spray log."""
    minx, miny, maxx, maxy = slick0.bounds
    half = max(abs(minx), abs(maxx), abs(miny), abs(maxy)) + 100.0
    dose = DoseMap(half_size_m=half, cell_m=0.5)
    for d in world.spray.drops:
        if d.vehicle_id == vehicle_id:
            dose.deposit(d.east_m - drift[0] * d.time_s, d.north_m - drift[1] * d.time_s, d.width_m, d.kg)
    return dose.coverage_of(slick0, min_kg_per_m2)


def asv_clearance(track: list[tuple[float, float, float]], slick0: Polygon, drift: tuple[float, float],
                  started_s: float) -> float:
    """Smallest signed distance from the actual track to the slick at that time (inside < 0)."""
    best = math.inf
    for t, e, n in track:
        if t < started_s:
            continue
        p = Point(e - drift[0] * t, n - drift[1] * t)     # the boat in the slick's frame
        d = -slick0.exterior.distance(p) if slick0.contains(p) else slick0.distance(p)
        best = min(best, d)
    return best


def loop_closed(track: list[tuple[float, float, float]], loop_en: list[tuple[float, float]],
                radius_m: float, started_s: float, closing: tuple[float, float] | None = None) -> bool:
    """The track passed every loop waypoint in order and returned to the first (or to ``closing``: where
    the mission's last waypoint, the first one moved on with the drift, put it)."""
    pts = np.array([(e, n) for t, e, n in track if t >= started_s])
    if len(pts) == 0 or len(loop_en) < 3:
        return False
    i = 0
    for target in [*loop_en, closing or loop_en[0]]:
        d = np.hypot(pts[i:, 0] - target[0], pts[i:, 1] - target[1])
        hits = np.nonzero(d <= radius_m)[0]
        if len(hits) == 0:
            return False
        i += int(hits[0])
    return True


def build_report(scenario: Scenario, world: Any, truth: Truth, operation: dict[str, Any],
                 plan: dict[str, Any] | None, asv_mission: list[tuple[float, float]], wall_s: float,
                 args: argparse.Namespace) -> dict[str, Any]:
    run_started = 0.0   # the whole track: the transit to the loop must not cross oil either
    report: dict[str, Any] = {
        "completed": operation.get("state") == "completed",
        "operation": operation,
        "speed": args.speed,
        "wall_time_s": round(wall_s, 2),
        "sim_time_s": round(world.clock.now(), 1),
        "slick_area_m2": round(scenario.slick_enu.area, 1),
        "drift_mps": round(math.hypot(*args.drift_mps), 4),
        "drift_en_mps": [round(v, 4) for v in args.drift_mps],
        "drift_model": args.drift_model,
        "uav_coverage": round(uav_coverage(world, scenario.slick_enu, scenario.drift_en_mps), 4),
        "uav_coverage_half_rate": round(uav_coverage(world, scenario.slick_enu, scenario.drift_en_mps,
                                                     min_kg_per_m2=args.rate_kg_per_ha / 1e4 / 2), 4),
        "uav_product_kg": round(world.spray.total_kg("uav1"), 3),
        "asv_product_kg": round(world.spray.total_kg("asv1"), 3),
        "asv_min_clearance_m": round(asv_clearance(truth.asv_track, scenario.slick_enu, scenario.drift_en_mps,
                                                   run_started), 2),
        # the mission repeats its first waypoint at the end (moved on with the drift): that closes the loop
        "asv_loop_closed": loop_closed(truth.asv_track, asv_mission[:-1], 12.0, run_started,
                                       closing=asv_mission[-1] if asv_mission else None),
        "asv_track_points": len(truth.asv_track),
        "durations_s": {"wall": round(wall_s, 2), "operation_wall": operation.get("times_s", {}),
                        "sim": round(world.clock.now(), 1)},
    }
    report["product_kg"] = round(report["uav_product_kg"] + report["asv_product_kg"], 3)
    if plan is not None:
        report["plan_id"] = plan["id"]
        report["plan"] = {k: plan["report"].get(k) for k in ("product_kg", "spill_area_m2", "compute_time_s", "drift")}
    return report
