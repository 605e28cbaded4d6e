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
from itertools import zip_longest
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

#: Most vehicles of a kind one plan takes.
MAX_TEAM = 20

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
    p.add_argument("--operating-hours-per-day", type=float, default=10.0, metavar="HOURS",
                   help="the team's working day, for report.json's capacity (time to treat, hectares a day)")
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
    g.add_argument("--uavs", type=int, default=1, metavar="N",
                   help="UAVs sharing the slick in contiguous parts of balanced work (files uav1.plan .. uavN.plan "
                        "and sorties/uavK-NN.plan when N > 1)")
    g.add_argument("--uav-home", type=latlon, action="append", default=None, metavar="LAT,LON",
                   help=f"UAV launch/refill point, once per UAV (default: {DEFAULT_STANDOFF_M:.0f} m south of the "
                        "slick's southern edge, on its centroid's meridian; several UAVs spread along that side)")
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
    g.add_argument("--asvs", type=int, default=1, metavar="M",
                   help="ASVs sharing the border loop in arcs with hand-over points (files asv1.waypoints .. "
                        "asvM.waypoints when M > 1)")
    g.add_argument("--asv-start", type=latlon, action="append", default=None, metavar="LAT,LON",
                   help="ASV start point, once per ASV (default: the UAVs' default launch points, the support "
                        "vessel)")
    g.add_argument("--no-asv", action="store_true", help="plan the UAV only (--asvs 0)")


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
    g.add_argument("--drift-limit-km", type=float, default=1.0,
                   help="report.json's capacity says whether the team finishes before the slick moves this far")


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
                 "asv_speed_mps", "takeoff_alt_m", "vessel_speed_mps", "drift_limit_km"):
        _positive("--" + name.replace("_", "-"), getattr(args, name))
    if args.nozzle_half_angle_deg >= 90.0:
        raise InputError(f"--nozzle-half-angle-deg {args.nozzle_half_angle_deg} must be below 90 degrees")
    if not (math.isfinite(args.operating_hours_per_day) and 0 < args.operating_hours_per_day <= 24):
        raise InputError(f"--operating-hours-per-day {args.operating_hours_per_day} must be in (0, 24]")
    for flag, count, given in (("--uavs", args.uavs, args.uav_home), ("--asvs", args.asvs, args.asv_start)):
        if not 0 < count <= MAX_TEAM:
            raise InputError(f"{flag} {count} must be 1 to {MAX_TEAM}" + (" (--no-asv for none)" if flag == "--asvs"
                                                                           else ""))
        if given is not None and len(given) > count:
            raise InputError(f"{len(given)} {'--uav-home' if flag == '--uavs' else '--asv-start'} points for "
                             f"{flag} {count}; give at most one per vehicle")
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


def default_launches_enu(spill: Spill, count: int, standoff_m: float = DEFAULT_STANDOFF_M) -> list[tuple[float, float]]:
    """One launch point: :func:`default_launch_enu`; several: spread evenly along the slick's southern side."""
    if count <= 1:
        return [default_launch_enu(spill, standoff_m)][:count]
    minx, miny, maxx, _ = spill.geometry.bounds
    return [(float(minx + (k + 0.5) / count * (maxx - minx)), float(miny - standoff_m)) for k in range(count)]


def _to_enu(frame: LocalFrame, latlon: tuple[float, float] | None, default: tuple[float, float]) -> tuple[float, float]:
    if latlon is None:
        return default
    east, north = frame.to_enu(latlon[1], latlon[0])
    return float(east), float(north)


def _team(args: argparse.Namespace) -> tuple[list[VehicleProfile], list[VehicleProfile]]:
    """The UAVs (uav1..uavN) and ASVs (asv1..asvM) of the plan, each from the profile with the options applied."""
    uav, asv = _vehicles(args)
    uavs = [uav] if args.uavs == 1 else [dataclasses.replace(uav, vehicle_id=f"uav{k + 1}") for k in range(args.uavs)]
    asvs = [] if args.no_asv else ([asv] if args.asvs == 1 else
                                   [dataclasses.replace(asv, vehicle_id=f"asv{k + 1}") for k in range(args.asvs)])
    return uavs, asvs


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


def _compare(spill: Spill, asv: VehicleProfile, border: BorderParams, start_enu: tuple[float, float]) -> list[dict]:
    from groundstation.planning.compare import compare_methods

    return list(compare_methods(spill, asv, border, start_enu))


