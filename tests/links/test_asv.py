"""The ASV link against the mock ArduPilot boat, over real loopback UDP (no mocks of our own code)."""

from __future__ import annotations

import asyncio
import contextlib
import math
import time
from collections.abc import AsyncIterator

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from shapely.geometry import LineString

from groundstation.errors import CommandDenied, LinkTimeout, MissionRejected, SpacingError
from groundstation.geo import LocalFrame
from groundstation.links.asv import (AsvLink, AsvLinkConfig, LinkState, RetransmitTimer, TransferState, same_item,
                                     short_legs)
from groundstation.links.asv_transfer import STRAY_ERRORS
from groundstation.links.base import VehicleLink
from groundstation.model import BorderPlan, GeoPoint, MavCmd, MavFrame, Mission, MissionItem, Waypoint
from groundstation.planning.missions import SprinklerServo, asv_mission
from groundstation.protocol.mission_items import item_to_wire
from groundstation.sim.asv import AsvFaults, MockASV
from groundstation.sim.transport import LinkFaults

pytestmark = pytest.mark.timeout(60)

HOME = GeoPoint(41.1790, -8.7150)
FRAME = LocalFrame(HOME.lat_deg, HOME.lon_deg)
KEY = bytes(range(32))


def waypoint(east_m: float, north_m: float) -> MissionItem:
    lon, lat = FRAME.to_wgs84(east_m, north_m)
    return MissionItem(int(MavCmd.NAV_WAYPOINT), int(MavFrame.GLOBAL_RELATIVE_ALT), 0.0, 0.0, 0.0, math.nan,
                       float(lat), float(lon), 0.0)


def grid_mission(n: int, spacing_m: float = 40.0, offset_m: float = 0.0) -> Mission:
    """n waypoints on a lawn-mower grid, 10 a row, ``spacing_m`` apart."""
    items = []
    for i in range(n):
        row, col = divmod(i, 10)
        col = col if row % 2 == 0 else 9 - col
        items.append(waypoint(col * spacing_m + offset_m, row * spacing_m))
    return Mission("asv1", "asv", HOME, tuple(items))


def loop_mission(radius_m: float = 60.0, n: int = 6) -> Mission:
    items = [waypoint(radius_m * math.sin(2 * math.pi * k / n), radius_m * math.cos(2 * math.pi * k / n) + 80)
             for k in range(n)]
    return Mission("asv1", "asv", HOME, tuple(items))


def held_items(mock: MockASV) -> list[tuple[int, int, int]]:
    return [(m.command, m.x, m.y) for m in mock.mission]


def expected_items(mission: Mission) -> list[tuple[int, int, int]]:
    return [(i.command, round(i.lat_deg * 1e7), round(i.lon_deg * 1e7)) for i in mission.items]


@contextlib.asynccontextmanager
async def boat(config: AsvLinkConfig | None = None, connect: bool = True,
               **mock_args: object) -> AsyncIterator[tuple[AsvLink, MockASV]]:
    """A link on a free port and a mock boat sending to it."""
    link = AsvLink("asv1", config or AsvLinkConfig(listen=("127.0.0.1", 0)))
    address = await link.open()
    mock = MockASV(target=address, home=HOME, **mock_args)  # type: ignore[arg-type]
    await mock.start()
    try:
        if connect:
            await link.connect(timeout_s=5)
        yield link, mock
    finally:
        await link.close()
        await mock.stop()


def config(**overrides: object) -> AsvLinkConfig:
    return AsvLinkConfig(listen=("127.0.0.1", 0), **overrides)  # type: ignore[arg-type]


async def test_link_implements_the_vehicle_link_seam() -> None:
    async with boat() as (link, mock):
        assert isinstance(link, VehicleLink)
        assert link.state is LinkState.CONNECTED
        assert link.target_system == mock.sysid


