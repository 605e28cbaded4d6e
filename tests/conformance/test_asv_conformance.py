"""One conformance suite for the boat, run against the mock ASV and real ArduRover 4.5.7 SITL.

Both targets are processes of their own at ``--speed 4``, system id 2, sending to a UDP port a ground
station here listens on (ArduRover: ``--out udpclient``; the mock: ``groundstation sim --no-uav``).
The probes speak raw MAVLink (pymavlink's codec on a UDP socket) and then drive the project's ASV
link; every assertion is the same for both targets: what the real autopilot does is the reference
(docs/vehicles-asv.md has the table). The tests run in order on one vehicle per target.
"""

from __future__ import annotations

import asyncio
import contextlib
import math
import subprocess
import sys
import time
from collections.abc import AsyncIterator, Iterator
from dataclasses import dataclass
from typing import Any

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

import sitl_support
from groundstation.geo import LocalFrame
from groundstation.links.asv import AsvLink, AsvLinkConfig
from groundstation.model import GeoPoint, MavCmd, MavFrame, Mission, MissionItem
from groundstation.sim.transport import MavlinkEndpoint
from sitl_support import start_ardurover
from support import ROOT, free_udp_port

pytestmark = [pytest.mark.asv, pytest.mark.timeout(240)]

HOME = (41.1770, -8.7150)
FRAME = LocalFrame(*HOME)
SYSID = 2
SPEED = 4.0
AUTO, HOLD, MANUAL = 10, 4, 0


@dataclass
class Boat:
    name: str
    port: int
    stop: Any


