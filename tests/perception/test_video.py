"""Frame sources: files (real drone video, truncated), UDP MPEG-TS from ffmpeg, MJPEG over HTTP with a stall, folders."""

from __future__ import annotations

import shutil
import subprocess
import threading
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

import cv2
import numpy as np
import pytest

from support import free_udp_port, shared_path
from groundstation.errors import VideoError
from groundstation.model import CameraPose
from groundstation.perception.video import (FolderSource, StreamSource, SyntheticSource, VideoFileSource,
                                            open_source)
from groundstation.sim.render import Scene, render_frame

FFMPEG = shutil.which("ffmpeg")
needs_ffmpeg = pytest.mark.skipif(FFMPEG is None, reason="ffmpeg not installed (make sysdeps)")


def _make_video(path: Path, frames: int = 40, fmt: list[str] | None = None) -> Path:
    cmd = [FFMPEG, "-v", "error", "-y", "-f", "lavfi", "-i", f"testsrc=size=160x120:rate=20:duration={frames / 20}",
           *(fmt or []), str(path)]
    subprocess.run(cmd, check=True, timeout=60)
    return path


def test_the_real_drone_video_is_decoded_with_increasing_timestamps() -> None:
    src = open_source(shared_path("data", "video", "drone_footage_oil_spill_original.mp4"))
    times = [t for t, frame in src if frame.shape == (720, 1280, 3)]
    assert len(times) >= 410 and not src.events
    assert np.all(np.diff(times) > 0) and times[-1] == pytest.approx(416 / 30, abs=0.1)


