"""``groundstation plan SPILL --out DIR``: plan the UAV coverage and the ASV loop of a slick and write
the files an operator uploads and reads (see docs/plan.md).

Writes ``DIR/uav.plan`` (every sortie in one file, for inspection and QGroundControl: PX4 flies it only up to
its first RTL, where it lands and disarms), ``DIR/sorties/NN.plan`` (each sortie alone: what is flown),
``DIR/asv.waypoints`` (QGC WPL 110), ``DIR/plan.geojson`` and ``DIR/plan.kml`` (WGS84),
``DIR/report.json`` (parameters, the WGS84 launch points used, every metric per vehicle) and ``DIR/plan.png``.
The UAV is a PX4 autopilot: its sprayer is switched with DO_SET_ACTUATOR; DO_SET_SERVO is refused here,
as PX4 v1.16 refuses it (see :data:`~groundstation.planning.missions.PX4_SPRAYER_COMMANDS`).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import warnings
from pathlib import Path
from typing import TYPE_CHECKING, Any

from groundstation.commands.arguments import accept_negative_values, latlon, number_pair, output_folder, write_error
from groundstation.commands.plan_report import (DEFAULT_STANDOFF_M, build_report, geopoint, jsonable,
                                                launch_points, launch_warnings, moves_line, print_compare,
                                                where_lines)
from groundstation.errors import InputError

if TYPE_CHECKING:  # the heavy modules are imported where they are used: `groundstation --help` stays cheap
    from groundstation.geo import LocalFrame
    from groundstation.model import (BorderParams, BorderPlan, CoverageParams, GeoPoint, Mission, Plan, Spill,
                                     VehicleProfile)
    from groundstation.planning.drift import Drift

#: PX4 keeps at most this many mission items; bigger missions go up sortie by sortie.
PX4_MAX_ITEMS = 2000


# ----------------------------------------------------------------------------- arguments


class _DefaultsFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """Shows "(default: x)" only where there is a default worth stating."""

    def _get_help_string(self, action: argparse.Action) -> str:
        if action.default in (None, False) or isinstance(action.default, Path) or "%(default)" in (action.help or ""):
            return action.help or ""
        return super()._get_help_string(action) or ""


DESCRIPTION = ("Plan the UAV spray coverage and the ASV border loop of a slick and write DIR/uav.plan (every sortie "
               "in one file, for inspection and QGroundControl: PX4 flies it only up to the first RTL, where it "
               "lands and disarms), DIR/sorties/NN.plan (one per sortie: upload and fly these one by one), "
               "DIR/asv.waypoints (QGC WPL 110), DIR/plan.geojson + plan.kml (WGS84), DIR/report.json "
               "(parameters, the WGS84 launch points used, metrics per vehicle) and DIR/plan.png (not with "
               "--no-figure). Options marked 'profile' default to the --vehicles file (STORK I / ROAZ II).")


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``plan`` to the CLI."""
    p = accept_negative_values(subparsers.add_parser(
        "plan", help="plan UAV coverage + ASV border loop for a slick outline and write mission files",
        description=DESCRIPTION, formatter_class=_DefaultsFormatter))
    p.add_argument("spill", type=Path, metavar="SPILL",
                   help="slick outline: .geojson/.json, .kml, .kmz, .shp (with .prj), zipped shapefile, .gml")
    p.add_argument("--out", type=Path, required=True, metavar="DIR",
                   help="output folder (created; checked before planning)")
    _uav_arguments(p.add_argument_group("UAV coverage"))
    _asv_arguments(p.add_argument_group("ASV border following"))
    _drift_arguments(p.add_argument_group(
        "slick drift", "move the missions onto the slick as it will be when each vehicle gets there "
        "(docs/drift.md); plan.geojson and plan.png keep the slick and the plan as seen"))
    p.add_argument("--vehicles", type=Path, default=None, metavar="JSON",
                   help="vehicle/camera profile file; the options above override it (default: missions/vehicles.json)")
    p.add_argument("--no-figure", action="store_true",
                   help="do not draw DIR/plan.png (drawing it is about half the time on a big plan)")
    p.add_argument("--compare", action="store_true",
                   help="also run ASV methods I, II, III and offset and print the thesis' table 5.1")
    p.set_defaults(func=run)


