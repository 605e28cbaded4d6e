"""Two targets for one set of probes: the project's mock PX4 (``groundstation sim --no-asv``) and real PX4 v1.16 SITL.

Both run as processes of their own at ``--speed 4``, home ``SITL_HOME``, and send their API link to a UDP
port the probes listen on (``udpin:0.0.0.0:PORT``), as PX4 SITL does; the "real" target is marked
``sitl`` and skips only where ../shared/px4-sitl is absent. A ground station listens from before the
start, with its heartbeat, so the texts the vehicle sends while it starts are kept (``startup_texts``).
"""

from __future__ import annotations

import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

import sitl_support
from probes import Gcs, mav
from targets import SITL_HOME, SPEED, StartupListener, Target
from sitl_support import PX4_INSTANCES, claim_instance, start_px4
from support import ROOT, free_udp_port



def _start_mock(port: int) -> subprocess.Popen[bytes]:
    args = [sys.executable, "-m", "groundstation", "sim", "--no-asv", "--no-camera", "--speed", f"{SPEED:g}",
            "--home", f"{SITL_HOME[0]},{SITL_HOME[1]}", "--uav-target", f"127.0.0.1:{port}",
            "--uav-bind", "127.0.0.1:0"]
    return subprocess.Popen(args, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)


@pytest.fixture(scope="module", params=["mock", pytest.param("real", marks=pytest.mark.sitl)])
def target(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> Iterator[Target]:
    if request.param == "mock":
        yield from _mock_target()
    else:
        yield from _real_target(request.module.__name__, tmp_path_factory.mktemp("px4"))


def _mock_target() -> Iterator[Target]:
    port = free_udp_port()
    listener = StartupListener(port, 1)
    proc = _start_mock(port)
    try:
        deadline = time.monotonic() + 30.0
        while listener.gcs.last_hb is None:
            if proc.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError(f"the mock PX4 did not start: {proc.stderr.read().decode() if proc.stderr else ''}")
            time.sleep(0.1)
        texts = listener.stop(settle_s=3.0)
        _until_answering(port, 1)
        yield Target("mock", port, 1, startup_texts=texts)
    finally:
        if listener._thread.is_alive():
            listener.stop(0.0)
        proc.terminate()
        try:
            proc.wait(10.0)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(5.0)


def _real_target(owner: str, workdir: Path) -> Iterator[Target]:
    if not (sitl_support.PX4_DIR / "run-px4").exists():
        pytest.skip(f"real PX4 SITL not found at {sitl_support.PX4_DIR} (checkout without ../shared)")
    claim = claim_instance("px4", PX4_INSTANCES, port_of=lambda i: 14540 + i)
    port, sysid = 14540 + claim.instance, 1 + claim.instance
    listener = StartupListener(port, sysid)
    px4 = None
    try:
        px4 = start_px4(workdir, SITL_HOME, speed=SPEED, instance=claim.instance, owner=owner)
        texts = listener.stop(settle_s=3.0)
        _until_answering(port, sysid)
        yield Target("real", port, sysid, startup_texts=texts)
    finally:
        if listener._thread.is_alive():
            listener.stop(0.0)
        if px4 is not None:
            px4.stop()
            sitl_support.RUNNING.get(owner, []).remove(px4)
        claim.release()


def _until_answering(port: int, sysid: int) -> None:
    station = Gcs(port, sysid)
    try:
        station.wait_heartbeat(60.0)
        station.wait_answering()
    finally:
        station.close()


@pytest.fixture
def gcs(target: Target) -> Iterator[Gcs]:
    """A raw ground station on the target, left with the vehicle disarmed, on the ground, in Hold, no mission."""
    station = target.gcs()
    try:
        station.quiet()
        yield station
        if station.armed:
            station.command(mav.MAV_CMD_NAV_LAND)
        station.wait_until(lambda: not station.armed, 120.0, "disarmed")
        station.clear()
        station.set_mode("LOITER")
        station.restore_rates()
    finally:
        station.close()
