"""``groundstation detect``: synthetic image with a known pose -> slick.geojson that ``plan``'s reader takes, overlay, summary."""

from __future__ import annotations

import json
import re
from pathlib import Path

import cv2
import numpy as np
import pytest
from shapely.geometry import MultiPolygon

from groundstation.cli import main
from groundstation.geo import LocalFrame
from groundstation.io.spill import read_spill
from groundstation.model import CameraModel, CameraPose
from groundstation.perception.fusion import spill_iou
from groundstation.sim.render import Scene, Vessel, random_slick, render_frame

LAT, LON = 41.1790, -8.7150


def _frame(tmp_path: Path, pose: CameraPose) -> tuple[Path, object]:
    slick = random_slick(np.random.default_rng(11), (8.0, -4.0), 30.0, with_hole=True)
    img = render_frame(Scene(slicks=(slick,), vessels=(Vessel(-70, 40, 60),)), pose, CameraModel(), seed=2)
    path = tmp_path / "frame.png"
    cv2.imwrite(str(path), img)
    return path, slick


def test_detect_writes_a_geojson_plan_reads_back_an_overlay_and_a_summary(tmp_path: Path) -> None:
    pose = CameraPose(0.0, 0.0, 120.0, 4.0, -6.0, 30.0)
    image, truth = _frame(tmp_path, pose)
    out = tmp_path / "out"
    rc = main(["detect", str(image), "--pose", f"{LAT},{LON},120,4,-6,30", "--out", str(out)])
    assert rc == 0
    data = json.loads((out / "slick.geojson").read_text())
    assert data["type"] == "FeatureCollection" and data["features"][0]["geometry"]["type"] == "Polygon"
    assert 0.5 <= data["features"][0]["properties"]["confidence"] <= 1.0
    frame = LocalFrame(LAT, LON)
    spill = read_spill(out / "slick.geojson", frame)
    assert spill_iou(spill.geometry, MultiPolygon([truth])) >= 0.95
    assert len(spill.polygons[0].interiors) == 1
    summary = json.loads((out / "summary.json").read_text())
    assert summary["frames_with_slicks"] == 1 and summary["rejected_counts"].get("vessel", 0) >= 1
    overlay = cv2.imread(str(out / "overlay.png"))
    assert overlay.shape == (964, 1288, 3)
    assert np.count_nonzero((overlay[..., 2] > 200) & (overlay[..., 1] < 40) & (overlay[..., 0] < 40)) > 500  # red contour


def test_without_a_pose_slicks_are_found_in_pixels_only(tmp_path: Path) -> None:
    image, _ = _frame(tmp_path, CameraPose(0.0, 0.0, 120.0))
    out = tmp_path / "px"
    assert main(["detect", str(image), "--out", str(out)]) == 0
    assert not (out / "slick.geojson").exists()
    summary = json.loads((out / "summary.json").read_text())
    assert summary["pixel_slicks_in_overlay_frame"] and any("no --pose" in p for p in summary["problems"])