def _uav_arguments(g: argparse._ArgumentGroup) -> None:
    g.add_argument("--uav-method", choices=("layers", "boustrophedon"), default="boustrophedon",
                   help="layers = the thesis' baseline; boustrophedon = exact cells, best sweep angle")
    g.add_argument("--spray-height-m", type=float, default=10.0, help="spray height H above the sea")
    g.add_argument("--nozzle-half-angle-deg", type=float, default=30.0,
                   help="nozzle dispersion angle theta; swath L = sqrt(2) H tan(theta) (eq. 4.1-4.2)")
    g.add_argument("--swath-width-m", type=float, default=None, help="swath L directly (overrides H and theta)")
    g.add_argument("--sprayer-command", choices=("actuator", "servo"), default="actuator",
                   help="actuator = MAV_CMD_DO_SET_ACTUATOR (187) param1 1/0, actuator set 1 (PX4: 'Peripheral via "
                        "Actuator Set 1'); servo = DO_SET_SERVO (183), refused: PX4 v1.16 refuses it")
    g.add_argument("--sprayer-channel", type=int, default=9, help="servo output for --sprayer-command servo "
                   "(not for PX4)")
    g.add_argument("--application-rate-kg-per-ha", "--application-rate-kg-ha", type=float, default=5.0,
                   help="powder per hectare of oil")
    g.add_argument("--coverage-target", type=float, default=1.0, metavar="FRACTION",
                   help="boustrophedon: let the legs stop short of the tips down to this covered fraction of the "
                        "oil, the sprayer kept on through the turns at the tips (e.g. 0.995; default 1: all of it)")
    g.add_argument("--payload-kg", type=float, default=None, help="powder per sortie (profile: 4.9, STORK I)")
    g.add_argument("--endurance-min", type=float, default=None, help="flight time per sortie (profile: 25)")
    g.add_argument("--uav-speed-mps", type=float, default=None, help="cruise speed (profile: 5)")
    g.add_argument("--uav-home", type=latlon, default=None, metavar="LAT,LON",
                   help=f"UAV launch/refill point (default: {DEFAULT_STANDOFF_M:.0f} m south of the slick's "
                        "southern edge, on its centroid's meridian)")
    g.add_argument("--launch", choices=("auto", "fixed", "vessel"), default="auto",
                   help="where each sortie launches: fixed = every sortie from --uav-home (a slick partly out of "
                        "reach is refused, saying what would reach it); vessel = from a support vessel that starts "
                        "at --uav-home and moves, between sorties, to the point --vessel-margin-m from the oil "
                        "nearest the next sortie's work (when that is 500 m closer); auto = fixed when it reaches "
                        "all of the slick, else vessel")
    g.add_argument("--vessel-margin-m", type=float, default=50.0,
                   help="--launch vessel: how far from the oil the vessel waits")
    g.add_argument("--vessel-speed-mps", type=float, default=4.0,
                   help="--launch vessel: the support vessel's speed (its moves overlap the refills)")
    g.add_argument("--takeoff-alt-m", type=float, default=None,
                   help="add a NAV_TAKEOFF to this height at the start of each sortie (PX4 climbs by itself)")


def _asv_arguments(g: argparse._ArgumentGroup) -> None:
    g.add_argument("--asv-method", choices=("I", "II", "III", "offset"), default="offset",
                   help="thesis potential-field methods I-III, or the exact offset loop")
    g.add_argument("--border-offset-m", type=float, default=10.0, help="offset kappa from the oil")
    g.add_argument("--asv-spacing-m", type=float, default=None, help="min waypoint spacing (profile: 30)")
    g.add_argument("--tangential-force", type=float, default=16.2, help="method II tangential force U_t")
    g.add_argument("--counter-clockwise", action="store_true", help="loop counter-clockwise (default clockwise)")
    g.add_argument("--sprinkler-servo", type=int, default=None, metavar="CHANNEL",
                   help="aim the sprinkler with DO_SET_SERVO on this channel at every waypoint")
    g.add_argument("--asv-speed-mps", type=float, default=None, help="ASV cruise speed (profile: 2)")
    g.add_argument("--asv-start", type=latlon, default=None, metavar="LAT,LON",
                   help="ASV start point (default: the UAV's default launch point, the support vessel)")
    g.add_argument("--no-asv", action="store_true", help="plan the UAV only")


