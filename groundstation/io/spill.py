"""Read a slick outline from a file into a :class:`~groundstation.model.Spill` in local ENU metres.

Supported formats (chosen by extension, or by content for uploads):

=================  ==========================================================  ==================
format             what is read                                                library
=================  ==========================================================  ==================
GeoJSON            Polygon, MultiPolygon, Feature, FeatureCollection (WGS84)   json + shapely
KML / KMZ          every ``Polygon`` of every Placemark (holes kept)           lxml (zipfile)
ESRI shapefile     polygon records, reprojected from the ``.prj`` CRS          pyshp + pyproj
zipped shapefile   a ``.zip`` holding ``.shp/.shx/.dbf(/.prj)``                pyshp + pyproj
GML                ``gml:Polygon``, ``gml:Surface`` patches, honouring srsName  lxml + pyproj
=================  ==========================================================  ==================

Every reader returns WGS84 lon/lat polygons; :func:`spill_from_wgs84` then validates them
(``spill_checks``: finite, in range, non-empty, sane size, vertex budget, not across 180 unsplit),
repairs self-intersections with a warning, and converts them once into the local frame.
"""

from __future__ import annotations

import io
import json
import struct
import warnings
import zipfile
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import shapefile  # pyshp
import shapely
from lxml import etree
from pyproj import CRS, Transformer
from pyproj.exceptions import CRSError
from shapely.geometry import MultiPolygon, Polygon, shape

from groundstation.errors import GeometryError, SpillFormatError
from groundstation.geo import LocalFrame, crosses_antimeridian, frame_for, geodesic_area_m2
from groundstation.io.jsonfile import MAX_JSON_DEPTH, check_json_depth
from groundstation.io.spill_checks import (  # noqa: F401  (the limits are re-exported)
    MAX_AREA_M2, MAX_VERTICES, MIN_AREA_M2, _as_multipolygon, _check_coordinates, _check_ring, _check_vertex_budget,
    _join_at_antimeridian, validate_wgs84,
)
from groundstation.model import Spill

#: Largest archive member (KML in a KMZ, shapefile part in a zip) read, inflated: a small zip can
#: inflate to gigabytes, so members are read up to this and refused beyond.
MAX_MEMBER_BYTES = 64 * 1024 * 1024

FORMATS = ("geojson", "kml", "kmz", "shp", "zip", "gml")
_EXTENSIONS = {
    ".geojson": "geojson", ".json": "geojson", ".kml": "kml", ".kmz": "kmz",
    ".shp": "shp", ".zip": "zip", ".gml": "gml", ".xml": "gml",
}


# ----------------------------------------------------------------------------- public API


def read_spill(path: str | Path, frame: LocalFrame | None = None) -> Spill:
    """Read a slick file; ``frame`` defaults to a frame centred on the slick.

    Raises :class:`SpillFormatError` (missing / unknown / unreadable file) or
    :class:`GeometryError` (empty, NaN, out-of-range or absurdly sized outline).
    """
    path = Path(path)
    if not path.exists():
        raise SpillFormatError(f"spill file not found: {path}; check the path")
    if path.is_dir():
        raise SpillFormatError(f"{path} is a folder; give the slick file itself (.geojson, .kml, .kmz, .shp, .zip, .gml)")
    fmt = format_of(path.name)
    if fmt == "shp":
        polygons, name = _read_shapefile_path(path), path.stem
    else:
        polygons, name = _polygons_from_bytes(path.read_bytes(), path.name, fmt)
    return spill_from_wgs84(polygons, frame, name=name, source=str(path))


def read_spill_bytes(data: bytes, filename: str, frame: LocalFrame | None = None) -> Spill:
    """Read an uploaded slick file (GeoJSON, KML, KMZ, GML or zipped shapefile) from memory."""
    if not data:
        raise SpillFormatError(f"uploaded file {filename!r} is empty; upload the slick outline file")
    fmt = _sniff_format(data, filename)
    if fmt == "shp":
        raise SpillFormatError(
            f"{filename}: a bare .shp cannot be read without its .shx/.dbf/.prj; upload them zipped together")
    polygons, name = _polygons_from_bytes(data, filename, fmt)
    return spill_from_wgs84(polygons, frame, name=name, source=filename)


