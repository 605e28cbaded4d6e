"""The acceptance run of issue #11: a whole ``serve`` operation with ``auto = true`` on real PX4 v1.16 SITL.

uav1 is real PX4 (instance 0, ``--speed 4``, home 200 m south of the slick) at ``udpin://0.0.0.0:14540``;
asv1 is the project's mock ASV (``groundstation sim --no-uav --speed 4``) sending to 14541, at
``udpin:0.0.0.0:14541``. The slick ``thesis-blob`` is posted to ``POST /api/spills``, then
``POST /api/operation/plan``. Judged from PX4's OWN telemetry on its ground-station port 14550
(pymavlink, system id 1), never from the service: one arm..disarm flight per planned UAV sortie, and
the track flown at spray height covers >= 95 % of the slick under the plan's footprint model
(strips of the plan's swath width along the flown track, :mod:`groundstation.planning.metrics`).
These are the fixed ports the issue names: nothing else may use instance 0 / 14540 / 14541 / 14550, and the
test holds them (``operation_kit.the_fixed_ports``) against the other whole operation in ``make test``'s lanes.
"""

from __future__ import annotations

import json
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from operation_kit import M_PER_DEG, run_operation, scene, serve
from service_kit import wait_for
from sitl_support import start_px4
from support import ROOT, free_udp_port

from groundstation.geo import LocalFrame
from groundstation.planning.metrics import covered_area_m2, sprayed_union, strip_polygons

pytestmark = [pytest.mark.usefixtures("the_fixed_ports")]

TOKEN = "sitl-operation-token-0123456789"


