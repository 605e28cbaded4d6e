"""The acceptance run of issue #16: a whole ``serve`` operation with ``auto = true`` and both autopilots real.

uav1 is real PX4 v1.16 SITL (instance 0, ``--speed 4``) at ``udpin://0.0.0.0:14540``; asv1 is real
ArduRover 4.5.7 SITL (``--sysid 2 --speed 4 --out udpclient:127.0.0.1:14541``) at
``udpin:0.0.0.0:14541``, with the sprinkler aim on servo 9 and the pump on servo 10. The slick is
``thesis-blob``. The boat's loop is judged from ArduRover's OWN telemetry, taken from its SERIAL1
(``--serial1 udpclient`` to a port of this test), never from the service: every waypoint of the
mission it was given reached (MISSION_ITEM_REACHED), never closer than 5 m to the oil while in
AUTO, and the slick surrounded (one turn round it). These are the fixed ports the issue names; the test holds them
(``operation_kit.the_fixed_ports``) against the other whole operation in ``make test``'s lanes.
"""

from __future__ import annotations

import asyncio
import math
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import pytest
from shapely.geometry import Point

import sitl_support
from groundstation.geo import LocalFrame
from operation_kit import run_operation, scene, serve
from sitl_support import start_ardurover, start_px4
from support import free_udp_port

pytestmark = [pytest.mark.asv, pytest.mark.usefixtures("the_fixed_ports")]

TOKEN = "sitl-asv-operation-token-0123456789"


@dataclass
class BoatTrack:
    """What ArduRover (system 2) sends on its SERIAL1: positions in AUTO, reached items, modes, servo 10."""

    positions: list[tuple[float, float]] = field(default_factory=list)      # lat, lon while armed in AUTO
    reached: list[int] = field(default_factory=list)
    modes: list[tuple[int, bool]] = field(default_factory=list)
    pump: set[int] = field(default_factory=set)
    stop: threading.Event = field(default_factory=threading.Event)

    def listen(self, port: int) -> threading.Thread:
        from pymavlink import mavutil

        conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=254, dialect="ardupilotmega")
        state = {"auto": False}

        def run() -> None:
            try:
                while not self.stop.is_set():
                    msg = conn.recv_match(blocking=True, timeout=0.5)
                    if msg is None or msg.get_srcSystem() != 2:
                        continue
                    kind = msg.get_type()
                    if kind == "HEARTBEAT":
                        mode = (int(msg.custom_mode), bool(msg.base_mode & 128))
                        state["auto"] = mode == (10, True)
                        if not self.modes or self.modes[-1] != mode:
                            self.modes.append(mode)
                    elif kind == "GLOBAL_POSITION_INT" and state["auto"]:
                        self.positions.append((msg.lat * 1e-7, msg.lon * 1e-7))
                    elif kind == "MISSION_ITEM_REACHED" and msg.seq not in self.reached:
                        self.reached.append(int(msg.seq))
                    elif kind == "SERVO_OUTPUT_RAW":
                        self.pump.add(int(msg.servo10_raw))
            finally:
                conn.close()

        thread = threading.Thread(target=run, name="ardurover-serial1", daemon=True)
        thread.start()
        return thread


def winding_turns(points: list[tuple[float, float]], centre: tuple[float, float]) -> float:
    angles = [math.atan2(n - centre[1], e - centre[0]) for e, n in points]
    return abs(sum((b - a + math.pi) % (2 * math.pi) - math.pi for a, b in zip(angles, angles[1:]))) / (2 * math.pi)


@pytest.mark.timeout(1800)    # up to 1200 s waiting for the other whole operation (the lanes), then ~6-9 min
async def test_whole_auto_operation_with_real_px4_and_real_ardurover_flies_the_boats_loop(tmp_path: Path) -> None:
    sc = scene()
    track, track_port = BoatTrack(), free_udp_port()
    listener = track.listen(track_port)
    px4 = start_px4(tmp_path / "px4", sc.uav_home, speed=4.0, instance=0, owner=__name__)
    boat = start_ardurover(tmp_path / "ardurover", sc.asv_home, "udpclient:127.0.0.1:14541", speed=4.0, sysid=2,
                           owner=__name__, extra=("--serial1", f"udpclient:127.0.0.1:{track_port}"))
    service = None
    started = time.monotonic()
    try:
        service = serve(tmp_path, TOKEN, [
            {"vehicle_id": "uav1", "kind": "uav", "url": "udpin://0.0.0.0:14540"},
            {"vehicle_id": "asv1", "kind": "asv", "url": "udpin:0.0.0.0:14541", "sprinkler_aim_channel": 9,
             "pump_channel": 10}])
        run = await run_operation(service, TOKEN, sc.slick_fc, wait_s=480)
        asv_missions = [m for m in run.missions if m["vehicle_id"] == "asv1"]
        flown = run.details[asv_missions[-1]["id"]] if asv_missions else {}
        # the boat's own telemetry: wait until the link has made it safe (HOLD, disarmed) after the loop
        deadline = time.monotonic() + 120
        while not (track.modes and track.modes[-1] == (4, False) and track.reached) and time.monotonic() < deadline:
            await asyncio.sleep(0.5)
        frame = LocalFrame(sc.slick.centroid.y, sc.slick.centroid.x)
        oil = frame.geom_to_enu(sc.slick)
        pts = [tuple(map(float, frame.to_enu(lon, lat))) for lat, lon in track.positions]
        clearance = min(oil.distance(Point(p)) for p in pts) if pts else float("nan")
        turns = winding_turns(pts, (oil.centroid.x, oil.centroid.y)) if pts else 0.0
        print(f"operation {run.op.get('state')} in {time.monotonic() - started:.0f} s; ArduRover reached "
              f"{track.reached}; min clearance {clearance:.1f} m; {turns:.2f} turns; pump {sorted(track.pump)}; "
              f"modes {track.modes[-6:]}")
        assert run.op["state"] == "completed", f"operation {run.op}\n{run.story}\n{service.log_tail(40)}"
        waypoints = flown.get("flown_waypoints") or flown.get("planned_waypoints") or []
        assert waypoints and len(track.reached) >= len(waypoints), (len(waypoints), track.reached)
        assert max(track.reached) <= flown["count"]
        assert clearance >= 5.0
        assert turns >= 0.95
        assert 1900 in track.pump and track.modes[-1] == (4, False)
    finally:
        if service is not None:
            service.stop()
        track.stop.set()
        listener.join(5)
        for pilot in (boat, px4):
            pilot.stop()
            sitl_support.RUNNING.get(__name__, []).remove(pilot)
