"""Px4Link (MAVSDK 4) against the project's mock PX4 on real loopback UDP."""

from __future__ import annotations

import asyncio
import math
import time
from collections.abc import AsyncIterator, Callable
from dataclasses import replace

import pytest

from support import free_udp_port
from groundstation.errors import CommandDenied, LinkTimeout, MissionRejected
from groundstation.geo import LEIXOES_LAT, LEIXOES_LON
from groundstation.links.base import VehicleLink
from groundstation.links.px4 import Px4Link, Px4Timeouts
from groundstation.model import NAN, STORK_I, GeoPoint, MavCmd, MavFrame, Mission, MissionItem, VehicleState
from groundstation.sim.px4 import MockPX4, Px4Config, Px4Faults
from groundstation.sim.transport import DIALECT as mav
from groundstation.sim.world import SimClock, Vector2, World

HOME = GeoPoint(LEIXOES_LAT, LEIXOES_LON, 0.0)
M_PER_DEG_LAT = 111_000.0


def waypoint(north_m: float, east_m: float, alt_m: float = 10.0) -> MissionItem:
    lat = LEIXOES_LAT + north_m / M_PER_DEG_LAT
    lon = LEIXOES_LON + east_m / (M_PER_DEG_LAT * math.cos(math.radians(LEIXOES_LAT)))
    return MissionItem(MavCmd.NAV_WAYPOINT, MavFrame.GLOBAL_RELATIVE_ALT_INT, 0.0, 0.0, 0.0, NAN, lat, lon, alt_m)


def sprayer(on: bool) -> MissionItem:
    return MissionItem(MavCmd.DO_SET_ACTUATOR, MavFrame.MISSION, param1=1.0 if on else 0.0)


def zigzag_mission(n_items: int, leg_m: float = 12.0, spacing_m: float = 3.0) -> tuple[Mission, list[tuple[int, int]]]:
    """Takeoff, then legs (wp, spray on, wp, spray off) until ``n_items``; also the (on wp, off wp) seqs."""
    items = [MissionItem(MavCmd.NAV_TAKEOFF, MavFrame.GLOBAL_RELATIVE_ALT_INT, 0.0, 0.0, 0.0, NAN,
                         LEIXOES_LAT, LEIXOES_LON, 10.0)]
    legs: list[tuple[int, int]] = []
    row = 0
    while len(items) + 4 <= n_items:
        a, b = (0.0, leg_m) if row % 2 == 0 else (leg_m, 0.0)
        items.append(waypoint(row * spacing_m, a))
        start = len(items) - 1
        items.append(sprayer(True))
        items.append(waypoint(row * spacing_m, b))
        legs.append((start, len(items) - 1))
        items.append(sprayer(False))
        row += 1
    while len(items) < n_items:
        items.append(waypoint(row * spacing_m, 0.0))
    return Mission("uav1", "uav", HOME, tuple(items)), legs


async def vehicle_and_link(speed: float = 1.0, faults: Px4Faults | None = None, current: Vector2 | None = None,
                           **config: object) -> tuple[MockPX4, Px4Link]:
    port = free_udp_port()
    world = World(clock=SimClock(speed=speed), current=current or Vector2())
    mock = await MockPX4(world, Px4Config(target=("127.0.0.1", port), **config), faults).start()
    link = Px4Link("uav1", f"udpin://127.0.0.1:{port}", Px4Timeouts(command_s=8.0))
    await link.connect(timeout_s=15.0)
    return mock, link


@pytest.fixture
async def pair() -> AsyncIterator[tuple[MockPX4, Px4Link]]:
    mock, link = await vehicle_and_link()
    yield mock, link
    await link.close()
    await mock.stop()


async def test_link_is_a_vehicle_link(pair: tuple[MockPX4, Px4Link]) -> None:
    mock, link = pair
    assert isinstance(link, VehicleLink)
    assert link.home is not None and link.home.lat_deg == pytest.approx(LEIXOES_LAT, abs=1e-6)
    state = await anext(aiter(link.states()))
    assert state.vehicle_id == "uav1" and state.lat_deg == pytest.approx(LEIXOES_LAT, abs=1e-5)


