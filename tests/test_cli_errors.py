"""Bad input reaches the operator as one line on stderr and exit status 2, never a traceback (issue #14).

`plan` and `detect` run as real subprocesses on real files in tmp_path.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
from support import ROOT

SLICK = ROOT / "missions" / "u-shape.geojson"


def groundstation(*args: str, timeout: float = 300) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "groundstation", *args], capture_output=True, text=True,
                          timeout=timeout)


def one_error_line(result: subprocess.CompletedProcess[str]) -> str:
    """The single stderr line of a refused command."""
    assert result.returncode == 2, result.stdout + result.stderr
    assert "Traceback" not in result.stderr, result.stderr
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: "), result.stderr
    return lines[0]


def _image(tmp_path: Path) -> Path:
    path = tmp_path / "frame.png"
    cv2.imwrite(str(path), np.full((120, 160, 3), 90, np.uint8))
    return path


def test_plan_on_a_text_file_named_shp(tmp_path: Path) -> None:
    fake = tmp_path / "slick.shp"
    fake.write_text("this is not a shapefile\n")
    line = one_error_line(groundstation("plan", str(fake), "--out", str(tmp_path / "out")))
    assert "slick.shp is not an ESRI shapefile" in line
    assert not (tmp_path / "out").exists()


def _bad_outs(tmp_path: Path) -> dict[str, tuple[Path, str]]:
    a_file = tmp_path / "a-file"
    a_file.write_text("x")
    return {"existing file": (a_file, "is a file, not a folder"),
            "under a file": (a_file / "out", "cannot create the folder"),
            "unwritable place": (Path("/proc/groundstation-out"), "cannot create the folder")}


@pytest.mark.parametrize("case", ["existing file", "under a file", "unwritable place"])
def test_plan_out_that_cannot_be_a_folder(tmp_path: Path, case: str) -> None:
    out, match = _bad_outs(tmp_path)[case]
    line = one_error_line(groundstation("plan", str(SLICK), "--out", str(out)))
    assert match in line and str(out) in line


@pytest.mark.parametrize("case", ["existing file", "under a file", "unwritable place"])
def test_detect_out_that_cannot_be_a_folder(tmp_path: Path, case: str) -> None:
    out, match = _bad_outs(tmp_path)[case]
    line = one_error_line(groundstation("detect", str(_image(tmp_path)), "--out", str(out)))
    assert match in line and str(out) in line


def test_detect_checks_out_before_reading_any_frame(tmp_path: Path) -> None:
    """An unreadable image fails only once it is read: the --out error must come first."""
    bad = tmp_path / "bad.png"
    bad.write_bytes(b"garbage" * 50)
    processed = groundstation("detect", str(bad), "--out", str(tmp_path / "o"))
    assert processed.returncode == 2 and "cannot read image bad.png" in processed.stderr, processed.stderr
    out, _ = _bad_outs(tmp_path)["existing file"]
    refused = groundstation("detect", str(bad), "--out", str(out))
    assert "is a file, not a folder" in one_error_line(refused) and "bad.png" not in refused.stderr


def test_detect_stream_whose_host_does_not_resolve(tmp_path: Path) -> None:
    line = one_error_line(groundstation("detect", "rtsp://camera.invalid/live", "--out", str(tmp_path / "o")))
    assert "'camera.invalid' did not resolve" in line and "nothing answered" not in line


@pytest.mark.parametrize("alt", ["-60", "0"])
def test_detect_pose_below_the_sea(tmp_path: Path, alt: str) -> None:
    line = one_error_line(groundstation("detect", str(_image(tmp_path)), "--pose", f"-33.85,151.21,{alt},0,0,0",
                                        "--out", str(tmp_path / "o")))
    assert "--pose altitude" in line and "ALT > 0" in line