async def test_upload_then_download_round_trip() -> None:
    mission = grid_mission(12)
    async with boat() as (link, mock):
        await link.upload_mission(mission)
        assert held_items(mock) == expected_items(mission)
        back = await link.download_mission()
    assert len(back.items) == len(mission.items)
    assert all(same_item(a, b) for a, b in zip(mission.items, back.items))
    assert back.home.lat_deg == pytest.approx(HOME.lat_deg, abs=1e-7)


async def test_100_waypoints_with_20_percent_loss_each_way_within_10_s() -> None:
    mission = grid_mission(100)
    faults = LinkFaults(loss_out_pct=20, loss_in_pct=20, seed=4)
    async with boat(link_faults=faults) as (link, mock):
        start = time.monotonic()
        await link.upload_mission(mission)
        elapsed = time.monotonic() - start
        counters = mock.endpoint.counters
    assert elapsed < 10.0
    assert held_items(mock) == expected_items(mission)
    assert counters.lost_in > 20 and counters.lost_out > 20  # the loss really happened both ways


async def test_clear_mission_and_mission_count_in_telemetry() -> None:
    async with boat(telemetry_hz=20.0) as (link, mock):
        await link.upload_mission(grid_mission(7))
        assert link.snapshot.mission_count == 7
        await link.clear_mission()
        assert mock.mission == []
        await asyncio.sleep(1.2)                   # one MISSION_CURRENT (1 Hz) later
        assert link.snapshot.mission_count == 0


async def test_link_can_call_out_to_a_vehicle_that_waits_for_its_gcs() -> None:
    mock = await MockASV(target=None, home=HOME).start()   # sends nothing until it hears a GCS
    link = AsvLink("asv1", config(remote=mock.address))
    try:
        await link.connect(timeout_s=3)
        await link.upload_mission(grid_mission(3))
        assert len(mock.mission) == 3
    finally:
        await link.close()
        await mock.stop()


async def test_spacing_is_checked_before_anything_is_sent() -> None:
    items = list(grid_mission(6).items)
    items.insert(3, waypoint(85.0, 3.0))       # 5.8 m after item 3 (80, 0)
    mission = Mission("asv1", "asv", HOME, tuple(items))
    async with boat() as (link, mock):
        with pytest.raises(SpacingError) as err:
            await link.upload_mission(mission)
        await asyncio.sleep(0.1)
        assert mock.endpoint.counters.received_by_type["MISSION_COUNT"] == 0
    assert err.value.legs[0][:2] == (3, 4)  # type: ignore[attr-defined]
    assert "3->4" in str(err.value) and "30 m" in str(err.value)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.floats(-500, 500), st.floats(-500, 500)), min_size=2, max_size=12),
       st.floats(1.0, 80.0))
def test_short_legs_are_exactly_the_consecutive_pairs_below_the_spacing(points: list[tuple[float, float]],
                                                                        spacing_m: float) -> None:
    items = tuple(waypoint(e, n) for e, n in points)
    legs = short_legs(items, spacing_m)
    flagged = {(a, b) for a, b, _ in legs}
    for k in range(1, len(points)):
        metres = math.dist(points[k - 1], points[k])
        if abs(metres - spacing_m) > 0.01:          # the ENU plane vs the geodesic: millimetres apart
            assert ((k, k + 1) in flagged) == (metres < spacing_m)
    assert all(d < spacing_m for _, _, d in legs)


def test_spacing_skips_do_items_between_waypoints() -> None:
    servo = MissionItem(int(MavCmd.DO_SET_SERVO), int(MavFrame.MISSION), 9, 1500)
    items = (waypoint(0, 0), servo, waypoint(0, 40), servo, waypoint(0, 45))
    assert [(a, b) for a, b, _ in short_legs(items, 30.0)] == [(3, 5)]


def test_retransmit_timer_follows_the_round_trip_and_backs_off() -> None:
    timer = RetransmitTimer(0.25, 0.02, 1.5)
    assert timer.rto_s == 0.25
    for _ in range(20):
        timer.sample(0.1)
    assert timer.rto_s == pytest.approx(0.1, abs=0.02)
    timer.backoff()
    timer.backoff()
    assert timer.rto_s == pytest.approx(0.1 * 2.25, abs=0.03)
    timer.progress()
    assert timer.rto_s == pytest.approx(0.1, abs=0.02)
    for _ in range(200):
        timer.sample(0.0001)
    assert timer.rto_s == 0.02          # loopback: the floor


