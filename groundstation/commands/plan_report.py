"""What ``groundstation plan`` tells the operator: where the slick is, the launch points' sanity, report.json.

:func:`where_lines` and :func:`launch_warnings` run right after the slick is read, before planning, so a
slick read with latitude and longitude swapped (planned silently off East Africa otherwise) or a launch
point in the oil is seen at once. :func:`build_report` gathers report.json.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from groundstation.geo import LocalFrame
    from groundstation.model import BorderPlan, GeoPoint, Plan, Spill, VehicleProfile

#: Default launch point: the support vessel, this far south of the slick's southern edge.
DEFAULT_STANDOFF_M = 150.0
#: A launch point farther than this from the slick gets a warning (STORK I flies 25 min at 5 m/s: 7.5 km).
FAR_FROM_LAUNCH_M = 20_000.0


def geopoint(frame: LocalFrame, enu: tuple[float, float]) -> GeoPoint:
    """An ENU point of ``frame`` in WGS84 (altitude 0)."""
    from groundstation.model import GeoPoint

    lon, lat = frame.to_wgs84(enu[0], enu[1])
    return GeoPoint(float(lat), float(lon), 0.0)


def centroid_latlon(spill: Spill) -> tuple[float, float]:
    """The slick's centroid in degrees (lat, lon)."""
    where = geopoint(spill.frame, (float(spill.geometry.centroid.x), float(spill.geometry.centroid.y)))
    return where.lat_deg, where.lon_deg


def _what(name: str) -> str:
    """"UAV launch/refill" / "ASV start" for a launch point key, numbered for a team (uav2_home: "UAV 2 ...")."""
    number = name.split("_")[0][3:]
    kind = "UAV" if name.startswith("uav") else "ASV"
    return f"{kind}{' ' + number if number else ''} " + ("launch/refill" if kind == "UAV" else "start")


def where_lines(spill: Spill, label: str, area_m2: float, points: dict[str, dict[str, Any]]) -> list[str]:
    """The slick (centroid in degrees, area, polygons) and the launch points used, one line each."""
    lat, lon = centroid_latlon(spill)
    lines = [f"slick: {label}, centroid {lat:.5f},{lon:.5f} (lat,lon), {area_m2 / 1e4:.2f} ha "
             f"({area_m2 / 1e6:.3f} km2), {len(spill.polygons)} polygon(s)"]
    for name, point in points.items():
        what = _what(name)
        source = point["source"].replace(" (default)", ", the default")
        away = f"{point['distance_m'] / 1000:,.2f} km from the slick" if point["distance_m"] > 0 else "inside the slick"
        lines.append(f"{what} {point['lat_deg']:.5f},{point['lon_deg']:.5f} ({source}): {away}")
    return lines


def launch_warnings(spill: Spill, points: dict[str, dict[str, Any]]) -> list[str]:
    """A launch point inside the oil, or far from it (latitude and longitude swapped, in the file or the option?)."""
    from shapely.geometry import Point

    warnings: list[str] = []
    lat, lon = centroid_latlon(spill)
    for name, point in points.items():
        flag, what = ("--uav-home", _what(name).replace("/refill", " point")) if name.startswith("uav") else \
            ("--asv-start", _what(name))
        where = f"{point['lat_deg']:.5f},{point['lon_deg']:.5f}"
        if spill.geometry.covers(Point(point["east_m"], point["north_m"])):
            warnings.append(f"the {what} {where} is inside the slick: the vehicle would start in the oil; "
                            f"give {flag} LAT,LON outside it")
        elif point["distance_m"] > FAR_FROM_LAUNCH_M:
            warnings.append(f"the {what} {where} is {point['distance_m'] / 1000:,.0f} km from the slick (centroid "
                            f"{lat:.4f},{lon:.4f}): are latitude and longitude swapped, in the slick file (GeoJSON "
                            f"is [lon, lat]) or in {flag} (LAT,LON)? Otherwise launch nearer the slick")
    return warnings


def launch_points(spill: Spill, given: dict[str, tuple[float, float] | None],
                  used: dict[str, tuple[float, float]]) -> dict[str, dict[str, Any]]:
    """The WGS84 points the plan uses (given, or the default south of the slick) and their distance to the oil."""
    from shapely.geometry import Point

    default = f"{DEFAULT_STANDOFF_M:.0f} m south of the slick's southern edge (default)"
    points = {}
    for name, enu in used.items():
        where = geopoint(spill.frame, enu)
        distance = _distance_m(spill, where) if given[name] is not None else spill.geometry.distance(Point(enu))
        points[name] = {"lat_deg": where.lat_deg, "lon_deg": where.lon_deg, "east_m": enu[0], "north_m": enu[1],
                        "source": "given" if given[name] is not None else default, "distance_m": float(distance)}
    return points


def _distance_m(spill: Spill, where: GeoPoint) -> float:
    """Distance from a WGS84 point to the slick: in the local frame nearby, on the ellipsoid far away (the
    local frame is only metre-true within tens of kilometres)."""
    from shapely.geometry import Point

    from groundstation.geo import geodesic_distance_m

    east, north = spill.frame.to_enu(where.lon_deg, where.lat_deg)
    local = float(spill.geometry.distance(Point(float(east), float(north))))
    if local < FAR_FROM_LAUNCH_M:
        return local
    lat, lon = centroid_latlon(spill)
    return float(geodesic_distance_m(lon, lat, where.lon_deg, where.lat_deg))