def _mock(port: int) -> Iterator[Boat]:
    args = [sys.executable, "-m", "groundstation", "sim", "--no-uav", "--no-camera", "--speed", f"{SPEED:g}",
            "--home", f"{HOME[0]},{HOME[1]}", "--asv-target", f"127.0.0.1:{port}", "--asv-bind", "127.0.0.1:0"]
    proc = subprocess.Popen(args, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        yield Boat("mock", port, proc)
    finally:
        proc.terminate()
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()


def _real(port: int, owner: str, workdir: Any) -> Iterator[Boat]:
    boat = start_ardurover(workdir, HOME, f"udpclient:127.0.0.1:{port}", speed=SPEED, sysid=SYSID, owner=owner)
    try:
        yield Boat("real", port, boat)
    finally:
        boat.stop()
        sitl_support.RUNNING.get(owner, []).remove(boat)


@pytest.fixture(scope="module", params=["mock", pytest.param("real", marks=pytest.mark.sitl)])
def boat(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> Iterator[Boat]:
    port = free_udp_port()
    if request.param == "mock":
        yield from _mock(port)
    else:
        yield from _real(port, request.module.__name__, tmp_path_factory.mktemp("ardurover"))


# ------------------------------------------------------------------ a raw ground station


class Gcs:
    """Our MAVLink endpoint bound to the port the boat sends to; it answers the boat's address."""

    def __init__(self, endpoint: MavlinkEndpoint) -> None:
        self.ep, self.mav = endpoint, endpoint.mav

    async def expect(self, types: str | tuple[str, ...], timeout_s: float = 3.0) -> Any:
        types = (types,) if isinstance(types, str) else types
        deadline = time.monotonic() + timeout_s
        while True:
            msg = await self.ep.recv(max(0.0, deadline - time.monotonic()))
            if msg.get_type() in types and msg.get_srcSystem() == SYSID:
                return msg

    async def collect(self, seconds: float, types: tuple[str, ...] = ()) -> list[Any]:
        out, deadline = [], time.monotonic() + seconds
        with contextlib.suppress(TimeoutError):
            while (left := deadline - time.monotonic()) > 0:
                msg = await self.ep.recv(left)
                if msg.get_srcSystem() == SYSID and (not types or msg.get_type() in types):
                    out.append(msg)
        return out

    def drain(self) -> None:
        while not self.ep._queue.empty():
            self.ep._queue.get_nowait()

    async def command(self, command: int, *params: float, timeout_s: float = 3.0) -> tuple[int | None, list[str]]:
        """COMMAND_LONG; the ACK's result (None: no ACK) and the texts of the next half second."""
        self.drain()
        values = (list(params) + [0.0] * 7)[:7]
        self.mav.command_long_send(SYSID, 1, command, 0, *values)
        result, texts, deadline = None, [], time.monotonic() + timeout_s
        with contextlib.suppress(TimeoutError):
            while (left := deadline - time.monotonic()) > 0:
                msg = await self.expect(("COMMAND_ACK", "STATUSTEXT"), left)
                if msg.get_type() == "STATUSTEXT":
                    texts.append(msg.text)
                elif msg.command == command and result is None:
                    result, deadline = int(msg.result), time.monotonic() + 0.5
        return result, texts

    async def param(self, name: str, timeout_s: float = 2.0) -> float | None:
        self.drain()
        self.mav.param_request_read_send(SYSID, 1, name.encode(), -1)
        with contextlib.suppress(TimeoutError):
            deadline = time.monotonic() + timeout_s
            while (left := deadline - time.monotonic()) > 0:
                msg = await self.expect("PARAM_VALUE", left)
                if msg.param_id == name:
                    return float(msg.param_value)
        return None

    async def upload(self, items: list[tuple[int, int, tuple[float, ...], int, int]]) -> tuple[int, set[str]]:
        """(frame, command, params1-4, x, y) items after a home item; the final ACK and the request types seen."""
        self.drain()
        home = (0, 16, (0.0, 0.0, 0.0, 0.0), round(HOME[0] * 1e7), round(HOME[1] * 1e7))
        wire = [home, *items]
        self.mav.mission_count_send(SYSID, 1, len(wire), 0)
        kinds: set[str] = set()
        while True:
            msg = await self.expect(("MISSION_REQUEST", "MISSION_REQUEST_INT", "MISSION_ACK"), 5.0)
            if msg.get_type() == "MISSION_ACK":
                if msg.type == mav.MAV_MISSION_INVALID_SEQUENCE:
                    continue                 # a duplicate item (a request answered twice under load): goes on
                return int(msg.type), kinds
            kinds.add(msg.get_type())
            frame, command, params, x, y = wire[msg.seq]
            self.mav.mission_item_int_send(SYSID, 1, msg.seq, frame, command, 0, 1, *params, x, y, 0.0, 0)

    async def download(self) -> list[Any]:
        self.drain()
        self.mav.mission_request_list_send(SYSID, 1, 0)
        count = (await self.expect("MISSION_COUNT")).count
        items = []
        for seq in range(count):
            self.mav.mission_request_int_send(SYSID, 1, seq, 0)
            item = await self.expect("MISSION_ITEM_INT")
            while item.seq != seq:
                item = await self.expect("MISSION_ITEM_INT")
            items.append(item)
        self.mav.mission_ack_send(SYSID, 1, 0, 0)
        return items

    async def arm_when_ready(self, timeout_s: float = 90.0) -> list[str]:
        """Arm, retrying while refused (the EKF); returns the texts of the refusals."""
        refusals: list[str] = []
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            result, texts = await self.command(400, 1)
            if result == 0:
                return refusals
            refusals += texts
            await asyncio.sleep(1.0)
        raise AssertionError(f"never armed: {refusals[-5:]}")


@contextlib.asynccontextmanager
async def gcs(boat: Boat) -> AsyncIterator[Gcs]:
    endpoint = await MavlinkEndpoint(system_id=255, component_id=190, bind=("127.0.0.1", boat.port)).open()
    try:
        station = Gcs(endpoint)
        await station.expect("HEARTBEAT", 30.0)
        yield station
    finally:
        endpoint.close()
        await asyncio.sleep(0)


def wp(east_m: float, north_m: float) -> tuple[int, int, tuple[float, ...], int, int]:
    lon, lat = FRAME.to_wgs84(east_m, north_m)
    return (mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, 16, (0.0, 0.0, 0.0, math.nan), round(float(lat) * 1e7),
            round(float(lon) * 1e7))


def servo(channel: int, pwm: int, p3: float = 0.0) -> tuple[int, int, tuple[float, ...], int, int]:
    return (mav.MAV_FRAME_MISSION, 183, (float(channel), float(pwm), p3, 0.0), 0, 0)


MISSION = [wp(0, 40), servo(7, 1900), wp(0, 80), wp(35, 100)]


# ------------------------------------------------------------------ raw MAVLink


async def test_heartbeat_identity_and_armed_state(boat: Boat) -> None:
    async with gcs(boat) as g:
        beats = [await g.expect("HEARTBEAT", 5.0)]
        while beats[-1].custom_mode == 16 and len(beats) < 100:        # INITIALISING (system_status 2) first
            beats.append(await g.expect("HEARTBEAT", 5.0))
        beats.append(await g.expect("HEARTBEAT", 5.0))
    hb = beats[-1]
    assert (hb.type, hb.autopilot) == (mav.MAV_TYPE_SURFACE_BOAT, mav.MAV_AUTOPILOT_ARDUPILOTMEGA)
    assert hb.get_srcComponent() == 1 and all(b.get_msgbuf()[0] == 0xFD for b in beats)     # MAVLink 2
    assert hb.system_status == mav.MAV_STATE_ACTIVE and not hb.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED
    assert hb.custom_mode == MANUAL


async def test_auto_without_a_mission_is_refused_with_the_boats_words(boat: Boat) -> None:
    async with gcs(boat) as g:
        result, texts = await g.command(176, 1, AUTO)
    assert result == mav.MAV_RESULT_FAILED
    assert "No Mission. Can't set AUTO." in texts


async def test_parameters_servo_functions_and_gcs_failsafe(boat: Boat) -> None:
    async with gcs(boat) as g:
        values = {name: await g.param(name) for name in
                  ("SERVO1_FUNCTION", "SERVO3_FUNCTION", "SERVO7_FUNCTION", "FS_GCS_ENABLE", "FS_ACTION", "NO_SUCH_P")}
    assert values == {"SERVO1_FUNCTION": 26.0, "SERVO3_FUNCTION": 70.0, "SERVO7_FUNCTION": 0.0, "FS_GCS_ENABLE": 0.0,
                      "FS_ACTION": 2.0, "NO_SUCH_P": None}


async def test_set_servo_on_a_channel_in_use_is_refused_and_a_free_one_moves(boat: Boat) -> None:
    async with gcs(boat) as g:
        busy = await g.command(183, 1, 1900)
        free = await g.command(183, 7, 1700)
        outputs = await g.collect(2.0, ("SERVO_OUTPUT_RAW",))
    assert busy[0] == mav.MAV_RESULT_FAILED and "ServoRelayEvent: Channel 1 is already in use" in busy[1]
    assert free[0] == mav.MAV_RESULT_ACCEPTED and any(o.servo7_raw == 1700 for o in outputs)


async def test_an_item_with_a_nan_param_is_refused(boat: Boat) -> None:
    async with gcs(boat) as g:
        ack, _ = await g.upload([wp(0, 40), servo(7, 1900, p3=math.nan)])
    assert ack == mav.MAV_MISSION_INVALID_PARAM3


async def test_upload_uses_legacy_requests_and_download_shows_the_boats_home_and_frame_0_do_items(boat: Boat) -> None:
    async with gcs(boat) as g:
        for _ in range(10):                                      # ArduRover stores 0 items for ~1 s after boot
            ack, kinds = await g.upload(MISSION)
            if ack != mav.MAV_MISSION_NO_SPACE:
                break
            await asyncio.sleep(1.0)
        held = await g.download()
    assert ack == mav.MAV_MISSION_ACCEPTED and kinds == {"MISSION_REQUEST"}
    assert len(held) == len(MISSION) + 1
    assert [(i.command, i.frame) for i in held[1:]] == [(16, 3), (183, 0), (16, 3), (16, 3)]
    assert [(i.x, i.y) for i in held[1:] if i.command == 16] == [(x, y) for _, c, _, x, y in MISSION if c == 16]


async def test_auto_while_disarmed_then_arm_runs_the_mission_and_stays_armed_in_auto_at_the_end(boat: Boat) -> None:
    async with gcs(boat) as g:
        assert (await g.command(176, 1, AUTO))[0] == mav.MAV_RESULT_ACCEPTED
        assert (await g.expect("HEARTBEAT")).custom_mode == AUTO
        await g.arm_when_ready()
        reached, currents, texts, deadline = [], set(), [], time.monotonic() + 90
        while "Mission Complete" not in texts and time.monotonic() < deadline:
            msg = await g.expect(("MISSION_ITEM_REACHED", "MISSION_CURRENT", "STATUSTEXT"), 10.0)
            if msg.get_type() == "MISSION_ITEM_REACHED" and msg.seq not in reached:
                reached.append(msg.seq)
            elif msg.get_type() == "MISSION_CURRENT":
                currents.add(msg.seq)
            elif msg.get_type() == "STATUSTEXT":
                texts.append(msg.text)
        after = await g.collect(2.0, ("HEARTBEAT", "MISSION_CURRENT"))
        hold = await g.command(176, 1, HOLD)
        disarm = await g.command(400, 0)
    assert "Mission Complete" in texts
    assert reached == [1, 3, 4]                  # NAV items only: no MISSION_ITEM_REACHED for the DO item (2)
    assert 2 not in currents                      # the DO item runs at once and is never current
    beats = [m for m in after if m.get_type() == "HEARTBEAT"]
    assert beats and all(b.custom_mode == AUTO and b.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED for b in beats)
    assert any(m.mission_state == mav.MISSION_STATE_COMPLETE for m in after if m.get_type() == "MISSION_CURRENT")
    assert hold[0] == disarm[0] == mav.MAV_RESULT_ACCEPTED


async def test_set_mode_message_is_acked_with_its_message_id(boat: Boat) -> None:
    async with gcs(boat) as g:
        g.drain()
        g.mav.set_mode_send(SYSID, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, MANUAL)
        ack = await g.expect("COMMAND_ACK")
    assert (ack.command, ack.result) == (mav.MAVLINK_MSG_ID_SET_MODE, mav.MAV_RESULT_ACCEPTED)


async def test_setup_signing_turns_signing_on_and_a_zero_key_off(boat: Boat) -> None:
    """On the port the GCS uses first (SERIAL0) ArduRover keeps taking unsigned packets, so the zero key gets in."""
    def signed(msg: Any) -> bool:
        return bool(msg.get_msgbuf()[2] & mav.MAVLINK_IFLAG_SIGNED)

    async def next_beat(g: Gcs, want_signed: bool) -> Any:
        deadline = time.monotonic() + 10
        beat = await g.expect("HEARTBEAT", 5.0)
        while signed(beat) != want_signed and time.monotonic() < deadline:
            beat = await g.expect("HEARTBEAT", 5.0)
        return beat

    async with gcs(boat) as g:
        g.mav.send(mav.MAVLink_setup_signing_message(SYSID, 1, list(range(32)), 0))
        on = await next_beat(g, True)
        g.mav.send(mav.MAVLink_setup_signing_message(SYSID, 1, [0] * 32, 0))
        off = await next_beat(g, False)
    assert signed(on) and not signed(off)


# ------------------------------------------------------------------ through the link


async def test_the_link_flies_a_mission_and_makes_the_boat_safe_at_the_end(boat: Boat) -> None:
    items = []
    for east, north in ((0, 40), (35, 70), (0, 100)):
        lon, lat = FRAME.to_wgs84(east, north)
        items.append(MissionItem(int(MavCmd.NAV_WAYPOINT), int(MavFrame.GLOBAL_RELATIVE_ALT), 0, 0, 0, math.nan,
                                 float(lat), float(lon), 0.0))
    items.insert(1, MissionItem(int(MavCmd.DO_SET_SERVO), int(MavFrame.MISSION), 9.0, 1900.0, math.nan))
    items.append(MissionItem(int(MavCmd.DO_SET_SERVO), int(MavFrame.MISSION), 9.0, 1500.0))
    items.append(MissionItem(int(MavCmd.DO_SET_SERVO), int(MavFrame.MISSION), 10.0, 1100.0))
    mission = Mission("asv1", "asv", GeoPoint(*HOME), tuple(items))
    link = AsvLink("asv1", AsvLinkConfig(listen=("127.0.0.1", boat.port), command_timeout_s=1.0, arm_wait_s=90))
    try:
        await link.connect(timeout_s=30)
        await link.upload_mission(mission)                     # verified by download (NaN sent as 0, frame 0)
        await link.start_mission()
        await asyncio.wait_for(link.finished.wait(), 120)
        deadline = time.monotonic() + 10
        while (link.snapshot.armed or link.snapshot.mode != "HOLD") and time.monotonic() < deadline:
            await asyncio.sleep(0.1)
        failsafe, progress, snapshot = link.gcs_failsafe, link.progress, link.snapshot
    finally:
        await link.close()
    assert failsafe is not None and failsafe.off
    assert progress.reached == [1, 3, 4] and progress.complete
    assert progress.trailing_servos == ((9, 1500), (10, 1100))
    assert (snapshot.mode, snapshot.armed) == ("HOLD", False)
    assert "HOLD and disarmed" in link.finish_note
