"""An independent MAVLink client - pymavlink's ``mavutil`` + ``mavwp``, blocking, in a thread - against
both mock vehicles: upload a mission file, download it back, read (and change) the mode.

Nothing of the project runs on the client side: if the mocks only worked with our own links,
these tests would fail.
"""

from __future__ import annotations

import asyncio
from pathlib import Path

import pytest
from pymavlink import mavutil, mavwp

from support import free_udp_port
from groundstation.geo import LEIXOES_LAT, LEIXOES_LON
from groundstation.model import GeoPoint
from groundstation.sim.asv import MockASV

pytestmark = pytest.mark.timeout(60)

ASV_SYSID = 2
WAYPOINTS = [(LEIXOES_LAT + 0.0005 * i, LEIXOES_LON + 0.0004 * (i % 2)) for i in range(1, 6)]


def write_wpl(path: Path, home: tuple[float, float], alt_m: float, frame: int) -> Path:
    """A QGC WPL 110 file as Mission Planner writes it: home first, then the waypoints."""
    lines = ["QGC WPL 110", f"0\t1\t0\t16\t0\t0\t0\t0\t{home[0]:.7f}\t{home[1]:.7f}\t0\t1"]
    for seq, (lat, lon) in enumerate(WAYPOINTS, start=1):
        lines.append(f"{seq}\t0\t{frame}\t16\t0\t0\t0\t0\t{lat:.7f}\t{lon:.7f}\t{alt_m}\t1")
    path.write_text("\n".join(lines) + "\n")
    return path


def mavwp_session(port: int, sysid: int, wpl: Path, new_mode: str) -> dict[str, object]:
    """Upload ``wpl`` with mavwp, download it back, read the mode, switch to ``new_mode``."""
    master = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255, source_component=190)
    try:
        master.wait_heartbeat(timeout=5)
        master.target_system, master.target_component = sysid, 1
        first_mode = master.flightmode
        loader = mavwp.MAVWPLoader(target_system=sysid, target_component=1)
        loader.load(str(wpl))
        ack = _upload(master, loader)
        downloaded = _download(master)
        master.set_mode(new_mode)
        modes = _modes_until(master, new_mode)
        return {"ack": ack, "downloaded": downloaded, "first_mode": first_mode, "modes": modes,
                "vehicle_type": master.field("HEARTBEAT", "type", None)}
    finally:
        master.close()


def _upload(master: mavutil.mavfile, loader: mavwp.MAVWPLoader) -> int:
    master.waypoint_count_send(loader.count())
    while True:
        msg = master.recv_match(type=["MISSION_REQUEST", "MISSION_REQUEST_INT", "MISSION_ACK"],
                                blocking=True, timeout=5)
        assert msg is not None, "the vehicle stopped answering the upload"
        if msg.get_type() == "MISSION_ACK":
            return int(msg.type)
        master.mav.send(loader.wp(msg.seq))


def _download(master: mavutil.mavfile) -> list[tuple[int, int, float, float]]:
    master.waypoint_request_list_send()
    count = master.recv_match(type="MISSION_COUNT", blocking=True, timeout=5).count
    items = []
    for seq in range(count):
        master.waypoint_request_send(seq)
        item = master.recv_match(type=["MISSION_ITEM", "MISSION_ITEM_INT"], blocking=True, timeout=5)
        scale = 1e-7 if item.get_type() == "MISSION_ITEM_INT" else 1.0
        items.append((item.seq, item.command, round(item.x * scale, 6), round(item.y * scale, 6)))
    master.mav.mission_ack_send(master.target_system, 1, mavutil.mavlink.MAV_MISSION_ACCEPTED)
    return items


def _modes_until(master: mavutil.mavfile, wanted: str) -> list[str]:
    modes = []
    for _ in range(30):
        if master.recv_match(type="HEARTBEAT", blocking=True, timeout=2) is not None:
            modes.append(master.flightmode)
            if master.flightmode == wanted:
                break
    return modes


async def test_mavwp_uploads_downloads_and_reads_the_mode_of_the_mock_asv(tmp_path: Path) -> None:
    port = free_udp_port()
    home = GeoPoint(LEIXOES_LAT, LEIXOES_LON)
    wpl = write_wpl(tmp_path / "asv.waypoints", (home.lat_deg, home.lon_deg), 0.0, frame=3)
    async with MockASV(target=("127.0.0.1", port), sysid=ASV_SYSID, home=home) as mock:
        result = await asyncio.to_thread(mavwp_session, port, ASV_SYSID, wpl, "AUTO")
        assert result["ack"] == mavutil.mavlink.MAV_MISSION_ACCEPTED
        assert result["vehicle_type"] == mavutil.mavlink.MAV_TYPE_SURFACE_BOAT
        assert result["first_mode"] == "MANUAL"             # as ArduRover after INITIALISING
        assert result["modes"][-1] == "AUTO" and mock.mode == "AUTO"
        assert mock.mission_positions() == [pytest.approx(p, abs=1e-6) for p in WAYPOINTS]
    downloaded = result["downloaded"]
    assert [d[1] for d in downloaded] == [16] * 6
    assert downloaded[0][2:] == (pytest.approx(home.lat_deg, abs=1e-6), pytest.approx(home.lon_deg, abs=1e-6))
    assert [d[2:] for d in downloaded[1:]] == [(pytest.approx(a, abs=1e-6), pytest.approx(b, abs=1e-6))
                                               for a, b in WAYPOINTS]


async def test_mavwp_uploads_downloads_and_reads_the_mode_of_the_mock_px4(tmp_path: Path) -> None:
    px4 = pytest.importorskip("groundstation.sim.px4")
    from groundstation.sim.world import World

    port = free_udp_port()
    wpl = write_wpl(tmp_path / "uav.waypoints", (LEIXOES_LAT, LEIXOES_LON), 15.0, frame=3)
    async with px4.MockPX4(World(), px4.Px4Config(target=("127.0.0.1", port))) as mock:
        result = await asyncio.to_thread(mavwp_session, port, 1, wpl, "MISSION")
        assert result["ack"] == mavutil.mavlink.MAV_MISSION_ACCEPTED
        assert result["vehicle_type"] == mavutil.mavlink.MAV_TYPE_QUADROTOR
        assert result["modes"][-1] == "MISSION"
        assert len(mock.mission.mission) == 6  # PX4 has no home item: all six are mission items
    assert [d[2:] for d in result["downloaded"][1:]] == [(pytest.approx(a, abs=1e-5), pytest.approx(b, abs=1e-5))
                                                         for a, b in WAYPOINTS]