@dataclass
class GcsTrack:
    """What PX4 (system 1) sends to its ground-station port: arming and position, with their times."""

    armed: list[tuple[float, bool]] = field(default_factory=list)
    positions: list[tuple[float, float, float, float]] = field(default_factory=list)   # t, lat, lon, rel alt m
    stop: threading.Event = field(default_factory=threading.Event)

    def listen(self, port: int = 14550, sysid: int = 1) -> threading.Thread:
        from pymavlink import mavutil

        conn = mavutil.mavlink_connection(f"udpin:0.0.0.0:{port}", source_system=255, dialect="common")

        def run() -> None:
            try:
                while not self.stop.is_set():
                    msg = conn.recv_match(type=["HEARTBEAT", "GLOBAL_POSITION_INT"], blocking=True, timeout=0.5)
                    if msg is None or msg.get_srcSystem() != sysid or msg.get_srcComponent() != 1:
                        continue
                    now = time.monotonic()
                    if msg.get_type() == "HEARTBEAT":
                        armed = bool(msg.base_mode & mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
                        if not self.armed or self.armed[-1][1] != armed:
                            self.armed.append((now, armed))
                    else:
                        self.positions.append((now, msg.lat * 1e-7, msg.lon * 1e-7, msg.relative_alt / 1000.0))
            finally:
                conn.close()

        thread = threading.Thread(target=run, name="gcs-14550", daemon=True)
        thread.start()
        return thread

    def flights(self, min_alt_m: float = 2.0) -> list[tuple[float, float]]:
        """(armed at, disarmed at) of every arm..disarm that climbed above ``min_alt_m``."""
        spans, since = [], None
        for t, armed in self.armed:
            if armed and since is None:
                since = t
            elif not armed and since is not None:
                spans.append((since, t))
                since = None
        return [(a, b) for a, b in spans
                if any(a <= t <= b and alt > min_alt_m for t, _, _, alt in self.positions)]


def flown_coverage(track: GcsTrack, slick_wgs: Any, swath_m: float, spray_alt_m: float,
                   alt_tol_m: float = 1.5, max_step_m: float = 25.0, min_step_m: float = 2.0) -> float:
    """Share of the slick under strips of the plan's swath along the track flown at spray height (the track
    thinned to points ``min_step_m`` apart: PX4 sends tens of positions a second)."""
    frame = LocalFrame(slick_wgs.centroid.y, slick_wgs.centroid.x)
    oil = frame.geom_to_enu(slick_wgs)
    pts = np.array([(lat, lon) for _, lat, lon, alt in track.positions if abs(alt - spray_alt_m) <= alt_tol_m])
    if len(pts) < 2:
        return 0.0
    e, n = frame.to_enu(pts[:, 1], pts[:, 0])
    xy = _thinned(np.column_stack([e, n]), min_step_m)
    starts, ends = xy[:-1], xy[1:]
    step = np.hypot(*(ends - starts).T)
    keep = (step > 0.01) & (step < max_step_m)          # no strip across a gap (another sortie, a dropout)
    strips = strip_polygons(starts[keep], ends[keep], swath_m)
    return covered_area_m2(oil, sprayed_union(strips)) / oil.area


def _thinned(xy: np.ndarray, min_step_m: float) -> np.ndarray:
    kept = [xy[0]]
    for p in xy[1:]:
        if np.hypot(*(p - kept[-1])) >= min_step_m:
            kept.append(p)
    return np.array(kept)


@pytest.mark.timeout(1500)  # measured: 6 min 16 s at load 5 on 2 cores; over 9 min at load 17-21; links may take 5 min
async def test_whole_auto_operation_on_real_px4_flies_every_sortie_and_covers_the_slick(tmp_path: Path) -> None:
    sc = scene()
    track = GcsTrack()
    listener = track.listen(14550, sysid=1)
    px4 = start_px4(tmp_path / "px4", sc.uav_home, speed=4.0, instance=0, owner=__name__)
    asv = subprocess.Popen(
        [sys.executable, "-m", "groundstation", "sim", "--no-uav", "--no-camera", "--speed", "4",
         "--home", f"{sc.asv_home[0]:.7f},{sc.asv_home[1]:.7f}", "--asv-target", "127.0.0.1:14541",
         "--asv-bind", f"127.0.0.1:{free_udp_port()}"],
        cwd=ROOT, stdout=open(tmp_path / "asv.log", "wb"), stderr=subprocess.STDOUT)
    service = None
    started = time.monotonic()
    try:
        service = serve(tmp_path, TOKEN, [
            {"vehicle_id": "uav1", "kind": "uav", "url": "udpin://0.0.0.0:14540"},
            {"vehicle_id": "asv1", "kind": "asv", "url": "udpin:0.0.0.0:14541"}])
        run = await run_operation(service, TOKEN, sc.slick_fc, wait_s=660)
        assert run.op["state"] == "completed", f"operation {run.op}\n{run.story}\n{service.log_tail(40)}"
        uav = run.plan["report"]["uav"][0]
        launch = run.plan["report"]["launch_points"]["uav1"]
        assert launch["source"] == "vehicle home"
        assert abs(launch["lat_deg"] - sc.uav_home[0]) * M_PER_DEG < 5.0        # PX4's own home, in WGS84
        assert {m["status"] for m in run.missions} == {"completed"}
        assert len([m for m in run.missions if m["vehicle_id"] == "uav1"]) == uav["sorties"]
        await wait_for(lambda: track.flights() and not track.armed[-1][1], 60, 0.5)   # the last one landed
        flights = track.flights()
        assert len(flights) == uav["sorties"], (flights, track.armed)
        (tmp_path / "gcs-track.json").write_text(json.dumps({"armed": track.armed, "positions": track.positions}))
        spray_alt = float(run.plan["params"]["spray_height_m"])
        coverage = flown_coverage(track, sc.slick, float(uav["swath_width_m"]), spray_alt)
        wall = time.monotonic() - started
        print(f"real PX4: {len(flights)} flights for {uav['sorties']} sorties, flown coverage {coverage:.4f}, "
              f"operation wall time {wall:.0f} s")
        assert coverage >= 0.95, coverage
    finally:
        if service is not None:
            service.stop()
        asv.terminate()
        try:
            asv.wait(10)
        except subprocess.TimeoutExpired:
            asv.kill()
        px4.stop()
        track.stop.set()
        listener.join(5)
