"""Measure written plans from their files alone (the .plan JSON, the WPL text), not from the planner's metrics.

Coordinates go through pyproj into an azimuthal equidistant frame at the slick's centroid, the slick through
its WGS84 outline: nothing here uses the planner's own frame or geometry.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import shapely
from pyproj import Transformer
from shapely.geometry import LineString
from shapely.geometry.base import BaseGeometry

NAV_WAYPOINT, NAV_TAKEOFF, NAV_RTL, DO_SET_ACTUATOR = 16, 22, 20, 187


class Metric:
    """WGS84 <-> metres around one point (azimuthal equidistant: true distances from it, near-true nearby)."""

    def __init__(self, lat: float, lon: float) -> None:
        self.to_m = Transformer.from_crs("EPSG:4326", f"+proj=aeqd +lat_0={lat} +lon_0={lon} +datum=WGS84",
                                         always_xy=True)

    def xy(self, lon: np.ndarray, lat: np.ndarray) -> np.ndarray:
        return np.column_stack(self.to_m.transform(np.asarray(lon, float), np.asarray(lat, float)))

    def geom(self, wgs84: BaseGeometry) -> BaseGeometry:
        return shapely.transform(wgs84, lambda c: self.xy(c[:, 0], c[:, 1]))


def slick_wgs84(report: dict, out: Path) -> BaseGeometry:
    """The slick as written to plan.geojson (the outline as read, in WGS84)."""
    features = json.loads((out / "plan.geojson").read_text())["features"]
    return shapely.union_all([shapely.geometry.shape(f["geometry"]) for f in features
                              if f["properties"].get("kind") == "slick"])


def sprayed_legs(plan_file: Path, metric: Metric) -> list[LineString]:
    """Every leg flown with the sprayer on: a NAV_WAYPOINT to the next, while the last DO_SET_ACTUATOR said 1."""
    items = json.loads(plan_file.read_text())["mission"]["items"]
    legs, on, last = [], False, None
    for item in items:
        command, params = item["command"], item["params"]
        if command == DO_SET_ACTUATOR:
            on = params[0] >= 0.5
        elif command == NAV_WAYPOINT:
            here = metric.xy([params[5]], [params[4]])[0]
            if on and last is not None:
                legs.append(LineString([last, here]))
            last = here
        elif command in (NAV_RTL, NAV_TAKEOFF):
            last, on = None, False if command == NAV_RTL else on
    return legs


def swath_union(legs: list[LineString], swath_m: float) -> BaseGeometry:
    """Flat-ended strips of the swath along the legs."""
    return shapely.union_all([shapely.buffer(leg, swath_m / 2, cap_style="flat") for leg in legs])


def wpl_points(path: Path, metric: Metric) -> np.ndarray:
    """The NAV_WAYPOINT rows of a QGC WPL 110 file (the home row 0 left out), in metres."""
    rows = [line.split("\t") for line in path.read_text().splitlines()[1:]]
    nav = [(float(r[9]), float(r[8])) for r in rows if int(r[0]) > 0 and int(r[3]) == NAV_WAYPOINT]
    return metric.xy(*np.array(nav).T)