def format_of(filename: str) -> str:
    """The format key of a file name, from its extension; :class:`SpillFormatError` when unknown."""
    suffix = Path(filename).suffix.lower()
    if suffix not in _EXTENSIONS:
        known = ", ".join(sorted(_EXTENSIONS))
        raise SpillFormatError(f"unknown slick format {suffix or '(no extension)'!r} for {filename}; use one of {known}")
    return _EXTENSIONS[suffix]


def spill_from_wgs84(polygons: Iterable[Polygon], frame: LocalFrame | None = None,
                     name: str = "", source: str = "") -> Spill:
    """Validate lon/lat polygons, repair them if needed, and convert them to a :class:`Spill` in ENU."""
    geom_wgs84 = validate_wgs84(list(polygons), source or name or "slick")
    frame = frame or frame_for(geom_wgs84)
    geom_enu = _as_multipolygon(frame.geom_to_enu(geom_wgs84))
    if crosses_antimeridian(shapely.get_coordinates(geom_wgs84)[:, 0]):
        geom_enu = _join_at_antimeridian(geom_enu)
    return Spill(geometry=geom_enu, frame=frame, name=name, source=source)


# ----------------------------------------------------------------------------- dispatch


def _sniff_format(data: bytes, filename: str) -> str:
    if data[:2] == b"PK":
        return "zip" if not filename.lower().endswith(".kmz") else "kmz"
    return format_of(filename)


def _polygons_from_bytes(data: bytes, filename: str, fmt: str) -> tuple[list[Polygon], str]:
    stem = Path(filename).stem
    if fmt == "geojson":
        return _read_geojson(data, filename)
    if fmt == "kml":
        return _read_kml(data, filename), stem
    if fmt in ("kmz", "zip"):
        return _read_zip(data, filename), stem
    if fmt == "gml":
        return _read_gml(data, filename), stem
    raise SpillFormatError(f"unknown slick format {fmt!r} for {filename}; use one of {', '.join(FORMATS)}")


def _read_zip(data: bytes, filename: str) -> list[Polygon]:
    """KMZ (zip with a .kml) or zipped shapefile. A ``.kmz`` that is really plain KML is read as KML."""
    if not zipfile.is_zipfile(io.BytesIO(data)):
        if filename.lower().endswith(".kmz") and _looks_like_xml(data):
            return _read_kml(data, filename)
        raise SpillFormatError(f"{filename} is not a valid zip archive; re-export the KMZ / zipped shapefile")
    with zipfile.ZipFile(io.BytesIO(data)) as archive:
        names = [n for n in archive.namelist() if not n.startswith("__MACOSX")]
        kml = [n for n in names if n.lower().endswith(".kml")]
        shp = [n for n in names if n.lower().endswith(".shp")]
        if kml:
            return _read_kml(_member(archive, kml[0], filename), f"{filename}:{kml[0]}")
        if shp:
            return _read_zipped_shapefile(archive, shp[0], names, filename)
    raise SpillFormatError(f"{filename} holds neither a .kml nor a .shp; zip the slick's shapefile parts or KML")


def _member(archive: zipfile.ZipFile, name: str, filename: str) -> bytes:
    """One archive member, inflated to at most :data:`MAX_MEMBER_BYTES` (its stated size is not trusted)."""
    limit = MAX_MEMBER_BYTES
    refusal = (f"{filename}: {name} inflates to more than {limit // (1024 * 1024)} MiB; a slick outline is far "
               "smaller: check the file, or simplify the outline and export it again")
    if archive.getinfo(name).file_size > limit:
        raise SpillFormatError(refusal)
    try:
        with archive.open(name) as member:
            data = member.read(limit + 1)
    except (zipfile.BadZipFile, OSError, EOFError, NotImplementedError, RuntimeError) as exc:
        raise SpillFormatError(f"{filename}: cannot read {name} from the archive ({exc}); re-export it") from exc
    if len(data) > limit:
        raise SpillFormatError(refusal)
    return data