# ----------------------------------------------------------------------------- command


Launches = tuple[list[tuple[float, float]], list[tuple[float, float]]]


def make_plan(spill: Spill, args: argparse.Namespace, launches: Launches | None = None
              ) -> tuple[Plan, VehicleProfile, VehicleProfile]:
    """Plan every vehicle from the parsed arguments, from ``launches`` (:func:`launch_enu`'s UAV homes
    and ASV starts; worked out here when not given). :func:`run` shows the progress on stderr."""
    from groundstation.planning.team import plan_operation

    uavs, asvs = _team(args)
    uav, asv = _vehicles(args)
    coverage, border = _params(args, asv)
    homes, starts = launches or launch_enu(spill, args)
    plan = plan_operation(spill, uavs, asvs, coverage, border, homes, starts if asvs else [])
    return _with_asv_times(plan, asv), uav, asv


def launch_enu(spill: Spill, args: argparse.Namespace) -> Launches:
    """Each UAV's launch point and each ASV's start in the slick's frame: given, or the defaults south of it."""
    n_uav, n_asv = getattr(args, "uavs", 1), 0 if args.no_asv else getattr(args, "asvs", 1)
    homes = default_launches_enu(spill, n_uav)
    starts = default_launches_enu(spill, max(n_asv, 1))
    given_homes, given_starts = _given(args.uav_home), _given(args.asv_start)
    homes = [_to_enu(spill.frame, given_homes[k] if k < len(given_homes) else None, homes[k]) for k in range(n_uav)]
    starts = [_to_enu(spill.frame, given_starts[k] if k < len(given_starts) else None, starts[k])
              for k in range(max(n_asv, 1))]
    return homes, starts


def _given(points: Any) -> list[tuple[float, float]]:
    """``--uav-home`` / ``--asv-start`` as a list (repeated, once, or not given)."""
    if points is None:
        return []
    return list(points) if isinstance(points, list) else [points]


def _point_names(kind: str, count: int) -> list[str]:
    """report.json's launch point keys: ``uav_home`` / ``asv_start`` for one, ``uav2_home``... for more."""
    base, role = ("uav", "home") if kind == "uav" else ("asv", "start")
    return [f"{base}_{role}" if k == 0 else f"{base}{k + 1}_{role}" for k in range(count)]


def _with_asv_times(plan: Plan, asv: VehicleProfile) -> Plan:
    """Add the loop's estimated time (speed/acceleration model) to each ASV's metrics when the planner did not."""
    from groundstation.planning.capacity import timed_loop

    return dataclasses.replace(plan, asv=tuple(timed_loop(b, asv) for b in plan.asv))


def run(args: argparse.Namespace) -> int:
    """Read, check the output folder, say where the slick is, plan, write, summarise."""
    check_arguments(args)
    spill, messages = _read_spill(args.spill)
    out = output_folder(args.out)
    homes, starts = launch_enu(spill, args)
    uav_names, asv_names = _point_names("uav", len(homes)), _point_names("asv", len(starts))
    given = (dict(zip_longest(uav_names, _given(args.uav_home)[:len(homes)]))    # None: not given (a default)
             | dict(zip_longest(asv_names, _given(args.asv_start)[:len(starts)])))
    points = launch_points(spill, given, dict(zip(uav_names + asv_names, homes + starts)))
    _say_where(spill, args, {k: v for k, v in points.items() if k.startswith("uav") or not args.no_asv}, messages)
    from groundstation.commands.progress_sink import stderr_progress

    with stderr_progress():  # planning and writing: progress lines once the whole lasts a few seconds
        plan, uav, asv = make_plan(spill, args, (homes, starts))
        try:
            return _write_and_summarise(plan, args, out, uav, asv, homes, starts, points, messages)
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


def _write_files(plan: Plan, args: argparse.Namespace, out: Path, uav: VehicleProfile, asv: VehicleProfile,
                 homes: list[tuple[float, float]], starts: list[tuple[float, float]], border: BorderParams,
                 drift: Drift, moves: list[dict[str, Any]]) -> dict[str, Any]:
    """Every vehicle's mission files, validated; report.json's ``files`` for them."""
    from groundstation.commands.plan_files import merge_files, write_asv_file, write_uav_files

    frame = plan.spill.frame
    uav_files = [write_uav_files(plan, c, k, out, geopoint(frame, homes[k]), args, uav, drift, moves)
                 for k, c in enumerate(plan.uav)]
    asv_files = [write_asv_file(plan, b, k, out, geopoint(frame, starts[k]), asv, border, args, drift, moves)
                 for k, b in enumerate(plan.asv)]
    return {**merge_files(uav_files), **(merge_files(asv_files) if asv_files else {})}