def moves_line(moves: list[dict[str, Any]], speed_mps: float, bearing_deg: float) -> str:
    """The drift moves in one short line: the ASV loop, and the sorties as a range (not one entry per file)."""
    parts = []
    sorties = [m for m in moves if m["file"].startswith("sorties/")]
    if sorties:
        first = min(min(m["shift_first_m"], m["shift_last_m"]) for m in sorties)
        last = max(max(m["shift_first_m"], m["shift_last_m"]) for m in sorties)
        parts.append(f"{len(sorties)} sortie file(s) {first:.0f}-{last:.0f} m")
    parts += [f"{m['file']} {m['shift_first_m']:.0f}-{m['shift_last_m']:.0f} m" for m in moves
              if not m["file"].startswith("sorties/")]
    return (f"moved with the slick's drift ({speed_mps:.2f} m/s toward {bearing_deg:.0f} deg): " + ", ".join(parts)
            + "; per file in report.json (drift.missions); plan.geojson / plan.png show the slick and plan as seen")


# ----------------------------------------------------------------------------- report.json


def jsonable(value: Any) -> Any:
    """numpy scalars, paths and non-finite floats made JSON-safe, recursively."""
    import numpy as np

    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, (np.floating, float)):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, (np.bool_,)):
        return bool(value)
    if isinstance(value, Path):
        return str(value)
    return value


def build_report(plan: Plan, args: argparse.Namespace, uav: VehicleProfile, asv: VehicleProfile,
                 files: dict[str, Any], messages: list[str], compare: list[dict] | None) -> dict[str, Any]:
    """Everything report.json holds: inputs, parameters, per-vehicle metrics, files, warnings."""
    from groundstation.io.spill import area_km2

    spill = plan.spill
    report = {
        "spill": {"name": spill.name, "source": spill.source, "polygons": len(spill.polygons),
                  "area_m2_enu": spill.area_m2, "area_m2_geodesic": area_km2(spill) * 1e6,
                  "centroid": dict(zip(("lat_deg", "lon_deg"), centroid_latlon(spill))),
                  "frame": {"lat0_deg": spill.frame.lat0, "lon0_deg": spill.frame.lon0}},
        "parameters": {**{k: v for k, v in vars(args).items() if k != "func"}, **plan.params},
        "vehicles": {"uav": dataclasses.asdict(uav), "asv": dataclasses.asdict(asv)},
        "uav": [_uav_report(u) for u in plan.uav],
        "asv": [_asv_report(a) for a in plan.asv],
        "files": files,
        "warnings": messages,
    }
    if compare is not None:
        report["compare"] = compare
    return jsonable(report)


def _uav_report(coverage: Any) -> dict[str, Any]:
    sorties = [{"sortie": k + 1, "waypoints": len(s.waypoints), "product_kg": s.product_kg,
                "duration_s": s.duration_s, "length_m": s.length_m} for k, s in enumerate(coverage.sorties)]
    return {"vehicle_id": coverage.vehicle_id, "method": coverage.method, "swath_width_m": coverage.swath_width_m,
            "sweep_angle_deg": coverage.sweep_angle_deg, "waypoints": len(coverage.waypoints),
            "metrics": coverage.metrics, "sorties": sorties,
            "total_time_s": float(sum(s.duration_s for s in coverage.sorties))}


def _asv_report(border: BorderPlan) -> dict[str, Any]:
    return {"vehicle_id": border.vehicle_id, "method": border.method, "completed": border.completed,
            "stalled": border.stalled, "entered_oil": border.entered_oil, "note": border.note,
            "waypoints": len(border.waypoints), "path_length_m": border.path.length,
            "mission_time_s": border.metrics.get("mission_time_s"),
            "compute_time_s": border.compute_time_s, "metrics": border.metrics,
            "aim_deg": [w.aim_deg for w in border.waypoints]}


def vessel_lines(plan: Plan, args: argparse.Namespace) -> list[str]:
    """One warning per UAV whose sorties launch from a support vessel: how many stations, how far it moves."""
    lines = []
    for coverage in plan.uav:
        m = coverage.metrics
        if m.get("launch") != "vessel":
            continue
        why = ("part of the slick is out of its reach from its launch point, so " if args.launch == "auto" else "")
        moves_km = m["vessel_transit_m"] / 1000.0
        lines.append(
            f"{coverage.vehicle_id}: {why}its {m['sorties']} sorties launch from a support vessel at "
            f"{m['vessel_stations']} stations {args.vessel_margin_m:g} m from the oil"
            + (f" ({m['vessel_stations_in_oil']} in the oil, where no edge station reaches)"
               if m["vessel_stations_in_oil"] else "")
            + f", {moves_km:,.1f} km of moves (straight lines, {moves_km / args.vessel_speed_mps / 3.6:,.1f} h at "
            f"{args.vessel_speed_mps:g} m/s, during the refills); each sortie file takes off and lands at its "
            "station" + ("; --launch fixed refuses instead" if args.launch == "auto" else ""))
    return lines


def print_compare(rows: list[dict]) -> None:
    """The thesis' table 5.1 for this slick."""
    from groundstation.planning.compare import format_compare_table

    print("\nASV methods on this slick (the thesis' table 5.1):")
    print(format_compare_table(rows))
    print("distance m: from the ASV start to the loop and once round it (the thesis' measure); the ASV line above "
          "gives the loop alone")