@pytest.mark.timeout(120)
async def test_500_items_upload_verify_fly_to_completion_and_spray_exactly_the_legs() -> None:
    profile = replace(STORK_I, endurance_s=4 * 3600.0)  # the battery is not what this test is about
    mock, link = await vehicle_and_link(speed=150.0, profile=profile)
    try:
        mission, legs = zigzag_mission(500)
        t0 = time.monotonic()
        await link.upload_mission(mission)
        upload_s = time.monotonic() - t0
        assert len(mock.mission.mission) == 500
        back = await link.download_mission()
        assert [(i.command, i.frame) for i in back.items] == [(i.command, i.frame) for i in mission.items]
        for a, b in zip(back.items, mission.items):
            assert a.lat_deg == pytest.approx(b.lat_deg, abs=1e-7) or (math.isnan(a.lat_deg) and math.isnan(b.lat_deg)) \
                or not b.is_global
        await link.arm()
        await link.takeoff(10.0)
        await link.start_mission()
        async with asyncio.timeout(90):
            async for progress in link.mission_progress():
                if progress.mission_count == 500 and progress.mission_current >= 500:
                    break
        # As PX4 v1.16: MISSION_ITEM_REACHED once per waypoint, naming the DO item after it where there is one.
        navs = [k for k, item in enumerate(mission.items) if item.command not in (MavCmd.DO_SET_ACTUATOR,)]
        expected = [k + 1 if k + 1 < 500 and mission.items[k + 1].command == MavCmd.DO_SET_ACTUATOR else k for k in navs]
        assert list(dict.fromkeys(mock.reached_log)) == expected
        segments = mock.world.spray.segments("uav1")
        assert len(segments) == len(legs)
        frame = mock.frame
        for (on, off), (start, end) in zip(segments, legs):
            assert off is not None
            for event, seq in ((on, start), (off, end)):
                item = mission.items[seq]
                east, north = frame.to_enu(item.lon_deg, item.lat_deg)
                assert math.hypot(event.east_m - east, event.north_m - north) <= STORK_I.acceptance_radius_m + 0.05
                assert event.alt_m == pytest.approx(10.0, abs=0.8)
        print(f"500 items: upload+ack {upload_s:.2f} s")
    finally:
        await link.close()
        await mock.stop()


async def test_do_item_with_global_frame_is_rejected_and_old_mission_kept(pair: tuple[MockPX4, Px4Link]) -> None:
    mock, link = pair
    good, _ = zigzag_mission(9)
    await link.upload_mission(good)
    bad_item = MissionItem(MavCmd.DO_SET_ACTUATOR, MavFrame.GLOBAL_RELATIVE_ALT, param1=1.0,
                           param5=LEIXOES_LAT, param6=LEIXOES_LON, param7=10.0)
    bad = replace(good, items=good.items[:3] + (bad_item,) + good.items[3:])
    with pytest.raises(MissionRejected) as err:
        await link.upload_mission(bad)
    assert err.value.result == "UNSUPPORTED"
    assert "Invalid item" in str(err.value) and "frame 2" in str(err.value)
    assert len(mock.mission.mission) == len(good.items)
    assert len((await link.download_mission()).items) == len(good.items)


@pytest.mark.parametrize(("code", "result"), [(mav.MAV_MISSION_NO_SPACE, "TOO_MANY_MISSION_ITEMS"),
                                              (mav.MAV_MISSION_DENIED, "DENIED")])
async def test_vehicle_rejecting_a_mission_surfaces_its_reason(pair: tuple[MockPX4, Px4Link], code: int,
                                                               result: str) -> None:
    mock, link = pair
    mock.faults.mission.reject_result = code
    mission, _ = zigzag_mission(9)
    with pytest.raises(MissionRejected) as err:
        await link.upload_mission(mission)
    assert err.value.result in (result, "ERROR")  # MAVSDK maps some codes to ERROR
    assert mock.mission.mission == []


async def test_denied_arm_is_command_denied_with_the_vehicles_words(pair: tuple[MockPX4, Px4Link]) -> None:
    mock, link = pair
    mock.faults.gps_lost = True
    with pytest.raises(CommandDenied) as err:
        await link.arm()
    assert err.value.result == "COMMAND_DENIED"
    assert "Arming denied: no global position" in str(err.value)
    assert not mock.armed


async def test_unanswered_command_is_a_timeout(pair: tuple[MockPX4, Px4Link]) -> None:
    mock, link = pair
    mock.faults.ignore_commands.add(mav.MAV_CMD_COMPONENT_ARM_DISARM)
    with pytest.raises(LinkTimeout) as err:
        await link.arm()
    assert err.value.result == "TIMEOUT"


@pytest.mark.timeout(60)
async def test_link_lost_mid_upload_is_a_timeout_and_the_vehicle_keeps_its_mission(
        pair: tuple[MockPX4, Px4Link]) -> None:
    mock, link = pair
    old, _ = zigzag_mission(9)
    await link.upload_mission(old)
    mock.faults.mission.drop_link_after_items, mock.faults.mission.drop_link_s = 40, 8.0
    new, _ = zigzag_mission(200)
    with pytest.raises(LinkTimeout) as err:
        await link.upload_mission(new)
    assert "keeps its previous mission" in str(err.value)
    assert len(mock.mission.mission) == len(old.items)  # never a partial mission
    assert mock.endpoint.counters.dropped_in > 0