def _drift_arguments(g: argparse._ArgumentGroup) -> None:
    g.add_argument("--drift-mps", type=number_pair, default=None, metavar="EAST,NORTH",
                   help="the slick's velocity, toward (instead of --current-mps / --wind-mps)")
    g.add_argument("--current-mps", type=number_pair, default=None, metavar="EAST,NORTH", help="surface current, toward")
    g.add_argument("--wind-mps", type=number_pair, default=None, metavar="EAST,NORTH",
                   help="wind at 10 m, toward; the slick takes 3 %% of it")
    g.add_argument("--outline-age-min", type=float, default=0.0,
                   help="how long before now the outline was seen (a satellite pass: hours)")
    g.add_argument("--start-in-min", type=float, default=0.0, help="when the first sortie and the ASV start, from now")
    g.add_argument("--refill-min", type=float, default=10.0,
                   help="time on deck between UAV sorties (each later sortie is moved for that start)")


def _drift(args: argparse.Namespace) -> Drift:
    from groundstation.planning.drift import Drift, forcing_drift

    if args.drift_mps is not None and (args.current_mps is not None or args.wind_mps is not None):
        raise InputError("give either --drift-mps or --current-mps / --wind-mps, not both")
    for name in ("outline_age_min", "start_in_min", "refill_min"):
        value = getattr(args, name)
        if not (math.isfinite(value) and value >= 0):
            raise InputError(f"--{name.replace('_', '-')} {value} must be >= 0 minutes")
    if args.drift_mps is not None:
        return Drift(*args.drift_mps, source="given")
    return forcing_drift(args.current_mps or (0.0, 0.0), args.wind_mps or (0.0, 0.0))


def _positive(name: str, value: float | None) -> None:
    if value is not None and not (math.isfinite(value) and value > 0):
        raise InputError(f"{name} must be a positive number, got {value}; give a value > 0")


def check_arguments(args: argparse.Namespace) -> None:
    """One clear line for every impossible parameter."""
    for name in ("spray_height_m", "nozzle_half_angle_deg", "swath_width_m", "application_rate_kg_per_ha",
                 "payload_kg", "endurance_min", "uav_speed_mps", "border_offset_m", "asv_spacing_m",
                 "asv_speed_mps", "takeoff_alt_m", "vessel_speed_mps"):
        _positive("--" + name.replace("_", "-"), getattr(args, name))
    if args.nozzle_half_angle_deg >= 90.0:
        raise InputError(f"--nozzle-half-angle-deg {args.nozzle_half_angle_deg} must be below 90 degrees")
    if not (math.isfinite(args.vessel_margin_m) and args.vessel_margin_m >= 0):
        raise InputError(f"--vessel-margin-m {args.vessel_margin_m} must be >= 0 metres")
    if args.tangential_force < 0:
        raise InputError(f"--tangential-force {args.tangential_force} must be >= 0")
    from groundstation.planning.missions import px4_sprayer_problem

    if (problem := px4_sprayer_problem(args.sprayer_command)) is not None:
        raise InputError(f"--sprayer-command {args.sprayer_command}: {problem} (--sprayer-command actuator, "
                         "the default)")
    if args.sprinkler_servo is not None and args.sprinkler_servo < 1:
        raise InputError(f"--sprinkler-servo {args.sprinkler_servo} is not a servo output; give a channel >= 1")
    _drift(args)


# ----------------------------------------------------------------------------- inputs -> plan


def _read_spill(path: Path) -> tuple[Spill, list[str]]:
    from groundstation.io.spill import read_spill

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        spill = read_spill(path)
    messages = [str(w.message) for w in caught]
    for message in messages:
        warnings.warn(message, stacklevel=2)
    return spill, messages


def default_launch_enu(spill: Spill, standoff_m: float = DEFAULT_STANDOFF_M) -> tuple[float, float]:
    """``standoff_m`` south of the slick's southern edge, on the centroid's meridian."""
    return float(spill.geometry.centroid.x), float(spill.geometry.bounds[1] - standoff_m)


def _to_enu(frame: LocalFrame, latlon: tuple[float, float] | None, default: tuple[float, float]) -> tuple[float, float]:
    if latlon is None:
        return default
    east, north = frame.to_enu(latlon[1], latlon[0])
    return float(east), float(north)


