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
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import shapely
from shapely.geometry import Point, mapping
from shapely.geometry.base import BaseGeometry

from groundstation.geo import LocalFrame
from groundstation.model import BorderPlan, CoveragePlan, Plan, Waypoint
from groundstation.planning.missions import launch_points


def _feature(geom_enu: BaseGeometry, frame: LocalFrame, **properties: Any) -> dict[str, Any]:
    return next(_features([geom_enu], frame, [properties]))


def _features(geoms_enu: Sequence[BaseGeometry], frame: LocalFrame,
              properties: Iterable[dict[str, Any]]) -> Iterator[dict[str, Any]]:
    """:func:`_feature` of many geometries with one coordinate transformation for all of them (a plan of
    thousands of sorties has tens of thousands of legs and waypoints)."""
    if not len(geoms_enu):
        return
    wgs = shapely.transform(np.asarray(geoms_enu, dtype=object),
                            lambda xy: np.column_stack(frame.to_wgs84(xy[:, 0], xy[:, 1])))
    for geom, props in zip(wgs, properties):
        geometry = mapping(geom) if not geom.is_empty else None
        yield {"type": "Feature", "geometry": _rounded(geometry), "properties": _clean(props)}


def _points(east_north: np.ndarray, frame: LocalFrame, properties: Iterable[dict[str, Any]]
            ) -> Iterator[dict[str, Any]]:
    """Point features of (n, 2) ENU coordinates, transformed together, rounded as :func:`_rounded` does."""
    if not len(east_north):
        return
    lon, lat = frame.to_wgs84(east_north[:, 0], east_north[:, 1])
    for x, y, props in zip(np.round(lon, 8).tolist(), np.round(lat, 8).tolist(), properties):
        yield {"type": "Feature", "geometry": {"type": "Point", "coordinates": [x, y]}, "properties": _clean(props)}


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
    legs = list(uav.spray_legs)
    lengths = shapely.length(np.asarray(legs, dtype=object)).tolist() if legs else []
    yield from _features(legs, frame, (dict(kind="spray_leg", vehicle_id=uav.vehicle_id, index=index,
                                            length_m=round(length, 1)) for index, length in enumerate(lengths)))
    yield _feature(uav.swaths, frame, kind="swath", vehicle_id=uav.vehicle_id,
                   swath_width_m=uav.swath_width_m, area_m2=round(uav.swaths.area, 1))
    numbered = [(k, w) for k, sortie in enumerate(uav.sorties) for w in sortie.waypoints]
    yield from _waypoint_features([w for _, w in numbered], frame, "uav_waypoint", uav.vehicle_id,
                                  [{"sortie": k} for k, _ in numbered])
    yield from _station_features(uav, frame)


def _station_features(uav: CoveragePlan, frame: LocalFrame) -> Iterator[dict[str, Any]]:
    """Where a support vessel launches sorties away from the UAV's launch point, once per station."""
    stations: dict[tuple[float, float], list[int]] = {}
    for k, sortie in enumerate(uav.sorties):
        if sortie.launch_enu is not None:
            stations.setdefault(sortie.launch_enu, []).append(k + 1)
    for (east, north), sorties in stations.items():
        yield _feature(Point(east, north), frame, kind="vessel_station", vehicle_id=uav.vehicle_id, sorties=sorties)


def _waypoint_features(waypoints: Sequence[Waypoint], frame: LocalFrame, kind: str, vehicle_id: str,
                       extra: Sequence[dict[str, Any]] | None = None) -> Iterator[dict[str, Any]]:
    """One Point feature per waypoint, numbered from 0, with its altitude, sprayer and aim."""
    xy = np.array([(w.east_m, w.north_m) for w in waypoints], float).reshape(-1, 2)
    props = ({"kind": kind, "vehicle_id": vehicle_id, "index": index, "alt_m": w.alt_m, "spray_on": w.spray_on,
              "aim_deg": None if w.aim_deg is None else round(w.aim_deg, 1), **(extra[index] if extra else {})}
             for index, w in enumerate(waypoints))
    yield from _points(xy, frame, props)


def _asv_features(asv: BorderPlan, frame: LocalFrame) -> Iterator[dict[str, Any]]:
    yield _feature(asv.path, frame, kind="asv_path", vehicle_id=asv.vehicle_id, method=asv.method,
                   completed=asv.completed, stalled=asv.stalled, entered_oil=asv.entered_oil,
                   length_m=round(asv.path.length, 1), note=asv.note)
    yield from _waypoint_features(list(asv.waypoints), frame, "asv_waypoint", asv.vehicle_id)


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