async def test_upload_adapts_to_a_slow_link() -> None:
    mission = grid_mission(8)
    async with boat(link_faults=LinkFaults(latency_s=0.06, loss_in_pct=10, loss_out_pct=10, seed=3)) as (link, mock):
        await link.upload_mission(mission)
        assert held_items(mock) == expected_items(mission)
        assert link._rto.rto_s >= 0.12     # two 60 ms legs measured, not the 20 ms floor


async def test_a_stray_item_after_an_upload_does_not_fail_the_next_download() -> None:
    """ArduPilot (and the mock) answer a mission item outside an upload with MISSION_ACK ERROR. On a slow link
    the upload's last item can go out again just before its ACK arrives, and the answer to that copy reaches the
    verifying download: it is no refusal of the download (seen once under load: test_upload_adapts_to_a_slow_link
    failed with "rejected the mission download (mission count): ERROR")."""
    mission = grid_mission(4)
    async with boat() as (link, mock):
        await link.upload_mission(mission)
        link._send(item_to_wire(mission.items[-1], len(mission.items), link._target()))     # the stray copy
        back = await link.download_mission()
        assert held_items(mock) == expected_items(mission)
    assert len(back.items) == len(mission.items)
    assert all(same_item(a, b) for a, b in zip(mission.items, back.items))


async def test_a_download_the_vehicle_keeps_refusing_is_still_refused() -> None:
    """The stray-copy allowance is bounded: ERROR answered to every request ends the download as refused."""
    mission = grid_mission(3)
    async with boat() as (link, mock):
        await link.upload_mission(mission)
        for _ in range(STRAY_ERRORS + 1):
            link._send(item_to_wire(mission.items[-1], len(mission.items), link._target()))
        with pytest.raises(MissionRejected, match="download"):
            await link.download_mission()


async def test_the_planners_asv_mission_runs_on_the_mock_with_the_sprinkler_aim() -> None:
    waypoints = tuple(Waypoint(x, y, spray_on=True, aim_deg=aim)
                      for x, y, aim in ((0, 60, 90.0), (50, 100, 90.0), (0, 140, -90.0)))
    plan = BorderPlan("asv1", "offset", waypoints, LineString([(w.east_m, w.north_m) for w in waypoints]), True)
    mission = asv_mission(plan, FRAME, HOME, sprinkler_servo=SprinklerServo(9))
    async with boat(speed_factor=40.0) as (link, mock):
        await link.upload_mission(mission)
        await link.start_mission()
        aims = []
        while not mock.mission_complete:
            aims.append(round(mock.aim_deg))
            await asyncio.sleep(0.01)
    assert mock.reached == [n for n, item in enumerate(mission.items, start=1) if item.command == MavCmd.NAV_WAYPOINT]
    # ArduPilot runs the DO items after waypoint k when k is reached: the aim holds for the leg from k
    assert aims[0] == 0 and 90 in aims and round(mock.aim_deg) == -90


async def test_spacing_is_configurable() -> None:
    mission = grid_mission(5, spacing_m=20.0)
    async with boat(config(min_wp_spacing_m=15.0)) as (link, mock):
        await link.upload_mission(mission)
        assert len(mock.mission) == 5


async def test_cut_link_fails_within_its_timeout_and_keeps_the_previous_mission() -> None:
    first, second = grid_mission(10), grid_mission(10, offset_m=500.0)
    async with boat(config(transfer_timeout_s=1.0)) as (link, mock):
        await link.upload_mission(first)
        mock.drop_link(30.0)
        start = time.monotonic()
        with pytest.raises(LinkTimeout) as err:
            await link.upload_mission(second)
        elapsed = time.monotonic() - start
        mock.endpoint.restore_link()
        assert held_items(mock) == expected_items(first)
    assert elapsed < 2.0
    assert "stopped answering" in str(err.value) and "retry" in str(err.value)
    assert link.transfer_state is TransferState.FAILED