def _looks_like_xml(data: bytes) -> bool:
    return data.lstrip()[:5] in (b"<?xml", b"<kml ") or data.lstrip()[:4] == b"<kml"


# ----------------------------------------------------------------------------- GeoJSON


def _read_geojson(data: bytes, filename: str) -> tuple[list[Polygon], str]:
    # every position opens a bracket: counting them refuses a huge outline before it is parsed (the
    # rings' and parts' own brackets are the 10 % slack; the exact count is checked after parsing)
    if data.count(b"[") > MAX_VERTICES * 1.1:
        _check_vertex_budget(data.count(b"["), filename)
    check_json_depth(data, filename, MAX_JSON_DEPTH, SpillFormatError)
    try:
        obj = json.loads(data)
    except (UnicodeDecodeError, ValueError, RecursionError) as exc:
        raise SpillFormatError(f"{filename} is not valid JSON ({exc}); export the slick as GeoJSON") from exc
    if not isinstance(obj, dict) or "type" not in obj:
        raise SpillFormatError(f"{filename} is JSON but not GeoJSON (no 'type'); export the slick as GeoJSON")
    name = ""
    polygons: list[Polygon] = []
    for geometry, properties in _geojson_geometries(obj, filename):
        name = name or str(properties.get("name", "") or "")
        polygons.extend(_geojson_polygons(geometry, filename))
    return _geojson_crs_to_lonlat(polygons, obj, filename), name or Path(filename).stem


def _geojson_crs_to_lonlat(polygons: list[Polygon], obj: dict[str, Any], filename: str) -> list[Polygon]:
    """Honour a legacy (GeoJSON 2008) ``"crs"`` member such as ``EPSG:3857``; RFC 7946 files have none (WGS84)."""
    crs = obj.get("crs")
    properties = crs.get("properties") if isinstance(crs, dict) else None
    crs_name = properties.get("name") if isinstance(properties, dict) else None
    if not crs_name or "CRS84" in str(crs_name).upper():
        return polygons
    crs = _crs(_normalise_srs(str(crs_name)), filename)
    if crs.equals(CRS.from_epsg(4326), ignore_axis_order=True):
        return polygons
    transformer = Transformer.from_crs(crs, "EPSG:4326", always_xy=True)
    warnings.warn(f"{filename}: legacy GeoJSON 'crs' {crs_name}; reprojected to WGS84 lon/lat", stacklevel=4)
    return [shapely.transform(p, lambda xy: np.column_stack(transformer.transform(xy[:, 0], xy[:, 1])))
            for p in polygons]


def _geojson_geometries(obj: dict[str, Any], filename: str) -> Iterator[tuple[dict[str, Any], dict[str, Any]]]:
    if not isinstance(obj, dict):
        raise SpillFormatError(f"{filename}: a GeoJSON member is {type(obj).__name__}, not an object with a 'type'; "
                               "export the slick as GeoJSON")
    kind = obj.get("type")
    if kind == "FeatureCollection":
        for feature in _members(obj, "features", filename):
            yield from _geojson_geometries(feature, filename)
    elif kind == "Feature":
        if obj.get("geometry"):
            properties = obj.get("properties")
            yield _as_object(obj["geometry"], "a Feature's geometry", filename), \
                properties if isinstance(properties, dict) else {}
    elif kind == "GeometryCollection":
        for geometry in _members(obj, "geometries", filename):
            yield _as_object(geometry, "a GeometryCollection member", filename), {}
    else:
        yield obj, {}


def _members(obj: dict[str, Any], key: str, filename: str) -> list[Any]:
    value = obj.get(key) or []
    if not isinstance(value, list):
        raise SpillFormatError(f"{filename}: {obj.get('type')} '{key}' must be an array, not {type(value).__name__}")
    return value


