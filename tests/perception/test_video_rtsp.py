"""RTSP for real: GStreamer's gst-rtsp-server on loopback (tests/perception/rtsp_server.py, run by the system
Python because PyGObject is not in the venv), read by :class:`StreamSource` through OpenCV's FFmpeg backend.

The server is killed mid-stream and started again on the same port (the stall is reported in ``events`` and
the frames resume), and frozen with SIGSTOP (a camera that stops answering without closing the connection:
the read timeout has to fire). gst-rtsp-server missing: the tests skip, unless ``CI`` is set, where they fail.
"""

from __future__ import annotations

import os
import selectors
import signal
import subprocess
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import pytest

from support import free_tcp_port
from groundstation.perception.video import StreamSource

SYSTEM_PYTHON = os.environ.get("GROUNDSTATION_SYSTEM_PYTHON", "/usr/bin/python3")
SERVER_SCRIPT = Path(__file__).with_name("rtsp_server.py")
SHAPE = (240, 320, 3)  # rtsp_server.py's default --size 320x240
ELEMENTS = ("videotestsrc", "jpegenc", "rtpjpegpay")
GST_CHECK = ("import gi; gi.require_version('Gst', '1.0'); gi.require_version('GstRtspServer', '1.0'); "
             "from gi.repository import Gst, GstRtspServer; Gst.init(None); "
             f"missing = [e for e in {ELEMENTS!r} if Gst.ElementFactory.find(e) is None]; "
             "print(' '.join(missing)); raise SystemExit(1 if missing else 0)")
STALLED = "stalled or broken"


def _ci() -> bool:
    return os.environ.get("CI", "").lower() in ("1", "true", "yes")


@pytest.fixture(scope="module", autouse=True)
def _gst_rtsp_server_installed() -> None:
    """Skip the module (or fail it under CI) when the system Python cannot run gst-rtsp-server."""
    try:
        check = subprocess.run([SYSTEM_PYTHON, "-c", GST_CHECK], capture_output=True, text=True, timeout=60)
        last_error = (check.stderr.strip().splitlines() or [f"exit {check.returncode}"])[-1]
        missing = check.stdout.strip()
        problem = "" if check.returncode == 0 else f"elements missing: {missing}" if missing else last_error
    except (OSError, subprocess.TimeoutExpired) as exc:
        problem = str(exc)
    if problem:
        message = (f"GStreamer RTSP server not usable from {SYSTEM_PYTHON} ({problem}): run `make sysdeps` "
                   "(apt-get install python3-gi gir1.2-gst-rtsp-server-1.0 gstreamer1.0-plugins-base "
                   "gstreamer1.0-plugins-good)")
        if _ci():
            pytest.fail(message + " - CI is set, the RTSP tests must run")
        pytest.skip(message)