@needs_ffmpeg
def test_a_truncated_stream_file_gives_its_frames_and_reports_the_cut(tmp_path: Path) -> None:
    full = _make_video(tmp_path / "full.avi", 40, ["-c:v", "mjpeg"])
    cut = tmp_path / "cut.avi"
    cut.write_bytes(full.read_bytes()[: full.stat().st_size // 2])
    src = VideoFileSource(cut)
    frames = list(src)
    assert 5 <= len(frames) < 40
    assert any("truncated" in e for e in src.events)


@needs_ffmpeg
def test_an_mp4_cut_before_its_index_is_a_clear_error(tmp_path: Path) -> None:
    full = _make_video(tmp_path / "full.mp4", 40)
    cut = tmp_path / "cut.mp4"
    cut.write_bytes(full.read_bytes()[: full.stat().st_size // 3])
    with pytest.raises(VideoError, match="cut.mp4"):
        list(VideoFileSource(cut))


def test_missing_sources_are_clear_errors(tmp_path: Path) -> None:
    with pytest.raises(VideoError, match="not found"):
        open_source(tmp_path / "nope.mp4")
    (tmp_path / "junk.mp4").write_bytes(b"\x00" * 1000)
    with pytest.raises(VideoError, match="junk.mp4"):
        list(open_source(tmp_path / "junk.mp4"))
    with pytest.raises(VideoError, match="cannot open stream"):
        StreamSource(f"udp://127.0.0.1:{free_udp_port()}?timeout=500000", timeout_s=0.5)


@needs_ffmpeg
@pytest.mark.timeout(60)
def test_mpeg_ts_over_udp_from_ffmpeg() -> None:
    port = free_udp_port()
    sender = subprocess.Popen([FFMPEG, "-v", "error", "-re", "-f", "lavfi", "-i", "testsrc=size=160x120:rate=25",
                               "-t", "20", "-c:v", "mpeg2video", "-g", "5", "-f", "mpegts",
                               f"udp://127.0.0.1:{port}?pkt_size=1316"])
    try:
        src = StreamSource(f"udp://127.0.0.1:{port}", timeout_s=10.0, max_reconnects=2)
        got = []
        for t, frame in src:
            got.append((t, frame.shape))
            if len(got) >= 15:
                src.stop()
        assert len(got) >= 15 and all(shape == (120, 160, 3) for _, shape in got)
        assert [t for t, _ in got] == sorted(t for t, _ in got)
    finally:
        sender.kill()
        sender.wait()


class _MjpegHandler(BaseHTTPRequestHandler):
    """Serves a multipart MJPEG stream; every connection breaks off after ``frames_per_connection`` frames."""

    frames_per_connection = 8
    connections = 0

    def do_GET(self) -> None:  # noqa: N802 (http.server API)
        type(self).connections += 1
        self.send_response(200)
        self.send_header("Content-Type", "multipart/x-mixed-replace; boundary=frame")
        self.end_headers()
        for i in range(self.frames_per_connection):
            img = np.full((96, 128, 3), (i * 30) % 255, np.uint8)
            ok, jpg = cv2.imencode(".jpg", img)
            part = b"--frame\r\nContent-Type: image/jpeg\r\nContent-Length: %d\r\n\r\n" % len(jpg) + jpg.tobytes() + b"\r\n"
            try:
                self.wfile.write(part)
                self.wfile.flush()
            except OSError:
                return
            time.sleep(0.02)
        self.close_connection = True  # the camera "stalls": the connection ends mid-stream

    def log_message(self, *args: object) -> None:
        pass


@pytest.mark.timeout(60)
def test_mjpeg_over_http_stall_is_reported_and_reconnected() -> None:
    server = ThreadingHTTPServer(("127.0.0.1", 0), _MjpegHandler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    try:
        url = f"http://127.0.0.1:{server.server_address[1]}/stream.mjpg"
        src = StreamSource(url, timeout_s=3.0, max_reconnects=5, backoff_s=0.05)
        frames = []
        for t, frame in src:
            frames.append(frame.shape)
            if len(frames) >= 20:
                src.stop()
        assert len(frames) >= 20 and frames[0] == (96, 128, 3)
        assert src.reconnects >= 2 and any("reconnect" in e for e in src.events)
    finally:
        server.shutdown()


def test_folder_source_skips_unreadable_images(tmp_path: Path) -> None:
    for i in range(3):
        cv2.imwrite(str(tmp_path / f"f{i}.png"), np.full((32, 32), i * 50, np.uint8))
    (tmp_path / "f1b.jpg").write_bytes(b"broken")
    src = FolderSource(tmp_path, fps=2.0)
    out = list(src)
    assert [t for t, _ in out] == [0.0, 0.5, 1.5] and len(src.events) == 1 and "f1b.jpg" in src.events[0]


def test_synthetic_source_and_its_telemetry() -> None:
    poses = [CameraPose(i * 5.0, 0, 50, time_s=10.0 + i) for i in range(3)]
    from groundstation.model import CameraModel

    camera = CameraModel(160, 120, 71.0, 71.0, 80.0, 60.0)
    src = SyntheticSource(lambda pose, seed: render_frame(Scene(), pose, camera, seed), poses, seed=1)
    out = list(src)
    assert [t for t, _ in out] == [10.0, 11.0, 12.0] and out[0][1].shape == (120, 160, 3)
    assert src.pose_buffer().at(10.5).east_m == pytest.approx(2.5)


class _StallingHandler(_MjpegHandler):
    """Sends a few frames, then keeps the connection open and silent: a stalled camera."""

    frames_per_connection = 5

    def do_GET(self) -> None:  # noqa: N802 (http.server API)
        super().do_GET()
        time.sleep(8)


@pytest.mark.timeout(60)
def test_a_silent_stream_times_out_and_is_reopened() -> None:
    server = ThreadingHTTPServer(("127.0.0.1", 0), _StallingHandler)
    server.daemon_threads = True
    threading.Thread(target=server.serve_forever, daemon=True).start()
    try:
        src = StreamSource(f"http://127.0.0.1:{server.server_address[1]}/s.mjpg", timeout_s=1.0,
                           max_reconnects=3, backoff_s=0.05)
        t0 = time.monotonic()
        frames = 0
        for _ in src:
            frames += 1
            if frames >= 12:
                src.stop()
        assert frames == 12 and src.reconnects >= 2
        assert time.monotonic() - t0 < 20  # each stall costs about the 1 s read timeout, not the 8 s silence
    finally:
        server.shutdown()


@pytest.mark.timeout(60)
def test_stop_ends_a_reconnect_back_off_at_once() -> None:
    """A camera that went away: the source backs off (here 5 s) between reopen attempts; stop() from
    another thread ends the iteration within about one open timeout, not after the back-off."""
    server = ThreadingHTTPServer(("127.0.0.1", 0), _MjpegHandler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    url = f"http://127.0.0.1:{server.server_address[1]}/stream.mjpg"
    src = StreamSource(url, timeout_s=1.0, max_reconnects=None, backoff_s=5.0, max_backoff_s=5.0)
    frames: list[float] = []
    reader = threading.Thread(target=lambda: frames.extend(t for t, _ in src), daemon=True)
    reader.start()
    deadline = time.monotonic() + 20
    while not src.reconnects and time.monotonic() < deadline:  # the connection broke off: backing off now
        time.sleep(0.05)
    server.shutdown()
    server.server_close()
    assert src.reconnects >= 1 and frames
    t0 = time.monotonic()
    src.stop()
    reader.join(timeout=10)
    assert not reader.is_alive() and time.monotonic() - t0 < 2.0


@pytest.mark.timeout(60)
async def test_the_services_camera_reader_thread_ends_when_its_frames_are_closed() -> None:
    """The service reads the camera in a thread (pipeline.frames_from_url); closing the frame generator
    (shutdown) stops and joins that thread, even while it is backing off a camera that went away: a
    thread left inside OpenCV/FFmpeg at interpreter exit aborts the process."""
    from groundstation.service.pipeline import frames_from_url

    server = ThreadingHTTPServer(("127.0.0.1", 0), _MjpegHandler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    frames = frames_from_url(f"http://127.0.0.1:{server.server_address[1]}/stream.mjpg")
    got = [await anext(frames) for _ in range(3)]
    assert all(img.shape == (96, 128, 3) for _, img in got)
    server.shutdown()
    server.server_close()
    before = {t.name for t in threading.enumerate()}
    assert "camera-reader" in before
    t0 = time.monotonic()
    await frames.aclose()
    assert "camera-reader" not in {t.name for t in threading.enumerate()} and time.monotonic() - t0 < 7.0