def _as_object(value: Any, what: str, filename: str) -> dict[str, Any]:
    if not isinstance(value, dict):
        raise SpillFormatError(f"{filename}: {what} must be a GeoJSON object, not {type(value).__name__}")
    return value


def _geojson_polygons(geometry: dict[str, Any], filename: str) -> list[Polygon]:
    kind = geometry.get("type")
    if kind in ("Polygon", "MultiPolygon") and not isinstance(geometry.get("coordinates"), list):
        raise GeometryError(f"{filename}: a {kind} without a 'coordinates' array; give "
                            "[[[lon, lat], ...]] rings (RFC 7946 section 3.1.6)")
    if kind not in ("Polygon", "MultiPolygon"):
        if kind in ("Point", "MultiPoint", "LineString", "MultiLineString"):
            return []
        raise SpillFormatError(f"{filename}: unsupported GeoJSON geometry type {kind!r}; give Polygon or MultiPolygon")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # NaN vertices: refused just after, in one line
            geom = shape(geometry)
    except (ValueError, TypeError, IndexError, AttributeError, KeyError, RecursionError,
            shapely.errors.GEOSException) as exc:
        raise GeometryError(f"{filename}: malformed {kind} coordinates ({exc}); each ring needs >= 4 [lon, lat] positions") from exc
    return list(getattr(geom, "geoms", [geom]))


# ----------------------------------------------------------------------------- KML


def _parse_xml(data: bytes, filename: str) -> etree._Element:
    try:
        parser = etree.XMLParser(resolve_entities=False, no_network=True, huge_tree=True)
        return etree.fromstring(data, parser)
    except etree.XMLSyntaxError as exc:
        raise SpillFormatError(f"{filename} is not well-formed XML ({exc}); re-export the file") from exc


def _local(tag: Any) -> str:
    return etree.QName(tag).localname if isinstance(tag, str) else ""


def _children(element: etree._Element, name: str) -> list[etree._Element]:
    return [c for c in element.iter() if _local(c.tag) == name]


def _read_kml(data: bytes, filename: str) -> list[Polygon]:
    root = _parse_xml(data, filename)
    if _local(root.tag) != "kml" and not _children(root, "Placemark"):
        raise SpillFormatError(f"{filename} is XML but not KML (root <{_local(root.tag)}>); export the slick as KML")
    return [_kml_polygon(p, filename) for p in _children(root, "Polygon")]


def _kml_polygon(element: etree._Element, filename: str) -> Polygon:
    outer = [_kml_ring(b, filename) for b in _children(element, "outerBoundaryIs")]
    inner = [_kml_ring(b, filename) for b in _children(element, "innerBoundaryIs")]
    if not outer:
        raise GeometryError(f"{filename}: a KML Polygon has no outerBoundaryIs; fix the KML")
    return _polygon(outer[0], inner, filename)


def _kml_ring(boundary: etree._Element, filename: str) -> np.ndarray:
    text = " ".join(c.text or "" for c in _children(boundary, "coordinates"))
    try:
        tuples = [[float(v) for v in t.split(",")[:2]] for t in text.split()]
    except ValueError as exc:
        raise GeometryError(f"{filename}: unreadable KML coordinates ({exc}); use 'lon,lat[,alt]' tuples") from exc
    return np.asarray(tuples, float).reshape(-1, 2)


def _polygon(shell: np.ndarray, holes: list[np.ndarray], label: str) -> Polygon:
    for ring in (shell, *holes):
        _check_coordinates(ring, label)
        _check_ring(ring, label)
    return Polygon(shell, holes)


# ----------------------------------------------------------------------------- shapefile


#: Every ESRI shapefile starts with this file code (big-endian int 9994) and a 100-byte header.
SHP_FILE_CODE = b"\x00\x00\x27\x0a"
SHP_HEADER_BYTES = 100


def check_shp_header(head: bytes, label: str) -> None:
    """Refuse, in one line, a ``.shp`` that is not a shapefile (a text file renamed, a truncated download)."""
    if len(head) < SHP_HEADER_BYTES or not head.startswith(SHP_FILE_CODE):
        raise SpillFormatError(f"{label} is not an ESRI shapefile (it lacks the 100-byte header with file code 9994: "
                               f"{len(head)} bytes, starting {head[:8]!r}); export the slick again as a shapefile, "
                               "or as GeoJSON / KML")