async def test_two_links_side_by_side() -> None:
    (mock_a, link_a), (mock_b, link_b) = await asyncio.gather(vehicle_and_link(), vehicle_and_link())
    try:
        one, _ = zigzag_mission(5)
        two, _ = zigzag_mission(13)
        await asyncio.gather(link_a.upload_mission(one), link_b.upload_mission(two))
        assert (len(mock_a.mission.mission), len(mock_b.mission.mission)) == (5, 13)
    finally:
        for link in (link_a, link_b):
            await link.close()
        for mock in (mock_a, mock_b):
            await mock.stop()


async def test_hold_resume_and_rtl_switch_px4_modes() -> None:
    mock, link = await vehicle_and_link(speed=20.0)
    try:
        mission, _ = zigzag_mission(40)
        await link.upload_mission(mission)
        await link.arm()
        await link.start_mission()
        await asyncio.sleep(0.5)
        await link.pause()
        assert mock.mode.name == "AUTO_LOITER"
        await link.resume()
        assert mock.mode.name == "AUTO_MISSION"
        await link.abort()
        assert mock.mode.name == "AUTO_RTL"
    finally:
        await link.close()
        await mock.stop()


async def test_states_report_the_link_going_down_and_coming_back(pair: tuple[MockPX4, Px4Link]) -> None:
    mock, link = pair
    states = link.states()
    try:
        async with asyncio.timeout(5):
            while (state := await anext(states)).mode != "HOLD":
                pass
        assert state.link_ok and not state.armed
        mock.endpoint.drop_link(4.0)
        async with asyncio.timeout(10):
            while (await anext(states)).link_ok:
                pass
            while not (await anext(states)).link_ok:
                pass
    finally:
        await states.aclose()


# ----------------------------------------------------------------------------- inferred sprayer state


def test_sprayer_table_follows_the_last_sprayer_item_before_each_seq() -> None:
    from groundstation.links.px4 import sprayer_table, to_raw_items

    servo = MissionItem(MavCmd.DO_SET_SERVO, MavFrame.MISSION, param1=9.0, param2=1900.0)
    servo_off = MissionItem(MavCmd.DO_SET_SERVO, MavFrame.MISSION, param1=9.0, param2=1100.0)
    other_servo = MissionItem(MavCmd.DO_SET_SERVO, MavFrame.MISSION, param1=10.0, param2=1900.0)
    no_change = MissionItem(MavCmd.DO_SET_ACTUATOR, MavFrame.MISSION, param1=NAN, param2=1.0)
    other_set = MissionItem(MavCmd.DO_SET_ACTUATOR, MavFrame.MISSION, param1=1.0, param7=1.0)  # actuator 7
    items = [waypoint(0, 0), sprayer(True), waypoint(0, 10), no_change, other_set, sprayer(False),
             servo, other_servo, servo_off, waypoint(0, 0)]
    mission = Mission("uav1", "uav", HOME, tuple(items))
    table = sprayer_table(to_raw_items(mission))
    # A waypoint's entry: what the sprayer items before it set. A DO item's: the state after its run of DO
    # items (PX4's current item skips DO items; it rests on one only where the mission ends on it).
    #        seq: 0      1     2     3      4      5      6      7      8      9      end
    assert table == (False, True, True, False, False, False, False, False, False, False, False)
    assert sprayer_table(to_raw_items(mission))[:3] == (False, True, True)  # on from the waypoint after the switch
    assert sprayer_table(to_raw_items(mission), servo_channel=10)[8] is True  # channel 10 switched on at 7


def _spraying_at(mock: MockPX4, sim_s: float) -> bool:
    """What the mock's own spray log says at simulated time ``sim_s``."""
    return any(on.time_s <= sim_s and (off is None or sim_s < off.time_s)
               for on, off in mock.world.spray.segments("uav1"))