async def test_link_lost_mid_upload_is_a_timeout_and_never_a_partial_mission() -> None:
    first, second = grid_mission(10), grid_mission(200, offset_m=500.0)
    async with boat(config(transfer_timeout_s=1.0), link_faults=LinkFaults(latency_s=0.002)) as (link, mock):
        await link.upload_mission(first)
        upload = asyncio.create_task(link.upload_mission(second))
        while mock._rx is None or mock._rx.next_seq < 20:
            await asyncio.sleep(0.001)
        mock.drop_link(30.0)
        with pytest.raises(LinkTimeout):
            await upload
        assert held_items(mock) == expected_items(first)


async def test_mission_rejected_no_space_carries_the_vehicle_reason() -> None:
    async with boat(max_items=50) as (link, mock):
        await link.upload_mission(grid_mission(10))
        with pytest.raises(MissionRejected) as err:
            await link.upload_mission(grid_mission(60, offset_m=500.0))
        assert len(mock.mission) == 10
    assert err.value.result == "NO_SPACE"
    assert "NO_SPACE" in str(err.value) and "split the mission" in str(err.value)


async def test_mission_denied_by_fault() -> None:
    faults = AsvFaults(mission_reject="DENIED")
    async with boat(faults=faults) as (link, mock):
        with pytest.raises(MissionRejected) as err:
            await link.upload_mission(grid_mission(5))
        assert mock.mission == []
    assert err.value.result == "DENIED"


@pytest.mark.parametrize("refused_seq", [5, 10])   # 10: the last item, whose answer is the final ACK
async def test_item_refused_mid_upload_leaves_the_previous_mission(refused_seq: int) -> None:
    first = grid_mission(10)
    async with boat() as (link, mock):
        await link.upload_mission(first)
        mock.faults.reject_item_seq = refused_seq
        with pytest.raises(MissionRejected) as err:
            await link.upload_mission(grid_mission(10, offset_m=500.0))
        assert held_items(mock) == expected_items(first)
    assert err.value.result == "ERROR"
    assert link.transfer_state is TransferState.FAILED


async def test_unsupported_item_is_rejected() -> None:
    bad = MissionItem(31000, int(MavFrame.MISSION), 0, 0, 0, 0, 0, 0, 0)
    mission = Mission("asv1", "asv", HOME, grid_mission(3).items + (bad,))
    async with boat() as (link, _):
        with pytest.raises(MissionRejected) as err:
            await link.upload_mission(mission)
    assert err.value.result == "UNSUPPORTED"


async def test_legacy_mission_request_is_answered_with_mission_item_int() -> None:
    mission = grid_mission(8)
    async with boat(legacy_requests=True) as (link, mock):
        await link.upload_mission(mission)
        assert held_items(mock) == expected_items(mission)
        assert set(mock.received_item_types) == {"MISSION_ITEM_INT"}


async def test_denied_arm_is_a_typed_error_with_the_vehicle_reason() -> None:
    faults = AsvFaults(deny_commands={int(MavCmd.COMPONENT_ARM_DISARM): "DENIED"},
                       deny_reason="PreArm: Hardware safety switch")
    async with boat(faults=faults) as (link, mock):
        with pytest.raises(CommandDenied) as err:
            await link.arm()
        assert not mock.armed
    assert err.value.result == "DENIED"
    assert "Hardware safety switch" in str(err.value)


async def test_gps_loss_refuses_arming_with_the_prearm_text() -> None:
    async with boat(faults=AsvFaults(gps_lost=True)) as (link, _):
        with pytest.raises(CommandDenied) as err:
            await link.arm()
    assert err.value.result == "FAILED" and "GPS" in str(err.value)


async def test_unanswered_command_times_out() -> None:
    faults = AsvFaults(ignore_commands={int(MavCmd.COMPONENT_ARM_DISARM)})
    async with boat(config(command_timeout_s=0.1, command_retries=2), faults=faults) as (link, _):
        start = time.monotonic()
        with pytest.raises(LinkTimeout) as err:
            await link.arm()
    assert time.monotonic() - start < 1.0
    assert "did not answer COMPONENT_ARM_DISARM" in str(err.value)


