"""The files ``groundstation plan`` writes for each vehicle of the team (see :mod:`groundstation.commands.plan`).

One UAV: ``uav.plan`` and ``sorties/NN.plan``; N > 1: ``uavK.plan`` and ``sorties/uavK-NN.plan``.
One ASV: ``asv.waypoints``; M > 1: ``asvK.waypoints``. Every mission is validated before it is written.
"""

from __future__ import annotations

import argparse
import dataclasses
import warnings
from pathlib import Path
from typing import TYPE_CHECKING, Any

from groundstation.planning import progress

if TYPE_CHECKING:
    from groundstation.model import (BorderParams, BorderPlan, CoveragePlan, GeoPoint, Mission, Plan,
                                     VehicleProfile)
    from groundstation.planning.drift import Drift

#: PX4 keeps at most this many mission items; bigger missions go up sortie by sortie.
PX4_MAX_ITEMS = 2000


def uav_names(index: int, count: int) -> tuple[str, str]:
    """(the all-sorties file, the sortie file prefix) of UAV ``index`` (0-based) of ``count``."""
    return ("uav.plan", "") if count == 1 else (f"uav{index + 1}.plan", f"uav{index + 1}-")


def asv_name(index: int, count: int) -> str:
    """The waypoint file of ASV ``index`` (0-based) of ``count``."""
    return "asv.waypoints" if count == 1 else f"asv{index + 1}.waypoints"


def write_uav_files(plan: Plan, coverage: CoveragePlan, index: int, out: Path, home: GeoPoint,
                    args: argparse.Namespace, uav: VehicleProfile, drift: Drift,
                    moves: list[dict[str, Any]]) -> dict[str, Any]:
    """One UAV's files: every sortie alone (what is flown) and all of them in one file (for inspection)."""
    from groundstation.io.qgc import write_qgc_plan
    from groundstation.planning.missions import SprayerConfig, uav_mission, validate_mission

    name, prefix = uav_names(index, len(plan.uav))
    sprayer = SprayerConfig(command=args.sprayer_command, servo_channel=args.sprayer_channel)
    speed = uav.cruise_speed_mps
    sorties: list[Mission] = []
    start_s = args.start_in_min * 60.0
    width = max(2, len(str(len(coverage.sorties))))
    names = [f"sorties/{prefix}{k + 1:0{width}d}.plan" for k in range(len(coverage.sorties))]
    for k in range(len(coverage.sorties)):
        if k % 100 == 0:
            progress.report(f"{coverage.vehicle_id} sortie missions", k, len(coverage.sorties))
        one = uav_mission(coverage, plan.spill.frame, home, sprayer, sortie=k, takeoff_alt_m=args.takeoff_alt_m)
        one = moved(one, plan, drift, args.outline_age_min * 60.0 + start_s, uav, names[k], moves)
        validate_mission(one, max_items=PX4_MAX_ITEMS, max_alt_m=uav.max_altitude_m)
        sorties.append(one)
        start_s += coverage.sorties[k].duration_s + args.refill_min * 60.0
    full = dataclasses.replace(sorties[0], items=tuple(i for one in sorties for i in one.items))
    validate_mission(full, max_items=10**9, max_alt_m=uav.max_altitude_m)
    files: dict[str, Any] = {"uav_plan": str(write_qgc_plan(full, out / name, speed, speed)), "sorties": []}
    for k, (one, n) in enumerate(zip(sorties, names)):
        if k % 100 == 0:
            progress.report(f"writing {coverage.vehicle_id}'s sortie files", k, len(sorties))
        files["sorties"].append(str(write_qgc_plan(one, out / n, speed, speed)))
    if len(full.items) > PX4_MAX_ITEMS:
        warnings.warn(f"{name} has {len(full.items)} items, more than PX4 keeps ({PX4_MAX_ITEMS}); "
                      "upload the sortie files one by one", stacklevel=2)
    if len(sorties) > 1 and moves:
        warnings.warn(f"{coverage.vehicle_id}: sorties 2-{len(sorties)} are moved for the drift as if each starts "
                      f"{args.refill_min:g} min after the previous one lands; plan again before a later sortie "
                      "if it does not (the service moves each sortie at its upload)", stacklevel=2)
    files["uav_items"] = len(full.items)
    return files


def write_asv_file(plan: Plan, border_plan: BorderPlan, index: int, out: Path, start: GeoPoint,
                   asv: VehicleProfile, border: BorderParams, args: argparse.Namespace, drift: Drift,
                   moves: list[dict[str, Any]]) -> dict[str, Any]:
    """One ASV's loop (or arc) as QGC WPL 110, validated (spacing, items) before it is written."""
    from groundstation.io.wpl import write_wpl
    from groundstation.planning.missions import asv_mission, validate_mission

    name = asv_name(index, len(plan.asv))
    mission: Mission = asv_mission(border_plan, plan.spill.frame, start, border.sprinkler_servo,
                                   acceptance_radius_m=asv.acceptance_radius_m)
    mission = moved(mission, plan, drift, (args.outline_age_min + args.start_in_min) * 60.0, asv, name, moves)
    validate_mission(mission, min_spacing_m=asv.min_wp_spacing_m * 0.999)
    return {"asv_waypoints": str(write_wpl(mission, out / name)), "asv_items": len(mission.items)}


def moved(mission: Mission, plan: Plan, drift: Drift, elapsed: float, vehicle: VehicleProfile,
          name: str, moves: list[dict[str, Any]]) -> Mission:
    """The mission moved onto the slick as it will be when the vehicle starts, ``elapsed`` seconds after the
    outline was seen (as it is without a drift); what moved is appended to ``moves``."""
    from groundstation.planning.drift import compensate_mission

    if drift.is_zero:
        return mission
    shifted = compensate_mission(mission, plan.spill.frame, drift, elapsed, vehicle,
                                 min_spacing_m=vehicle.min_wp_spacing_m if vehicle.kind == "asv" else 0.0)
    moves.append({"file": name, "elapsed_s": elapsed, "shift_first_m": shifted.shift_m[0],
                  "shift_last_m": shifted.shift_m[-1], "last_eta_s": shifted.eta_s[-1]})
    return shifted.mission


def merge_files(per_vehicle: list[dict[str, Any]]) -> dict[str, Any]:
    """report.json's ``files``: one vehicle's keys as they were; with more, lists in vehicle order."""
    if len(per_vehicle) == 1:
        return dict(per_vehicle[0])
    merged: dict[str, Any] = {}
    for files in per_vehicle:
        for key, value in files.items():
            merged.setdefault(key, []).append(value)
    if "sorties" in merged:
        merged["sorties"] = [f for files in merged["sorties"] for f in files]
    return merged