def _read_shapefile_path(path: Path) -> list[Polygon]:
    prj = path.with_suffix(".prj")
    with path.open("rb") as f:
        check_shp_header(f.read(SHP_HEADER_BYTES), str(path))
    try:
        with shapefile.Reader(str(path)) as reader:
            return _shapefile_polygons(reader, prj.read_text(errors="replace") if prj.exists() else None, path.name)
    except struct.error as exc:
        raise SpillFormatError(f"{path}: truncated or corrupt shapefile ({exc}); export the slick again") from exc
    except shapefile.ShapefileException as exc:
        raise SpillFormatError(f"{path}: unreadable shapefile ({exc}); keep its .shx and .dbf beside the .shp") from exc


def _read_zipped_shapefile(archive: zipfile.ZipFile, shp_name: str, names: list[str], filename: str) -> list[Polygon]:
    stem = shp_name[: -len(".shp")]

    def part(ext: str) -> io.BytesIO | None:
        match = [n for n in names if n.lower() == (stem + ext).lower()]
        return io.BytesIO(_member(archive, match[0], filename)) if match else None

    prj = part(".prj")
    try:
        shp = part(".shp")
        check_shp_header(shp.getvalue()[:SHP_HEADER_BYTES] if shp else b"", f"{filename}: {shp_name}")
        with shapefile.Reader(shp=shp, shx=part(".shx"), dbf=part(".dbf")) as reader:
            return _shapefile_polygons(reader, prj.read().decode(errors="replace") if prj else None, filename)
    except struct.error as exc:
        raise SpillFormatError(f"{filename}: truncated or corrupt shapefile ({exc}); export the slick again") from exc
    except shapefile.ShapefileException as exc:
        raise SpillFormatError(f"{filename}: unreadable shapefile ({exc}); zip the .shp with its .shx and .dbf") from exc


def _shapefile_polygons(reader: shapefile.Reader, prj_wkt: str | None, label: str) -> list[Polygon]:
    if reader.shapeType not in (shapefile.POLYGON, shapefile.POLYGONZ, shapefile.POLYGONM):
        raise SpillFormatError(f"{label}: shapefile holds {reader.shapeTypeName} shapes, not polygons; export slick polygons")
    to_lonlat = _shapefile_transformer(prj_wkt, label)
    polygons: list[Polygon] = []
    for shp in reader.iterShapes():
        if not shp.points:
            continue
        geom = shape(shp.__geo_interface__)
        geom = shapely.transform(geom, lambda xy: np.column_stack(to_lonlat(xy[:, 0], xy[:, 1])))
        polygons.extend(getattr(geom, "geoms", [geom]))
    return polygons


def _shapefile_transformer(prj_wkt: str | None, label: str) -> Any:
    if prj_wkt is None:
        warnings.warn(f"{label}: no .prj beside the shapefile; assuming WGS84 lon/lat", stacklevel=4)
        return lambda x, y: (np.asarray(x), np.asarray(y))
    crs = _crs(prj_wkt, label)
    transformer = Transformer.from_crs(crs, "EPSG:4326", always_xy=True)
    return lambda x, y: transformer.transform(np.asarray(x, float), np.asarray(y, float))


def _crs(text: str, label: str) -> CRS:
    try:
        return CRS.from_user_input(text.strip())
    except CRSError as exc:
        raise SpillFormatError(f"{label}: unknown coordinate reference system {text.strip()[:60]!r}; "
                               "export in WGS84 (EPSG:4326)") from exc


# ----------------------------------------------------------------------------- GML


def _read_gml(data: bytes, filename: str) -> list[Polygon]:
    root = _parse_xml(data, filename)
    elements = [e for e in root.iter() if _local(e.tag) in ("Polygon", "PolygonPatch")]
    polygons = [_gml_polygon(p, filename) for p in elements]
    if not polygons and _children(root, "Placemark"):
        return _read_kml(data, filename)
    return polygons