@pytest.mark.timeout(90)
async def test_states_report_the_sprayer_exactly_while_the_mock_sprays() -> None:
    speed = 10.0
    mock, link = await vehicle_and_link(speed=speed)
    seen: list[tuple[float, bool, str, int]] = []  # (mock sim time on arrival, sprayer_on, mode, current)
    arrived = asyncio.Event()

    async def read() -> None:  # every state stamped as it arrives, also while start_mission confirms the mode
        async for state in link.states():
            seen.append((mock.world.clock.now(), state.sprayer_on, state.mode, state.mission_current))
            arrived.set()

    async def watch(until: Callable[[], bool]) -> None:
        async with asyncio.timeout(40):
            while not until():
                arrived.clear()
                await arrived.wait()

    reader = asyncio.create_task(read())
    try:
        mission, legs = zigzag_mission(13, leg_m=20.0)
        n = len(mission.items)
        await link.upload_mission(mission)
        await watch(lambda: len(seen) >= 10)  # uploaded, on the ground: off
        before = len(seen)
        await link.arm()
        await link.start_mission()
        await watch(lambda: bool(seen) and seen[-1][3] == n)  # PX4 stays in MISSION mode at the end
        finished = len(seen)
        t_end = mock.world.clock.now()
        await watch(lambda: mock.world.clock.now() - t_end > 1.0 * speed)  # a second after the end
    finally:
        reader.cancel()
        await asyncio.gather(reader, return_exceptions=True)
        await link.close()
        await mock.stop()

    segments = mock.world.spray.segments("uav1")
    assert len(segments) == len(legs) and all(off is not None for _, off in segments)
    switches = [e.time_s for e in mock.world.spray.events if e.vehicle_id == "uav1"]
    # one position period (10 Hz) of wall time plus 0.2 s for a loaded 2-core machine (MAVSDK thread -> asyncio
    # loop -> this reader while the mock streams ~1,400 messages a second), in simulated seconds
    lag_sim_s = 0.3 * speed
    wrong = [(t, on) for t, on, _, _ in seen
             if on != _spraying_at(mock, t) and not any(t - lag_sim_s <= s <= t for s in switches)]
    assert wrong == [], f"sprayer_on disagrees with the spray log outside the allowed lag: {wrong}"
    assert not any(on for _, on, _, _ in seen[:before]) and not any(on for _, on, _, _ in seen[finished:])
    assert len(seen) > finished
    for on_event, off_event in segments:  # every leg was reported as spraying
        assert off_event is not None
        assert any(on and on_event.time_s <= t <= off_event.time_s + lag_sim_s for t, on, _, _ in seen)
    runs = sum(1 for (_, a, _, _), (_, b, _, _) in zip(seen, seen[1:]) if b and not a)
    assert runs == len(legs)


@pytest.mark.timeout(90)
async def test_inferred_sprayer_is_off_after_rtl_and_for_a_mission_not_verified() -> None:
    mock, link = await vehicle_and_link(speed=5.0)
    states = link.states()

    async def next_state(check: Callable[[VehicleState], bool], timeout_s: float = 30.0) -> VehicleState:
        async with asyncio.timeout(timeout_s):
            while not check(state := await anext(states)):
                pass
        return state

    try:
        mission, _ = zigzag_mission(9, leg_m=60.0)
        await link.upload_mission(mission)
        await link.arm()
        await link.start_mission()
        await next_state(lambda s: s.sprayer_on)
        assert mock.sprayer_on
        await link.download_mission()  # still the mission we uploaded: still known
        await next_state(lambda s: s.sprayer_on, 5.0)
        await link.return_to_launch()
        state = await next_state(lambda s: s.mode == "RETURN_TO_LAUNCH", 10.0)
        assert not state.sprayer_on  # reported off on RTL (the mock's actuator stays where the mission left it)
        # The same mission again without the read-back check: not verified, so unknown -> off.
        await next_state(lambda s: not s.armed, 60.0)
        await link.upload_mission(mission, verify=False)
        await link.arm()
        await link.start_mission()
        async with asyncio.timeout(30):
            while not mock.sprayer_on:
                assert not (await anext(states)).sprayer_on
        for _ in range(5):
            assert not (await anext(states)).sprayer_on
    finally:
        await states.aclose()
        await link.close()
        await mock.stop()


@pytest.mark.timeout(180)
async def test_start_right_after_a_large_upload_retries_while_mission_is_not_available() -> None:
    """As PX4: Mission mode is "currently not available" while the navigator checks a new mission (the mock:
    1 s for 10,000 items). Armed at once after the upload, start_mission retries until MISSION holds."""
    mock, link = await vehicle_and_link(speed=4.0)
    try:
        mission, _ = zigzag_mission(10_000, leg_m=2.0, spacing_m=0.5)
        await link.upload_mission(mission, verify=False)
        await link.arm()
        await link.start_mission()
        assert mock.mode.name == "AUTO_MISSION" and mock.armed
        texts = [t.text for t in link._texts.since(0.0)]
        assert "Switching to Mission is currently not available" in texts, texts  # refused first, then retried
    finally:
        await link.close()
        await mock.stop()