def _capacity(plan: Plan, args: argparse.Namespace, uav: VehicleProfile, homes: list[tuple[float, float]],
              drift: Drift) -> Any:
    from groundstation.planning.capacity import asv_work, team_capacity, uav_work

    uavs = [uav_work(c, uav, args.refill_min * 60.0, args.vessel_speed_mps, homes[k])
            for k, c in enumerate(plan.uav)]
    return team_capacity(plan.spill.area_m2, uavs, [asv_work(b) for b in plan.asv], args.operating_hours_per_day,
                         drift.speed_mps, args.drift_limit_km * 1000.0)


def _write_and_summarise(plan: Plan, args: argparse.Namespace, out: Path, uav: VehicleProfile, asv: VehicleProfile,
                         homes: list[tuple[float, float]], starts: list[tuple[float, float]],
                         points: dict[str, dict[str, Any]], messages: list[str]) -> int:
    from groundstation.commands.plan_report import centroid_latlon, vessel_lines
    from groundstation.planning import progress
    from groundstation.io.geojson import write_geojson
    from groundstation.io.kml import write_kml
    from groundstation.planning.capacity import capacity_line
    from groundstation.summaries import asv_summary, uav_summary

    spill = plan.spill
    _, border = _params(args, asv)
    drift = _drift(args)
    moves: list[dict[str, Any]] = []
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        for line in vessel_lines(plan, args):
            warnings.warn(line, stacklevel=1)
        for vehicle_plan in [*plan.uav, *plan.asv]:
            for line in vehicle_plan.metrics.get("warnings", ()):
                warnings.warn(line, stacklevel=1)
        files = _write_files(plan, args, out, uav, asv, homes, starts, border, drift, moves)
    for w in caught:
        messages.append(str(w.message))
        warnings.warn(str(w.message), stacklevel=1)
    progress.report("writing plan.geojson")
    files["geojson"] = str(write_geojson(plan, out / "plan.geojson"))
    progress.report("writing plan.kml")
    files["kml"] = str(write_kml(plan, out / "plan.kml"))
    no_figure = getattr(args, "no_figure", False)
    if not no_figure:
        from groundstation.plots import plan_figure

        progress.report("drawing plan.png")
        files["figure"] = str(plan_figure(plan, out / "plan.png"))
    compare = _compare(spill, asv, border, starts[0]) if args.compare else None
    progress.report("writing report.json")
    capacity = _capacity(plan, args, uav, homes, drift)
    report = build_report(plan, args, uav, asv, files, messages, compare)
    report["launch_points"] = jsonable(points)
    report["capacity"] = jsonable(capacity.to_dict())
    report["drift"] = jsonable({**drift.to_dict(), "outline_age_s": args.outline_age_min * 60.0,
                                "start_in_s": args.start_in_min * 60.0, "refill_s": args.refill_min * 60.0,
                                "asv_spacing_m": border.spacing_m, "missions": moves})
    (out / "report.json").write_text(json.dumps(report, indent=2, allow_nan=False) + "\n")
    for line in [uav_summary(u) for u in plan.uav] + [asv_summary(a) for a in plan.asv]:
        print(line)
    print(capacity_line(capacity, centroid_latlon(spill)))
    print(f"wrote {out}/: {_written(plan, files)}, plan.geojson, plan.kml, report.json"
          f"{'' if no_figure else ', plan.png'}")
    if moves:
        print(moves_line(moves, drift.speed_mps, drift.bearing_deg))
    if compare is not None:
        print_compare(compare)
    return 0


def _written(plan: Plan, files: dict[str, Any]) -> str:
    """The mission files written, in short."""
    from groundstation.commands.plan_files import asv_name, uav_names

    uavs = ", ".join(uav_names(k, len(plan.uav))[0] for k in range(len(plan.uav)))
    asvs = ", ".join(asv_name(k, len(plan.asv)) for k in range(len(plan.asv)))
    return f"{uavs}, sorties/ ({len(files['sorties'])} files)" + (f", {asvs}" if asvs else "")
