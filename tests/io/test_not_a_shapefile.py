"""A ``.shp`` that is not a shapefile (a text file renamed, a truncated copy): one SpillFormatError, no struct.error.

Issue #14: ``plan`` on a text file named ``.shp`` ended in ``struct.error: unpack requires a buffer of 4
bytes``; the zipped form of the same file must be refused the same way.
"""

from __future__ import annotations

import io
import zipfile
from pathlib import Path

import pytest
import shapefile

from groundstation.errors import SpillFormatError
from groundstation.io.spill import read_spill, read_spill_bytes

WGS84_PRJ = ('GEOGCS["WGS 84",DATUM["WGS_1984",SPHEROID["WGS 84",6378137,298.257223563]],PRIMEM["Greenwich",0],'
             'UNIT["degree",0.0174532925199433]]')
SQUARE = [[-8.716, 41.178], [-8.714, 41.178], [-8.714, 41.180], [-8.716, 41.180], [-8.716, 41.178]]


def _real_shapefile(stem: Path) -> Path:
    with shapefile.Writer(str(stem), shapeType=shapefile.POLYGON) as writer:
        writer.field("name", "C")
        writer.poly([SQUARE])
        writer.record("square")
    stem.with_suffix(".prj").write_text(WGS84_PRJ)
    return stem.with_suffix(".shp")


@pytest.mark.parametrize("content", [
    b"", b"hello world, this is a text file\n", b"lat,lon\n" * 40,   # text, short and long
    b"\x00\x00\x27\x0a",                                             # the file code, then nothing
])
def test_a_text_file_named_shp_is_refused_in_one_sentence(tmp_path: Path, content: bytes) -> None:
    path = tmp_path / "slick.shp"
    path.write_bytes(content)
    with pytest.raises(SpillFormatError, match="is not an ESRI shapefile") as exc:
        read_spill(path)
    assert "\n" not in str(exc.value) and "slick.shp" in str(exc.value)


def test_a_truncated_shapefile_is_refused(tmp_path: Path) -> None:
    path = _real_shapefile(tmp_path / "slick")
    data = path.read_bytes()
    assert read_spill(path).area_m2 > 0  # the whole file reads
    path.write_bytes(data[:120])  # header kept, the record cut
    with pytest.raises(SpillFormatError, match="slick.shp"):
        read_spill(path)


def test_a_zipped_text_shp_is_refused_like_the_plain_one() -> None:
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w") as archive:
        archive.writestr("slick.shp", "hello world, this is a text file\n")
        archive.writestr("slick.dbf", "x")
    with pytest.raises(SpillFormatError, match="slick.shp is not an ESRI shapefile"):
        read_spill_bytes(buffer.getvalue(), "slick.zip")
