"""Careless or hostile slick files: each is refused with one sentence, none crashes the reader.

Each case reproduced a failure of issue #17 (KeyError, TypeError, AttributeError, RecursionError, a
1 MB KMZ inflated to 1 GB in full, 482 km2 for a 60.6 km2 slick split at the antimeridian).
"""

from __future__ import annotations

import io
import json
import zipfile

import pytest
from shapely.geometry import MultiPolygon, box, shape

from groundstation.errors import GeometryError, InputError, SpillFormatError
from groundstation.geo import frame_for, geodesic_area_m2
from groundstation.io import spill as spill_io
from groundstation.io.jsonfile import json_depth, loads_bounded
from groundstation.io.spill import read_spill_bytes

SQUARE = [[-8.716, 41.178], [-8.714, 41.178], [-8.714, 41.180], [-8.716, 41.180], [-8.716, 41.178]]


@pytest.mark.parametrize("document", [
    {"type": "Polygon"},                                              # KeyError: 'coordinates'
    {"type": "MultiPolygon", "coordinates": None},
    {"type": "Feature", "geometry": {"type": "Polygon"}},
    {"type": "Polygon", "coordinates": 5},
    {"type": "FeatureCollection", "features": 5},                      # TypeError: not iterable
    {"type": "FeatureCollection", "features": [5]},                    # AttributeError: int has no get
    {"type": "Feature", "geometry": 5},
    {"type": "GeometryCollection", "geometries": [{"type": "Polygon"}]},
    {"type": "GeometryCollection", "geometries": ["x"]},
    {"type": "Polygon", "coordinates": [[[0, 0], [1, 1]]]},
    {"type": "Polygon", "coordinates": [[{"lon": 1}]]},
    {"type": "Polygon", "coordinates": [[[[[[1]]]]]]},
    {"type": ["Polygon"], "coordinates": []},
])
def test_malformed_geojson_is_an_input_error(document: object) -> None:
    with pytest.raises(InputError) as refused:
        read_spill_bytes(json.dumps(document).encode(), "slick.geojson")
    assert str(refused.value).startswith("slick.geojson") and len(str(refused.value)) > 30


@pytest.mark.parametrize("document", [
    {"type": "Feature", "geometry": {"type": "Polygon", "coordinates": [SQUARE]}, "properties": 5},
    {"type": "Polygon", "coordinates": [SQUARE], "crs": {"properties": 7}},
    {"type": "Polygon", "coordinates": [SQUARE], "crs": 5},
])
def test_junk_crs_or_properties_members_are_ignored(document: object) -> None:
    assert 3e4 < read_spill_bytes(json.dumps(document).encode(), "slick.geojson").area_m2 < 4e4


def test_deeply_nested_json_is_refused_before_parsing() -> None:
    deep = b"[" * 5000 + b"]" * 5000                                  # RecursionError in json / shapely
    assert json_depth(deep) == 5000
    with pytest.raises(SpillFormatError, match="5001 levels deep"):
        read_spill_bytes(b'{"type": "Polygon", "coordinates": ' + deep + b"}", "slick.geojson")
    with pytest.raises(InputError, match="levels deep"):
        loads_bounded(deep, "the body")
    assert json_depth(b'{"name": "[[[[[[[[[[[[[[["}') == 1            # brackets inside strings do not count


def test_vertex_budget() -> None:
    n = spill_io.MAX_VERTICES + 10
    import numpy as np

    t = np.linspace(0, 2 * np.pi, n)
    ring = np.column_stack([-8.715 + 0.01 * np.cos(t), 41.179 + 0.01 * np.sin(t)]).tolist()
    ring.append(ring[0])
    with pytest.raises(GeometryError, match="vertices, more than the 100,000 allowed; simplify"):
        read_spill_bytes(json.dumps({"type": "Polygon", "coordinates": [ring]}).encode(), "big.geojson")


def _kmz(kml: bytes) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as archive:
        archive.writestr("doc.kml", kml)
    return buf.getvalue()