def _vehicles(args: argparse.Namespace) -> tuple[VehicleProfile, VehicleProfile]:
    from groundstation.io.profiles import DEFAULT_PROFILES_PATH, read_profiles

    profiles = read_profiles(args.vehicles or DEFAULT_PROFILES_PATH)
    uav, asv = profiles.uav, profiles.asv
    uav = dataclasses.replace(
        uav, payload_kg=args.payload_kg or uav.payload_kg, cruise_speed_mps=args.uav_speed_mps or uav.cruise_speed_mps,
        endurance_s=args.endurance_min * 60.0 if args.endurance_min else uav.endurance_s)
    asv = dataclasses.replace(asv, cruise_speed_mps=args.asv_speed_mps or asv.cruise_speed_mps,
                              min_wp_spacing_m=args.asv_spacing_m or asv.min_wp_spacing_m)
    for vehicle in (uav, asv):
        if vehicle.cruise_speed_mps > vehicle.max_speed_mps:
            raise InputError(f"{vehicle.vehicle_id} cruise speed {vehicle.cruise_speed_mps} m/s is above its maximum "
                             f"{vehicle.max_speed_mps} m/s; lower the speed")
    return uav, asv


def _params(args: argparse.Namespace, asv: VehicleProfile) -> tuple[CoverageParams, BorderParams]:
    from groundstation.model import BorderParams, CoverageParams
    from groundstation.planning.drift import drift_spacing_m

    coverage = CoverageParams(spray_height_m=args.spray_height_m, nozzle_half_angle_deg=args.nozzle_half_angle_deg,
                              swath_width_m=args.swath_width_m, method=args.uav_method,
                              application_rate_kg_per_ha=args.application_rate_kg_per_ha,
                              coverage_target=args.coverage_target, launch=args.launch,
                              vessel_margin_m=args.vessel_margin_m)
    # moved with the drift, the ASV's waypoints come closer: plan them far enough apart
    spacing = drift_spacing_m(asv.min_wp_spacing_m, _drift(args), asv)
    border = BorderParams(border_offset_m=args.border_offset_m, spacing_m=spacing,
                          method=args.asv_method, tangential_force=args.tangential_force,
                          clockwise=not args.counter_clockwise, sprinkler_servo=args.sprinkler_servo)
    if coverage.spray_height_m > 300.0:
        raise InputError(f"--spray-height-m {coverage.spray_height_m} is above the UAV's 300 m ceiling")
    return coverage, border


# ----------------------------------------------------------------------------- outputs


def _write_uav_files(plan: Plan, out: Path, home: GeoPoint, args: argparse.Namespace,
                     uav: VehicleProfile, drift: Drift, moves: list[dict[str, Any]]) -> dict[str, Any]:
    from groundstation.io.qgc import write_qgc_plan
    from groundstation.planning.missions import SprayerConfig, uav_mission, validate_mission

    coverage = plan.uav[0]
    sprayer = SprayerConfig(command=args.sprayer_command, servo_channel=args.sprayer_channel)
    speed = uav.cruise_speed_mps
    sorties: list[Mission] = []
    start_s = args.start_in_min * 60.0
    width = max(2, len(str(len(coverage.sorties))))
    for k in range(len(coverage.sorties)):
        one = uav_mission(coverage, plan.spill.frame, home, sprayer, sortie=k, takeoff_alt_m=args.takeoff_alt_m)
        one = _moved(one, plan, drift, args.outline_age_min * 60.0 + start_s, uav,
                     f"sorties/{k + 1:0{width}d}.plan", moves)
        validate_mission(one, max_items=PX4_MAX_ITEMS, max_alt_m=uav.max_altitude_m)
        sorties.append(one)
        start_s += coverage.sorties[k].duration_s + args.refill_min * 60.0
    full = dataclasses.replace(sorties[0], items=tuple(i for one in sorties for i in one.items))
    validate_mission(full, max_items=10**9, max_alt_m=uav.max_altitude_m)
    files = {"uav_plan": str(write_qgc_plan(full, out / "uav.plan", speed, speed)),
             "sorties": [str(write_qgc_plan(one, out / "sorties" / f"{k + 1:0{width}d}.plan", speed, speed))
                         for k, one in enumerate(sorties)]}
    if len(full.items) > PX4_MAX_ITEMS:
        warnings.warn(f"uav.plan has {len(full.items)} items, more than PX4 keeps ({PX4_MAX_ITEMS}); "
                      "upload the sortie files one by one", stacklevel=2)
    if len(sorties) > 1 and moves:
        warnings.warn(f"sorties 2-{len(sorties)} are moved for the drift as if each starts "
                      f"{args.refill_min:g} min after the previous one lands; plan again before a later sortie "
                      "if it does not (the service moves each sortie at its upload)", stacklevel=2)
    files["uav_items"] = len(full.items)
    return files