async def test_start_pause_resume_rtl_and_abort_change_the_vehicle_mode() -> None:
    async with boat(speed_factor=20.0) as (link, mock):
        await link.upload_mission(loop_mission())
        await link.start_mission()
        assert (mock.mode, mock.armed) == ("AUTO", True)
        await link.pause()
        assert mock.mode == "HOLD"
        await link.resume()
        assert mock.mode == "AUTO"
        await link.return_to_launch()
        assert mock.mode == "RTL"
        await link.abort()
        assert mock.mode == "HOLD"


async def test_mission_runs_and_telemetry_follows_it() -> None:
    mission = loop_mission(radius_m=40.0, n=4)
    async with boat(speed_factor=40.0, telemetry_hz=20.0) as (link, mock):
        await link.upload_mission(mission)
        await link.start_mission()
        seen: set[int] = set()
        async def watch() -> None:
            async for state in link.states():
                seen.add(state.mission_current)
                if mock.mission_complete and state.mode == "AUTO":
                    return
        await asyncio.wait_for(watch(), 30)
        state = link.snapshot
    assert mock.reached == [1, 2, 3, 4]
    assert {1, 2, 3, 4} <= seen
    assert state.armed and state.link_ok and state.kind == "asv"
    assert math.isfinite(state.lat_deg) and abs(state.lat_deg - HOME.lat_deg) < 0.01


async def test_link_reports_lost_heartbeat() -> None:
    async with boat(config(heartbeat_timeout_s=0.4)) as (link, mock):
        mock.drop_link(5.0)
        await asyncio.sleep(1.0)
        assert link.state is LinkState.LOST
        assert not link.snapshot.link_ok
        mock.endpoint.restore_link()
        await asyncio.sleep(1.3)
        assert link.state is LinkState.CONNECTED


async def test_connect_without_a_vehicle_times_out_clearly() -> None:
    link = AsvLink("asv1", config())
    try:
        with pytest.raises(LinkTimeout) as err:
            await link.connect(timeout_s=0.3)
    finally:
        await link.close()
    assert "no heartbeat" in str(err.value)


def test_signing_key_must_be_32_bytes() -> None:
    with pytest.raises(Exception, match="32 bytes"):
        AsvLinkConfig(signing_key=b"short")


async def test_vehicle_says_gives_the_boats_latest_warning() -> None:
    faults = AsvFaults(deny_commands={int(MavCmd.COMPONENT_ARM_DISARM): "DENIED"}, deny_reason="PreArm: Safety switch")
    async with boat(faults=faults) as (link, _):
        with pytest.raises(CommandDenied):
            await link.arm()
        assert link.vehicle_says() == "PreArm: Safety switch"


async def test_a_finished_loop_reads_as_the_last_item_and_ends_held_and_disarmed() -> None:
    """ArduRover never makes the DO items after the last waypoint current: the link reports the count at the end."""
    servo = MissionItem(int(MavCmd.DO_SET_SERVO), int(MavFrame.MISSION), 10, 1100)
    aim = MissionItem(int(MavCmd.DO_SET_SERVO), int(MavFrame.MISSION), 9, 1500)
    mission = Mission("asv1", "asv", HOME, loop_mission(radius_m=40.0, n=3).items + (aim, servo))
    async with boat(speed_factor=40.0) as (link, mock):
        await link.upload_mission(mission)
        await link.start_mission()
        await asyncio.wait_for(link.finished.wait(), 30)
        counts = link.snapshot.mission_current
        await asyncio.sleep(0.2)
        assert (mock.mode, mock.armed) == ("HOLD", False)
        assert mock.servos[10] == 1100 and mock.servos[9] == 1500      # the second one sent by the link
    assert counts == len(mission.items) == 5
    assert link.progress.reached == [1, 2, 3] and "HOLD and disarmed" in link.finish_note