def test_kmz_bomb_is_not_inflated(monkeypatch: pytest.MonkeyPatch) -> None:
    # 20 MB of zeros after a comment deflate to ~20 kB; the cap is lowered to keep the test small
    monkeypatch.setattr(spill_io, "MAX_MEMBER_BYTES", 1024 * 1024)
    bomb = _kmz(b"<kml><!--" + b"0" * (20 * 1024 * 1024) + b"--></kml>")
    assert len(bomb) < 100_000
    with pytest.raises(SpillFormatError, match="inflates to more than 1 MiB"):
        read_spill_bytes(bomb, "slick.kmz")


def test_kmz_member_with_a_lying_size_is_read_only_up_to_the_cap(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(spill_io, "MAX_MEMBER_BYTES", 1024 * 1024)
    data = bytearray(_kmz(b"<kml><!--" + b"0" * (4 * 1024 * 1024) + b"--></kml>"))
    # rewrite the stated sizes (local header and central directory) to 100 bytes: only the cap holds then
    true_size = (9 + 4 * 1024 * 1024 + 10).to_bytes(4, "little")
    data = bytes(data).replace(true_size, (100).to_bytes(4, "little"))
    with pytest.raises(SpillFormatError):
        read_spill_bytes(data, "slick.kmz")


def test_a_small_kmz_still_reads() -> None:
    coords = " ".join(f"{lon},{lat}" for lon, lat in SQUARE)
    kml = (f"<kml xmlns='http://www.opengis.net/kml/2.2'><Placemark><Polygon><outerBoundaryIs><LinearRing>"
           f"<coordinates>{coords}</coordinates></LinearRing></outerBoundaryIs></Polygon></Placemark></kml>")
    spill = read_spill_bytes(_kmz(kml.encode()), "slick.kmz")
    assert 3e4 < spill.area_m2 < 4e4


# ------------------------------------------------------------------ antimeridian (RFC 7946 section 3.1.9)

#: A ~50 km2 slick near Fiji, split at 180 degrees into an east and a west part.
SPLIT = {"type": "MultiPolygon", "coordinates": [
    [[[179.95, -17.05], [180.0, -17.05], [180.0, -16.98], [179.95, -16.98], [179.95, -17.05]]],
    [[[-180.0, -17.05], [-179.99, -17.05], [-179.99, -16.98], [-180.0, -16.98], [-180.0, -17.05]]],
]}


def test_a_split_slick_gets_its_true_area_and_a_frame_on_it() -> None:
    truth = geodesic_area_m2(shape(SPLIT))
    assert 45e6 < truth < 55e6
    spill = read_spill_bytes(json.dumps(SPLIT).encode(), "fiji.geojson")
    assert abs(spill.frame.lon0) > 179.9 and -17.05 < spill.frame.lat0 < -16.98
    assert spill.area_m2 == pytest.approx(truth, rel=1e-3)             # was 482 km2 for 60.6
    assert len(spill.geometry.geoms) == 1                              # the two halves joined in metres
    minx, miny, maxx, maxy = spill.geometry.bounds
    assert maxx - minx < 7_000 and maxy - miny < 8_500                 # one slick, not a band round the globe


def test_an_unsplit_ring_across_the_antimeridian_is_refused_with_the_reason() -> None:
    ring = [[179.95, -17.05], [-179.99, -17.05], [-179.99, -16.98], [179.95, -16.98], [179.95, -17.05]]
    with pytest.raises(GeometryError, match="crosses the antimeridian .* without being split .*RFC 7946"):
        read_spill_bytes(json.dumps({"type": "Polygon", "coordinates": [ring]}).encode(), "fiji.geojson")


def test_frame_for_is_centred_on_either_side_of_the_antimeridian() -> None:
    assert frame_for(MultiPolygon([box(179.9, 0, 180, 1), box(-180, 0, -179.7, 1)])).lon0 == pytest.approx(-179.9)
    assert frame_for(box(-8.72, 41.17, -8.70, 41.19)).lon0 == pytest.approx(-8.71)