def _gml_polygon(element: etree._Element, filename: str) -> Polygon:
    outer = [_gml_ring(r, filename) for b in element if _local(b.tag) in ("exterior", "outerBoundaryIs")
             for r in _children(b, "LinearRing")]
    inner = [_gml_ring(r, filename) for b in element if _local(b.tag) in ("interior", "innerBoundaryIs")
             for r in _children(b, "LinearRing")]
    if not outer:
        raise GeometryError(f"{filename}: a gml:Polygon has no exterior LinearRing; fix the GML")
    return _polygon(outer[0], inner, filename)


def _gml_ring(ring: etree._Element, filename: str) -> np.ndarray:
    """A GML LinearRing (posList, pos or coordinates) -> lon/lat array, honouring srsName and srsDimension."""
    pos_list = _children(ring, "posList")
    try:
        if pos_list:
            dim = int(_inherited(pos_list[0], "srsDimension") or 2)
            values = np.asarray((pos_list[0].text or "").split(), float)
            xy = values.reshape(-1, dim)[:, :2]
        elif _children(ring, "pos"):
            xy = np.asarray([(p.text or "").split()[:2] for p in _children(ring, "pos")], float)
        else:
            text = " ".join(c.text or "" for c in _children(ring, "coordinates"))
            xy = np.asarray([t.split(",")[:2] for t in text.split()], float)
    except ValueError as exc:
        raise GeometryError(f"{filename}: unreadable GML coordinates ({exc}); check posList / srsDimension") from exc
    carrier = pos_list[0] if pos_list else ring
    return _gml_to_lonlat(xy.reshape(-1, 2), _inherited(carrier, "srsName"), filename)


def _inherited(element: etree._Element, attribute: str) -> str | None:
    """An attribute on ``element`` or its nearest ancestor that carries it."""
    node: etree._Element | None = element
    while node is not None:
        if node.get(attribute):
            return node.get(attribute)
        node = node.getparent()
    return None


def _gml_to_lonlat(xy: np.ndarray, srs_name: str | None, filename: str) -> np.ndarray:
    """Coordinates in ``srs_name`` -> lon/lat.

    Axis order: ``CRS:84`` and the short ``EPSG:n`` form are x/y (lon/lat), as GML 2 and most
    GIS exports write them; URN / URL forms (``urn:ogc:def:crs:EPSG::4326``,
    ``http://www.opengis.net/def/crs/EPSG/0/4326``) follow the authority's order (lat/lon for 4326).
    """
    if not srs_name or srs_name.upper() in ("CRS:84", "OGC:CRS84", "URN:OGC:DEF:CRS:OGC:1.3:CRS84"):
        return xy
    crs = _crs(_normalise_srs(srs_name), filename)
    authority_order = srs_name.lower().startswith(("urn:", "http://", "https://"))
    transformer = Transformer.from_crs(crs, CRS.from_epsg(4326), always_xy=not authority_order)
    a, b = transformer.transform(xy[:, 0], xy[:, 1])
    lon, lat = (b, a) if authority_order else (a, b)  # EPSG:4326 in authority order is (lat, lon)
    return np.column_stack([lon, lat])


def _normalise_srs(srs_name: str) -> str:
    """``http://www.opengis.net/gml/srs/epsg.xml#4326`` -> ``EPSG:4326``; other forms unchanged."""
    if "epsg.xml#" in srs_name:
        return "EPSG:" + srs_name.rsplit("#", 1)[1]
    return srs_name


def area_km2(spill: Spill) -> float:
    """Geodesic area of a spill in km2 (from its WGS84 outline)."""
    return geodesic_area_m2(spill.frame.geom_to_wgs84(spill.geometry)) / 1e6


__all__ = ["read_spill", "read_spill_bytes", "spill_from_wgs84", "validate_wgs84", "format_of", "area_km2",
           "MAX_AREA_M2", "MIN_AREA_M2", "FORMATS"]