class RtspServer:
    """tests/perception/rtsp_server.py as a subprocess on one port; start() again after kill() reuses the port."""

    def __init__(self, port: int, args: list[str], log: Path) -> None:
        self.port, self.args, self.log = port, args, log
        self.url = f"rtsp://127.0.0.1:{port}/live"
        self.proc: subprocess.Popen[str] | None = None

    def start(self, timeout_s: float = 15.0) -> None:
        with self.log.open("a") as err:
            self.proc = subprocess.Popen([SYSTEM_PYTHON, str(SERVER_SCRIPT), str(self.port), *self.args],
                                         stdout=subprocess.PIPE, stderr=err, text=True)
        assert self.proc.stdout is not None
        with selectors.DefaultSelector() as sel:
            sel.register(self.proc.stdout, selectors.EVENT_READ)
            deadline = time.monotonic() + timeout_s
            while (left := deadline - time.monotonic()) > 0 and sel.select(left):
                line = self.proc.stdout.readline()
                if line.startswith("READY"):
                    assert line.split()[1] == self.url
                    return
                if not line:  # the server exited
                    break
        self.kill()
        pytest.fail(f"RTSP server on port {self.port} not READY within {timeout_s} s: {self.log.read_text()[-800:]}")

    def send(self, sig: int) -> None:
        assert self.proc is not None and self.proc.poll() is None, "the RTSP server is not running"
        self.proc.send_signal(sig)

    def kill(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.send_signal(signal.SIGCONT)  # a frozen server must be able to die
            self.proc.kill()
        if self.proc is not None:
            self.proc.wait(timeout=10)
            if self.proc.stdout is not None:
                self.proc.stdout.close()


@pytest.fixture
def rtsp_server(tmp_path: Path) -> Iterator[Callable[..., RtspServer]]:
    """Starts RTSP servers on free ports (``rtsp_server("--tcp-only")``); all are killed after the test."""
    servers: list[RtspServer] = []

    def start(*args: str) -> RtspServer:
        server = RtspServer(free_tcp_port(), list(args), tmp_path / f"rtsp_server_{len(servers)}.log")
        servers.append(server)
        server.start()
        return server

    try:
        yield start
    finally:
        for server in servers:
            server.kill()


class Reader(threading.Thread):
    """Iterates a source in a thread: (timestamp, a small copy of the frame, its shape) per frame, and the error."""

    def __init__(self, src: StreamSource) -> None:
        super().__init__(daemon=True)
        self.src = src
        self.frames: list[tuple[float, np.ndarray, tuple[int, ...]]] = []
        self.error: BaseException | None = None

    def run(self) -> None:
        try:
            for t, frame in self.src:
                self.frames.append((t, frame[::8, ::8].copy(), frame.shape))
        except BaseException as exc:  # noqa: BLE001 - the test asserts that nothing escapes
            self.error = exc

    def wait_for(self, what: str, done: Callable[[], bool], timeout_s: float) -> float:
        """Seconds until ``done()``; fails the test after ``timeout_s``."""
        t0 = time.monotonic()
        while not done():
            if self.error is not None or not self.is_alive():
                pytest.fail(f"the source ended while waiting for {what}: {self.error!r}; events {self.src.events}")
            if time.monotonic() - t0 > timeout_s:
                pytest.fail(f"{what}: not within {timeout_s} s ({len(self.frames)} frames; events {self.src.events})")
            time.sleep(0.01)
        return time.monotonic() - t0

    def finish(self) -> None:
        """Stops the source and waits (bounded) for the thread; call check() after."""
        self.src.stop()
        self.join(timeout=15)

    def check(self) -> None:
        assert not self.is_alive(), f"the source did not stop within 15 s; events {self.src.events}"
        assert self.error is None, f"an exception escaped the source: {self.error!r}"


def _assert_real_frames(frames: list[tuple[float, np.ndarray, tuple[int, ...]]]) -> None:
    assert all(shape == SHAPE for _, _, shape in frames), {shape for _, _, shape in frames}
    times = np.array([t for t, _, _ in frames])
    assert np.all(np.diff(times) > 0), times
    thumbs = [thumb.astype(np.float32) for _, thumb, _ in frames]
    assert all(th.std() > 10 for th in thumbs)  # the test pattern, not a blank frame
    moves = [float(np.abs(a - b).mean()) for a, b in zip(thumbs, thumbs[1:])]
    assert max(moves) > 1.0, moves  # the ball moves: live frames, not one frame repeated


@pytest.mark.timeout(60)
@pytest.mark.parametrize("transport", ["default", "tcp"])
def test_rtsp_frames_stall_when_the_server_dies_and_resume_when_it_is_back(
        transport: str, rtsp_server: Callable[..., RtspServer], monkeypatch: pytest.MonkeyPatch) -> None:
    # "tcp": a server that refuses RTP over UDP, reached with the setting an operator uses for such a camera
    if transport == "tcp":
        monkeypatch.setenv("OPENCV_FFMPEG_CAPTURE_OPTIONS", "rtsp_transport;tcp")
    server = rtsp_server(*(["--tcp-only"] if transport == "tcp" else []))
    t_start = time.monotonic()
    src = StreamSource(server.url, timeout_s=3.0, max_reconnects=20, backoff_s=0.2, max_backoff_s=1.0)
    open_s = time.monotonic() - t_start
    reader = Reader(src)
    reader.start()
    try:
        reader.wait_for("20 frames", lambda: len(reader.frames) >= 20, 10.0)
        assert not src.events and src.reconnects == 0
        before = list(reader.frames)
        t_kill = time.monotonic()
        server.kill()
        stall_s = reader.wait_for("the stall report", lambda: any(STALLED in e for e in src.events), 10.0)
        # stay down until a reopen has met the closed port: the source keeps trying instead of giving up
        reader.wait_for("a second reconnect", lambda: src.reconnects >= 2, 10.0)
        n_down = len(reader.frames)
        server.start()
        t_restart = time.monotonic()
        resume_s = reader.wait_for("a frame after the restart", lambda: len(reader.frames) > n_down, 15.0)
        reader.wait_for("10 frames after the restart", lambda: len(reader.frames) >= n_down + 10, 5.0)
    finally:
        reader.finish()
    reader.check()
    _assert_real_frames(before)
    after = reader.frames[n_down:]
    _assert_real_frames(after)
    times = [t for t, _, _ in reader.frames]
    assert np.all(np.diff(times) > 0)
    # source timestamps are the local clock: the outage shows as a gap at least as long as the server was gone
    assert after[0][0] - before[-1][0] >= t_restart - t_kill - 0.05
    assert all(e.startswith(server.url) for e in src.events)
    print(f"RTSP {transport}: open {open_s:.2f} s, {len(before)} frames before the kill, stall reported "
          f"{stall_s:.2f} s after it, down {t_restart - t_kill:.2f} s, {src.reconnects} reconnects, first frame "
          f"{resume_s:.2f} s after the restart, {len(reader.frames)} frames in all")


@pytest.mark.timeout(60)
def test_a_frozen_rtsp_server_is_a_stall_after_the_read_timeout_not_a_hang(
        rtsp_server: Callable[..., RtspServer]) -> None:
    server = rtsp_server()
    timeout_s = 1.5
    src = StreamSource(server.url, timeout_s=timeout_s, max_reconnects=20, backoff_s=0.2, max_backoff_s=1.0)
    reader = Reader(src)
    reader.start()
    try:
        reader.wait_for("10 frames", lambda: len(reader.frames) >= 10, 10.0)
        server.send(signal.SIGSTOP)  # the connection stays open, nothing arrives any more
        stall_s = reader.wait_for("the stall report", lambda: any(STALLED in e for e in src.events), 10.0)
        # a reopen against the frozen server must give up after the open timeout too
        reopen_s = reader.wait_for("a second reconnect", lambda: src.reconnects >= 2, 10.0)
        n_frozen = len(reader.frames)
        server.send(signal.SIGCONT)
        resume_s = reader.wait_for("a frame after the thaw", lambda: len(reader.frames) > n_frozen, 15.0)
        reader.wait_for("10 frames after the thaw", lambda: len(reader.frames) >= n_frozen + 10, 5.0)
    finally:
        reader.finish()
    reader.check()
    # nothing closed the connection: only the read timeout can have noticed (a frame interval is 1/15 s)
    assert timeout_s - 0.2 <= stall_s <= timeout_s + 2.0, stall_s
    assert timeout_s - 0.2 <= reopen_s <= timeout_s + 3.0, reopen_s
    _assert_real_frames(reader.frames[n_frozen:])
    print(f"RTSP frozen server: stall reported {stall_s:.2f} s after SIGSTOP (read timeout {timeout_s} s), "
          f"failed reopen {reopen_s:.2f} s later, "
          f"first frame {resume_s:.2f} s after SIGCONT, {src.reconnects} reconnects")
