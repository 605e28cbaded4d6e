"""Export a :class:`~groundstation.model.Plan` as a GeoJSON FeatureCollection in WGS84 (RFC 7946 lon/lat).

Every feature's ``properties["kind"]`` says what it is:

============== ============== ==========================================================
kind           geometry       properties
============== ============== ==========================================================
slick          MultiPolygon   name, area_m2
uav_path       LineString     vehicle_id, method, length_m (whole flight, all sorties)
spray_leg      LineString     vehicle_id, index, length_m
swath          MultiPolygon   vehicle_id, swath_width_m, area_m2 (the sprayed area)
uav_waypoint   Point          vehicle_id, sortie, index, alt_m, spray_on
asv_path       LineString     vehicle_id, method, completed, stalled, entered_oil
asv_waypoint   Point          vehicle_id, index, aim_deg, spray_on
launch         Point          vehicle_id, role ("uav_home" / "asv_start")
vessel_station Point          vehicle_id, sorties (1-based numbers launched there): a support vessel's station
============== ============== ==========================================================
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from shapely.geometry import Point, mapping
from shapely.geometry.base import BaseGeometry

from groundstation.geo import LocalFrame
from groundstation.model import BorderPlan, CoveragePlan, Plan, Waypoint
from groundstation.planning.missions import launch_points


def _feature(geom_enu: BaseGeometry, frame: LocalFrame, **properties: Any) -> dict[str, Any]:
    geometry = mapping(frame.geom_to_wgs84(geom_enu)) if not geom_enu.is_empty else None
    return {"type": "Feature", "geometry": _rounded(geometry), "properties": _clean(properties)}


def _rounded(geometry: Any) -> Any:
    """Coordinates rounded to 1e-8 degrees (1 mm), as lists."""
    if isinstance(geometry, dict):
        return {k: _rounded(v) for k, v in geometry.items()}
    if isinstance(geometry, (list, tuple)):
        return [_rounded(v) for v in geometry]
    if isinstance(geometry, float):
        return round(geometry, 8)
    return geometry


def _clean(properties: dict[str, Any]) -> dict[str, Any]:
    """JSON-safe properties: NaN / inf become null."""
    return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in properties.items()}


def _slick_features(plan: Plan) -> Iterator[dict[str, Any]]:
    yield _feature(plan.spill.geometry, plan.spill.frame, kind="slick", name=plan.spill.name,
                   area_m2=round(plan.spill.area_m2, 1))


def _uav_features(uav: CoveragePlan, frame: LocalFrame) -> Iterator[dict[str, Any]]:
    yield _feature(uav.path, frame, kind="uav_path", vehicle_id=uav.vehicle_id, method=uav.method,
                   length_m=round(uav.path.length, 1))
    for index, leg in enumerate(uav.spray_legs):
        yield _feature(leg, frame, kind="spray_leg", vehicle_id=uav.vehicle_id, index=index,
                       length_m=round(leg.length, 1))
    yield _feature(uav.swaths, frame, kind="swath", vehicle_id=uav.vehicle_id,
                   swath_width_m=uav.swath_width_m, area_m2=round(uav.swaths.area, 1))
    index = 0
    for sortie_index, sortie in enumerate(uav.sorties):
        for waypoint in sortie.waypoints:
            yield _waypoint_feature(waypoint, frame, "uav_waypoint", uav.vehicle_id, index, sortie=sortie_index)
            index += 1
    yield from _station_features(uav, frame)


def _station_features(uav: CoveragePlan, frame: LocalFrame) -> Iterator[dict[str, Any]]:
    """Where a support vessel launches sorties away from the UAV's launch point, once per station."""
    stations: dict[tuple[float, float], list[int]] = {}
    for k, sortie in enumerate(uav.sorties):
        if sortie.launch_enu is not None:
            stations.setdefault(sortie.launch_enu, []).append(k + 1)
    for (east, north), sorties in stations.items():
        yield _feature(Point(east, north), frame, kind="vessel_station", vehicle_id=uav.vehicle_id, sorties=sorties)


def _waypoint_feature(waypoint: Waypoint, frame: LocalFrame, kind: str, vehicle_id: str, index: int,
                      **extra: Any) -> dict[str, Any]:
    aim = None if waypoint.aim_deg is None else round(waypoint.aim_deg, 1)
    return _feature(Point(waypoint.east_m, waypoint.north_m), frame, kind=kind, vehicle_id=vehicle_id,
                    index=index, alt_m=waypoint.alt_m, spray_on=waypoint.spray_on, aim_deg=aim, **extra)


def _asv_features(asv: BorderPlan, frame: LocalFrame) -> Iterator[dict[str, Any]]:
    yield _feature(asv.path, frame, kind="asv_path", vehicle_id=asv.vehicle_id, method=asv.method,
                   completed=asv.completed, stalled=asv.stalled, entered_oil=asv.entered_oil,
                   length_m=round(asv.path.length, 1), note=asv.note)
    for index, waypoint in enumerate(asv.waypoints):
        yield _waypoint_feature(waypoint, frame, "asv_waypoint", asv.vehicle_id, index)


def _launch_features(plan: Plan) -> Iterator[dict[str, Any]]:
    for point in launch_points(plan):
        yield _feature(Point(point.east_m, point.north_m), plan.spill.frame, kind="launch",
                       vehicle_id=point.vehicle_id, role=point.role)


def plan_to_geojson(plan: Plan) -> dict[str, Any]:
    """The whole plan as one FeatureCollection (WGS84)."""
    frame = plan.spill.frame
    features = list(_slick_features(plan))
    for uav in plan.uav:
        features.extend(_uav_features(uav, frame))
    for asv in plan.asv:
        features.extend(_asv_features(asv, frame))
    features.extend(_launch_features(plan))
    return {"type": "FeatureCollection", "features": features}


def write_geojson(plan: Plan, path: str | Path) -> Path:
    """Write :func:`plan_to_geojson` to ``path``; returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(plan_to_geojson(plan), allow_nan=False) + "\n")
    return path