def _write_asv_file(plan: Plan, out: Path, start: GeoPoint, asv: VehicleProfile, border: BorderParams,
                    args: argparse.Namespace, drift: Drift, moves: list[dict[str, Any]]) -> dict[str, Any]:
    from groundstation.io.wpl import write_wpl
    from groundstation.planning.missions import asv_mission, validate_mission

    mission: Mission = asv_mission(plan.asv[0], plan.spill.frame, start, border.sprinkler_servo,
                                   acceptance_radius_m=asv.acceptance_radius_m)
    mission = _moved(mission, plan, drift, (args.outline_age_min + args.start_in_min) * 60.0, asv,
                     "asv.waypoints", moves)
    validate_mission(mission, min_spacing_m=asv.min_wp_spacing_m * 0.999)
    return {"asv_waypoints": str(write_wpl(mission, out / "asv.waypoints")), "asv_items": len(mission.items)}


def _moved(mission: Mission, plan: Plan, drift: Drift, elapsed: float, vehicle: VehicleProfile,
           name: str, moves: list[dict[str, Any]]) -> Mission:
    """The mission moved onto the slick as it will be when the vehicle starts, ``elapsed`` seconds after the
    outline was seen (as it is without a drift); what moved is appended to ``moves``."""
    from groundstation.planning.drift import compensate_mission

    if drift.is_zero:
        return mission
    moved = compensate_mission(mission, plan.spill.frame, drift, elapsed, vehicle,
                               min_spacing_m=vehicle.min_wp_spacing_m if vehicle.kind == "asv" else 0.0)
    moves.append({"file": name, "elapsed_s": elapsed, "shift_first_m": moved.shift_m[0],
                  "shift_last_m": moved.shift_m[-1], "last_eta_s": moved.eta_s[-1]})
    return moved.mission


def _loop_time_s(border: BorderPlan, asv: VehicleProfile) -> float:
    import numpy as np

    from groundstation.planning.metrics import mission_time_s

    xy = np.array([(w.east_m, w.north_m) for w in border.waypoints]).reshape(-1, 2)
    loop = np.vstack([xy, xy[:1]]) if len(xy) > 1 else xy
    return mission_time_s(loop, asv.cruise_speed_mps, asv.accel_mps2)


def _compare(spill: Spill, asv: VehicleProfile, border: BorderParams, start_enu: tuple[float, float]) -> list[dict]:
    from groundstation.planning.compare import compare_methods

    return list(compare_methods(spill, asv, border, start_enu))


# ----------------------------------------------------------------------------- command


def make_plan(spill: Spill, args: argparse.Namespace) -> tuple[Plan, VehicleProfile, VehicleProfile,
                                                               tuple[float, float], tuple[float, float]]:
    """Plan every vehicle from the parsed arguments."""
    from groundstation.planning.team import plan_operation

    uav, asv = _vehicles(args)
    coverage, border = _params(args, asv)
    uav_home, asv_start = launch_enu(spill, args)
    asvs = [] if args.no_asv else [asv]
    plan = plan_operation(spill, [uav], asvs, coverage, border, [uav_home], [asv_start] if asvs else [])
    return _with_asv_times(plan, asv), uav, asv, uav_home, asv_start


def launch_enu(spill: Spill, args: argparse.Namespace) -> tuple[tuple[float, float], tuple[float, float]]:
    """The UAV's launch point and the ASV's start in the slick's frame: given, or the default south of it."""
    launch = default_launch_enu(spill)
    return _to_enu(spill.frame, args.uav_home, launch), _to_enu(spill.frame, args.asv_start, launch)


