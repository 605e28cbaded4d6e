"""WGS84 <-> local ENU metres, and geodesic measures.

Convention: ENU = east, north, up, metres, on an azimuthal-equidistant plane
tangent at the frame's origin (pyproj ``aeqd``). Over the few kilometres of a
spill the scale error is below 1e-5. Everything inside the planner and the
perception core is in this frame; WGS84 is converted once at each edge.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import shapely
from pyproj import Geod, Transformer
from shapely.geometry.base import BaseGeometry

from groundstation.errors import GeometryError

WGS84_GEOD = Geod(ellps="WGS84")

#: Leixoes harbour origin used by the thesis' field test and the scenarios.
LEIXOES_LAT = 41.1790
LEIXOES_LON = -8.7150


@dataclass(frozen=True)
class LocalFrame:
    """A local ENU frame at (lat0, lon0) in degrees."""

    lat0: float
    lon0: float
    _fwd: Any = field(init=False, repr=False, compare=False)
    _inv: Any = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not (np.isfinite(self.lat0) and np.isfinite(self.lon0)):
            raise GeometryError(f"frame origin is not finite: lat={self.lat0}, lon={self.lon0}")
        if not (-90.0 < self.lat0 < 90.0 and -180.0 <= self.lon0 <= 180.0):
            raise GeometryError(f"frame origin out of range: lat={self.lat0}, lon={self.lon0}")
        crs = f"+proj=aeqd +lat_0={self.lat0} +lon_0={self.lon0} +datum=WGS84 +units=m +no_defs"
        object.__setattr__(self, "_fwd", Transformer.from_crs("EPSG:4326", crs, always_xy=True))
        object.__setattr__(self, "_inv", Transformer.from_crs(crs, "EPSG:4326", always_xy=True))

    def to_enu(self, lon: Any, lat: Any) -> tuple[np.ndarray, np.ndarray]:
        """WGS84 degrees -> (east_m, north_m)."""
        e, n = self._fwd.transform(np.asarray(lon, float), np.asarray(lat, float))
        return np.asarray(e), np.asarray(n)

    def to_wgs84(self, east_m: Any, north_m: Any) -> tuple[np.ndarray, np.ndarray]:
        """(east_m, north_m) -> WGS84 (lon, lat) degrees."""
        lon, lat = self._inv.transform(np.asarray(east_m, float), np.asarray(north_m, float))
        return np.asarray(lon), np.asarray(lat)

    def geom_to_enu(self, geom: BaseGeometry) -> BaseGeometry:
        """A shapely geometry in lon/lat -> the same geometry in ENU metres."""
        return shapely.transform(geom, lambda xy: np.column_stack(self.to_enu(xy[:, 0], xy[:, 1])))

    def geom_to_wgs84(self, geom: BaseGeometry) -> BaseGeometry:
        """A shapely geometry in ENU metres -> the same geometry in lon/lat."""
        return shapely.transform(geom, lambda xy: np.column_stack(self.to_wgs84(xy[:, 0], xy[:, 1])))


def leixoes() -> LocalFrame:
    """The default frame at the Leixoes origin."""
    return LocalFrame(LEIXOES_LAT, LEIXOES_LON)


def frame_for(geom_wgs84: BaseGeometry) -> LocalFrame:
    """A frame centred on a lon/lat geometry's bounding box, on the slick also across the antimeridian.

    A slick split at 180 degrees (RFC 7946 section 3.1.9) has parts near -180 and near +180: its
    plain bounding box spans the globe and would centre the frame near longitude 0, half a world
    away. When the longitudes span more than 180 degrees they are taken in [0, 360) instead.

    >>> from shapely.geometry import box, MultiPolygon
    >>> round(frame_for(MultiPolygon([box(179.9, -17.1, 180, -17), box(-180, -17.1, -179.9, -17)])).lon0, 6)
    180.0
    """
    minx, miny, maxx, maxy = geom_wgs84.bounds
    return LocalFrame((miny + maxy) / 2.0, central_lon(shapely.get_coordinates(geom_wgs84)[:, 0]))


def crosses_antimeridian(lon: Any) -> bool:
    """Do these longitudes lie on both sides of 180 degrees (a span over 180 degrees, read the short way)?"""
    lon = np.asarray(lon, float)
    return bool(lon.size) and float(lon.max() - lon.min()) > 180.0


def central_lon(lon: Any) -> float:
    """The middle of the longitudes' extent, taken the short way round (in [-180, 180])."""
    lon = np.asarray(lon, float)
    if not crosses_antimeridian(lon):
        return float((lon.min() + lon.max()) / 2.0)
    shifted = np.where(lon < 0.0, lon + 360.0, lon)
    centre = float((shifted.min() + shifted.max()) / 2.0)
    return centre - 360.0 if centre > 180.0 else centre


def geodesic_area_m2(geom_wgs84: BaseGeometry) -> float:
    """Geodesic area (m2, WGS84 ellipsoid) of a lon/lat polygon or multipolygon, holes subtracted."""
    from shapely.geometry.polygon import orient

    polys = getattr(geom_wgs84, "geoms", [geom_wgs84])
    return float(sum(WGS84_GEOD.geometry_area_perimeter(orient(p, 1.0))[0] for p in polys))


def geodesic_distance_m(lon1: float, lat1: float, lon2: float, lat2: float) -> float:
    """Geodesic distance in metres between two lon/lat points."""
    _, _, dist = WGS84_GEOD.inv(lon1, lat1, lon2, lat2)
    return float(dist)