@pytest.mark.parametrize("content,match", [(b"", "could be processed"), (b"garbage" * 50, "could be processed")])
def test_bad_images_give_one_error_line_and_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                                   content: bytes, match: str) -> None:
    bad = tmp_path / "bad.png"
    bad.write_bytes(content)
    rc = main(["detect", str(bad), "--pose", f"{LAT},{LON},100,0,0,0", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert rc == 2 and err.startswith("error:") and "bad.png" in err


def test_nan_or_underwater_pose_is_refused_in_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    image, _ = _frame(tmp_path, CameraPose(0.0, 0.0, 120.0))
    with pytest.raises(SystemExit) as exc:
        main(["detect", str(image), "--pose", f"{LAT},{LON},nan,0,0,0", "--out", str(tmp_path / "o")])
    assert exc.value.code == 2 and "must be finite" in capsys.readouterr().err
    for alt in ("-3", "0"):
        rc = main(["detect", str(image), "--pose", f"{LAT},{LON},{alt},0,0,0", "--out", str(tmp_path / "o2")])
        lines = capsys.readouterr().err.splitlines()
        assert rc == 2 and len(lines) == 1 and lines[0].startswith("error: --pose altitude"), lines
    assert not (tmp_path / "o2").exists()  # refused before anything is read or written


def test_missing_source_and_black_frames(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["detect", str(tmp_path / "none.mp4"), "--out", str(tmp_path / "o")]) == 2
    assert "not found" in capsys.readouterr().err
    black = tmp_path / "black.png"
    cv2.imwrite(str(black), np.zeros((120, 160, 3), np.uint8))
    assert main(["detect", str(black), "--pose", f"{LAT},{LON},50,0,0,0", "--out", str(tmp_path / "b")]) == 0
    summary = json.loads((tmp_path / "b" / "summary.json").read_text())
    assert summary["frames_with_slicks"] == 0 and "no contrast" in summary["notes"][0]


def test_pose_from_a_real_tlog_at_a_time_offset(tmp_path: Path) -> None:
    from support import shared_path

    log = shared_path("data", "logs", "mission1_2018-09-17_16-44-06.tlog")
    image, _ = _frame(tmp_path, CameraPose(0.0, 0.0, 120.0))
    out = tmp_path / "tl"
    assert main(["detect", str(image), "--telemetry", str(log), "--time-offset", "300", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["frames_georeferenced"] == 1
    feature = json.loads((out / "slick.geojson").read_text())["features"][0]
    lon, lat = np.asarray(feature["geometry"]["coordinates"][0]).mean(axis=0)
    assert abs(lat - 49.2572) < 0.002 and abs(lon + 123.2426) < 0.003  # over the UBC field of the log


def test_no_georeferenced_slick_says_why_the_log_is_on_the_ground(tmp_path: Path,
                                                                  capsys: pytest.CaptureFixture[str]) -> None:
    """Issue #14: "1 with oil; 0 georeferenced" with no reason; the log's first minutes are on the ground."""
    from support import shared_path

    log = shared_path("data", "logs", "mission1_2018-09-17_16-44-06.tlog")
    image, _ = _frame(tmp_path, CameraPose(0.0, 0.0, 120.0))
    out = tmp_path / "ground"
    assert main(["detect", str(image), "--telemetry", str(log), "--out", str(out)]) == 0
    stdout = capsys.readouterr().out
    why = [line for line in stdout.splitlines() if line.startswith("no georeferenced slick: ")]
    assert len(why) == 1, stdout
    assert "above home at the frames' times, below 5 m: on the ground" in why[0]
    found = re.search(r"the log is above 5 m from (\d+) s to (\d+) s after its first sample: give --time-offset-s", why[0])
    assert found and 0 < int(found.group(1)) <= 300 < int(found.group(2)), why[0]  # 300 s georeferences (above)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["frames_with_slicks"] == 1 and not summary["slicks"] and why[0].split(": ", 1)[1] in summary["problems"]


def test_no_georeferenced_slick_says_the_frames_had_no_pose(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from support import shared_path

    log = shared_path("data", "logs", "mission1_2018-09-17_16-44-06.tlog")
    image, _ = _frame(tmp_path, CameraPose(0.0, 0.0, 120.0))
    assert main(["detect", str(image), "--telemetry", str(log), "--time-offset-s", "99999", "--out",
                 str(tmp_path / "late")]) == 0
    stdout = capsys.readouterr().out
    assert re.search(r"no georeferenced slick: no frame had a pose \(frame at t=0.00 s: no telemetry .*\); the log "
                     r"covers \d+ s", stdout), stdout


def test_a_truncated_video_is_processed_as_far_as_it_goes_and_reported(tmp_path: Path) -> None:
    import shutil
    import subprocess

    ffmpeg = shutil.which("ffmpeg")
    if ffmpeg is None:
        pytest.skip("ffmpeg not installed (make sysdeps)")
    full = tmp_path / "clip.avi"
    subprocess.run([ffmpeg, "-v", "error", "-y", "-f", "lavfi", "-i", "testsrc=size=160x120:rate=10:duration=4",
                    "-c:v", "mjpeg", str(full)], check=True, timeout=60)
    cut = tmp_path / "cut.avi"
    cut.write_bytes(full.read_bytes()[: full.stat().st_size // 2])
    out = tmp_path / "o"
    assert main(["detect", str(cut), "--pose", f"{LAT},{LON},50,0,0,0", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert 5 <= summary["frames_processed"] < 40
    assert any("truncated" in p for p in summary["problems"])


@pytest.mark.timeout(90)
def test_detect_reads_a_live_udp_stream(tmp_path: Path) -> None:
    import shutil
    import socket
    import subprocess

    ffmpeg = shutil.which("ffmpeg")
    if ffmpeg is None:
        pytest.skip("ffmpeg not installed (make sysdeps)")
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    frame = tmp_path / "sea.png"
    pose = CameraPose(0.0, 0.0, 100.0)
    slick = random_slick(np.random.default_rng(5), (0.0, 0.0), 25.0)
    cv2.imwrite(str(frame), render_frame(Scene(slicks=(slick,)), pose, CameraModel(644, 482, 284.119, 284.119, 322, 241), 1))
    sender = subprocess.Popen([ffmpeg, "-v", "error", "-re", "-loop", "1", "-framerate", "10", "-i", str(frame),
                               "-t", "30", "-c:v", "mpeg2video", "-q:v", "3", "-g", "5", "-f", "mpegts",
                               f"udp://127.0.0.1:{port}?pkt_size=1316"])
    try:
        out = tmp_path / "live"
        rc = main(["detect", f"udp://127.0.0.1:{port}", "--pose", f"{LAT},{LON},100,0,0,0", "--max-frames", "8",
                   "--hfov", "97.2", "--out", str(out)])
    finally:
        sender.kill()
        sender.wait()
    assert rc == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["frames_processed"] == 8 and summary["frames_with_slicks"] >= 6
    spill = read_spill(out / "slick.geojson", LocalFrame(LAT, LON))
    assert spill_iou(spill.geometry, MultiPolygon([slick])) >= 0.85