def _with_asv_times(plan: Plan, asv: VehicleProfile) -> Plan:
    """Add the loop's estimated time (speed/acceleration model) to each ASV's metrics when the planner did not."""
    timed = tuple(b if "mission_time_s" in b.metrics or not b.waypoints else
                  dataclasses.replace(b, metrics={**b.metrics, "mission_time_s": _loop_time_s(b, asv)})
                  for b in plan.asv)
    return dataclasses.replace(plan, asv=timed)


def run(args: argparse.Namespace) -> int:
    """Read, check the output folder, say where the slick is, plan, write, summarise."""
    check_arguments(args)
    spill, messages = _read_spill(args.spill)
    out = output_folder(args.out)
    uav_home, asv_start = launch_enu(spill, args)
    points = launch_points(spill, {"uav_home": args.uav_home, "asv_start": args.asv_start},
                           {"uav_home": uav_home, "asv_start": asv_start})
    _say_where(spill, args, {k: v for k, v in points.items() if k == "uav_home" or not args.no_asv}, messages)
    plan, uav, asv, uav_home, asv_start = make_plan(spill, args)
    try:
        return _write_and_summarise(plan, args, out, uav, asv, uav_home, asv_start, points, messages)
    except OSError as exc:
        raise write_error(Path(exc.filename or out), exc) from exc


def _say_where(spill: Spill, args: argparse.Namespace, points: dict[str, dict[str, Any]], messages: list[str]) -> None:
    """The slick's centroid, area and the launch points, before planning; warnings for a launch point in the oil
    or a slick far from every launch point."""
    from groundstation.io.spill import area_km2

    for line in where_lines(spill, spill.name or args.spill.name, area_km2(spill) * 1e6, points):
        print(line, flush=True)
    for message in launch_warnings(spill, points):
        messages.append(message)
        warnings.warn(message, stacklevel=2)


def _write_and_summarise(plan: Plan, args: argparse.Namespace, out: Path, uav: VehicleProfile, asv: VehicleProfile,
                         uav_home: tuple[float, float], asv_start: tuple[float, float],
                         points: dict[str, dict[str, Any]], messages: list[str]) -> int:
    from groundstation.io.geojson import write_geojson
    from groundstation.io.kml import write_kml
    from groundstation.plots import asv_summary, plan_figure, uav_summary

    spill = plan.spill
    _, border = _params(args, asv)
    drift = _drift(args)
    moves: list[dict[str, Any]] = []
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        files = _write_uav_files(plan, out, geopoint(spill.frame, uav_home), args, uav, drift, moves)
        if plan.asv:
            files.update(_write_asv_file(plan, out, geopoint(spill.frame, asv_start), asv, border, args, drift,
                                         moves))
    for w in caught:
        messages.append(str(w.message))
        warnings.warn(str(w.message), stacklevel=1)
    files["geojson"] = str(write_geojson(plan, out / "plan.geojson"))
    files["kml"] = str(write_kml(plan, out / "plan.kml"))
    no_figure = getattr(args, "no_figure", False)
    if not no_figure:
        files["figure"] = str(plan_figure(plan, out / "plan.png"))
    compare = _compare(spill, asv, border, asv_start) if args.compare else None
    report = build_report(plan, args, uav, asv, files, messages, compare)
    report["launch_points"] = jsonable(points)
    report["drift"] = jsonable({**drift.to_dict(), "outline_age_s": args.outline_age_min * 60.0,
                                "start_in_s": args.start_in_min * 60.0, "refill_s": args.refill_min * 60.0,
                                "asv_spacing_m": border.spacing_m, "missions": moves})
    (out / "report.json").write_text(json.dumps(report, indent=2, allow_nan=False) + "\n")
    for line in [uav_summary(u) for u in plan.uav] + [asv_summary(a) for a in plan.asv]:
        print(line)
    print(f"wrote {out}/: uav.plan, sorties/ ({len(files['sorties'])} files), "
          f"{'asv.waypoints, ' if plan.asv else ''}plan.geojson, plan.kml, report.json"
          f"{'' if no_figure else ', plan.png'}")
    if moves:
        print(moves_line(moves, drift.speed_mps, drift.bearing_deg))
    if compare is not None:
        print_compare(compare)
    return 0
