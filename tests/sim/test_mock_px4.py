"""The mock PX4 seen from independent MAVLink clients on loopback UDP (pymavlink), as PX4 v1.16 behaves."""

from __future__ import annotations

import asyncio
import math
import sys
from collections.abc import AsyncIterator
from dataclasses import replace

import pytest
from pymavlink import mavutil, mavwp
from shapely.geometry import Point

from support import GcsBase, free_udp_port
from groundstation.geo import LEIXOES_LAT, LEIXOES_LON
from groundstation.model import STORK_I
from groundstation.sim.px4 import MockPX4, Px4Config
from groundstation.sim.px4_flight import Px4Mode
from groundstation.sim.transport import DIALECT as mav
from groundstation.sim.transport import MavlinkEndpoint
from groundstation.sim.world import DoseMap, SimClock, Vector2, World

LAT7, LON7 = int(LEIXOES_LAT * 1e7), int(LEIXOES_LON * 1e7)
NAN = float("nan")


class Gcs(GcsBase):
    """A bare ground station on our own endpoint (pymavlink underneath) talking to one mock."""

    def item_int(self, seq: int, frame: int = mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                 command: int = mav.MAV_CMD_NAV_WAYPOINT, p1: float = 0.0, north_e7: int = 0) -> None:
        self.mav.mission_item_int_send(1, 1, seq, frame, command, int(seq == 0), 1, p1, 0.0, 0.0, NAN,
                                       LAT7 + north_e7 * (frame != mav.MAV_FRAME_MISSION),
                                       LON7 * (frame != mav.MAV_FRAME_MISSION), 10.0, 0)

    async def upload(self, items: list[tuple[int, int]]) -> int:
        """Upload (frame, command) items the way MAVSDK does; the final MISSION_ACK type."""
        self.mav.mission_count_send(1, 1, len(items), 0)
        while True:
            msg = await self.expect(("MISSION_REQUEST", "MISSION_REQUEST_INT", "MISSION_ACK"))
            if msg.get_type() == "MISSION_ACK":
                return msg.type
            frame, command = items[msg.seq]
            self.item_int(msg.seq, frame, command, north_e7=msg.seq * 100)


@pytest.fixture
async def px4_gcs() -> AsyncIterator[tuple[MockPX4, Gcs]]:
    gcs_ep = await MavlinkEndpoint(system_id=255, component_id=190).open()
    # PX4's real telemetry rate (~2,000 messages/s at speed 20) would bury this in-process pymavlink GCS,
    # which shares the test's event loop with the mock; these protocol tests take 20 per stream.
    mock = await MockPX4(World(clock=SimClock(20.0)), Px4Config(target=gcs_ep.local_address, max_stream_hz=20.0)).start()
    gcs = Gcs(gcs_ep)
    await gcs.expect("HEARTBEAT")
    gcs.mav.heartbeat_send(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0)  # the mock learns our port
    await asyncio.sleep(0.05)
    yield mock, gcs
    await mock.stop()
    gcs_ep.close()


async def test_heartbeat_is_px4s(px4_gcs: tuple[MockPX4, Gcs]) -> None:
    mock, gcs = px4_gcs
    hb = await gcs.expect("HEARTBEAT")
    assert (hb.get_srcSystem(), hb.get_srcComponent()) == (1, 1)
    assert hb.type == mav.MAV_TYPE_QUADROTOR and hb.autopilot == mav.MAV_AUTOPILOT_PX4
    assert hb.base_mode & mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert hb.custom_mode == (4 << 16) | (3 << 24)  # AUTO / LOITER
    assert mavutil.interpret_px4_mode(hb.base_mode, hb.custom_mode) == "LOITER"


async def test_mode_or_arm_change_sends_a_heartbeat_at_once(px4_gcs: tuple[MockPX4, Gcs]) -> None:
    mock, gcs = px4_gcs
    await gcs.expect("HEARTBEAT")
    gcs.mav.command_long_send(1, 1, mav.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
    seen = {}
    async with asyncio.timeout(0.3):  # well before the next 1 Hz beat
        while len(seen) < 2:
            msg = await gcs.expect(("COMMAND_ACK", "HEARTBEAT"))
            seen[msg.get_type()] = msg
    assert seen["COMMAND_ACK"].result == mav.MAV_RESULT_ACCEPTED
    assert seen["HEARTBEAT"].base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED


async def test_fresh_link_requests_legacy_then_int_after_an_item_int(px4_gcs: tuple[MockPX4, Gcs]) -> None:
    mock, gcs = px4_gcs
    gcs.mav.mission_count_send(1, 1, 3, 0)
    first = await gcs.expect(("MISSION_REQUEST", "MISSION_REQUEST_INT"))
    assert first.get_type() == "MISSION_REQUEST" and first.seq == 0
    gcs.item_int(0)
    second = await gcs.expect(("MISSION_REQUEST", "MISSION_REQUEST_INT"))
    assert second.get_type() == "MISSION_REQUEST_INT" and second.seq == 1


async def test_nack_of_legacy_request_switches_to_int_like_mavsdk_expects(px4_gcs: tuple[MockPX4, Gcs]) -> None:
    mock, gcs = px4_gcs
    gcs.mav.mission_count_send(1, 1, 2, 0)
    await gcs.expect("MISSION_REQUEST")
    gcs.mav.mission_ack_send(1, 1, mav.MAV_MISSION_UNSUPPORTED, 0)
    again = await gcs.expect(("MISSION_REQUEST", "MISSION_REQUEST_INT"))
    assert again.get_type() == "MISSION_REQUEST_INT" and again.seq == 0


@pytest.mark.parametrize(("item", "ack"), [
    ((mav.MAV_FRAME_GLOBAL_RELATIVE_ALT, mav.MAV_CMD_DO_SET_ACTUATOR), mav.MAV_MISSION_UNSUPPORTED),
    ((mav.MAV_FRAME_MISSION, mav.MAV_CMD_DO_SET_SERVO), mav.MAV_MISSION_UNSUPPORTED),
    ((mav.MAV_FRAME_LOCAL_NED, mav.MAV_CMD_NAV_WAYPOINT), mav.MAV_MISSION_UNSUPPORTED_FRAME),
])
async def test_invalid_item_rejects_the_whole_upload_and_keeps_the_old_mission(
        px4_gcs: tuple[MockPX4, Gcs], item: tuple[int, int], ack: int) -> None:
    mock, gcs = px4_gcs
    wp = (mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, mav.MAV_CMD_NAV_WAYPOINT)
    assert await gcs.upload([wp, wp]) == mav.MAV_MISSION_ACCEPTED
    assert await gcs.upload([wp, item, wp]) == ack
    assert "IGN MISSION_ITEM: Invalid item" in mock.statustexts
    assert len(mock.mission.mission) == 2


async def test_too_many_items_is_no_space(px4_gcs: tuple[MockPX4, Gcs]) -> None:
    mock, gcs = px4_gcs
    gcs.mav.mission_count_send(1, 1, 10001, 0)  # PX4 v1.16 SITL keeps 10,000
    assert (await gcs.expect("MISSION_ACK")).type == mav.MAV_MISSION_NO_SPACE
    mock.faults.mission.reject_result = mav.MAV_MISSION_DENIED
    gcs.mav.mission_count_send(1, 1, 3, 0)
    assert (await gcs.expect("MISSION_ACK")).type == mav.MAV_MISSION_DENIED


async def test_stalled_upload_times_out_and_the_old_mission_stays(px4_gcs: tuple[MockPX4, Gcs]) -> None:
    mock, gcs = px4_gcs
    wp = (mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, mav.MAV_CMD_NAV_WAYPOINT)
    assert await gcs.upload([wp]) == mav.MAV_MISSION_ACCEPTED
    mock.mission.protocol_timeout_s = 0.6
    gcs.mav.mission_count_send(1, 1, 5, 0)
    await gcs.expect("MISSION_REQUEST_INT")
    gcs.item_int(0)
    requests = 0
    with pytest.raises(TimeoutError):
        while True:  # PX4 repeats the request every 0.25 s, then gives up
            await gcs.expect("MISSION_REQUEST_INT", timeout_s=1.0)
            requests += 1
    assert requests >= 2
    assert "Operation timeout" in mock.statustexts
    assert len(mock.mission.mission) == 1


async def test_download_clear_and_set_current(px4_gcs: tuple[MockPX4, Gcs]) -> None:
    mock, gcs = px4_gcs
    wp = (mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, mav.MAV_CMD_NAV_WAYPOINT)
    act = (mav.MAV_FRAME_MISSION, mav.MAV_CMD_DO_SET_ACTUATOR)
    assert await gcs.upload([wp, act, wp]) == mav.MAV_MISSION_ACCEPTED
    gcs.mav.mission_request_list_send(1, 1, 0)
    assert (await gcs.expect("MISSION_COUNT")).count == 3
    items = []
    for seq in range(3):  # PX4 wants the requests in order
        gcs.mav.mission_request_int_send(1, 1, seq, 0)
        items.append(await gcs.expect("MISSION_ITEM_INT"))
    assert [(i.seq, i.command, i.frame) for i in items] == [
        (0, mav.MAV_CMD_NAV_WAYPOINT, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT),
        (1, mav.MAV_CMD_DO_SET_ACTUATOR, mav.MAV_FRAME_MISSION),
        (2, mav.MAV_CMD_NAV_WAYPOINT, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT)]
    assert items[2].x == LAT7 + 200 and items[0].current == 1
    gcs.mav.mission_ack_send(1, 1, mav.MAV_MISSION_ACCEPTED, 0)
    gcs.mav.mission_set_current_send(1, 1, 2)
    current = await gcs.expect("MISSION_CURRENT")
    assert current.seq == 2 and current.total == 3
    gcs.mav.mission_clear_all_send(1, 1, 0)
    assert (await gcs.expect("MISSION_ACK")).type == mav.MAV_MISSION_ACCEPTED
    assert mock.mission.mission == []


async def test_request_message_ping_params_and_unknown_commands(px4_gcs: tuple[MockPX4, Gcs]) -> None:
    mock, gcs = px4_gcs
    gcs.mav.command_long_send(1, 1, mav.MAV_CMD_REQUEST_MESSAGE, 0, mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION,
                              0, 0, 0, 0, 0, 0)
    assert (await gcs.expect("COMMAND_ACK")).result == mav.MAV_RESULT_ACCEPTED
    version = await gcs.expect("AUTOPILOT_VERSION")
    for cap in (mav.MAV_PROTOCOL_CAPABILITY_MISSION_INT, mav.MAV_PROTOCOL_CAPABILITY_COMMAND_INT,
                mav.MAV_PROTOCOL_CAPABILITY_MAVLINK2):
        assert version.capabilities & cap
    assert version.flight_sw_version >> 16 == (1 << 8) | 16
    gcs.mav.command_long_send(1, 1, mav.MAV_CMD_DO_FLIGHTTERMINATION, 0, 1, 0, 0, 0, 0, 0, 0)
    assert (await gcs.expect("COMMAND_ACK")).result == mav.MAV_RESULT_UNSUPPORTED
    gcs.mav.ping_send(1234, 9, 0, 0)
    pong = await gcs.expect("PING")
    assert (pong.seq, pong.target_system) == (9, 255)
    gcs.mav.param_set_send(1, 1, b"MIS_TAKEOFF_ALT", 12.5, mav.MAV_PARAM_TYPE_REAL32)
    value = await gcs.expect("PARAM_VALUE")
    assert value.param_id == "MIS_TAKEOFF_ALT" and value.param_value == pytest.approx(12.5)


async def test_set_message_interval_changes_the_stream_rate(px4_gcs: tuple[MockPX4, Gcs]) -> None:
    mock, gcs = px4_gcs
    gcs.mav.command_long_send(1, 1, mav.MAV_CMD_SET_MESSAGE_INTERVAL, 0,
                              mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, 10_000, 0, 0, 0, 0, 0)
    assert (await gcs.expect("COMMAND_ACK")).result == mav.MAV_RESULT_ACCEPTED
    before = gcs.ep.counters.received_by_type["GLOBAL_POSITION_INT"]
    await asyncio.sleep(1.0)
    rate = gcs.ep.counters.received_by_type["GLOBAL_POSITION_INT"] - before
    assert rate > 50  # ~100 Hz asked (10 ms), far above the 10 Hz default


async def test_takeoff_hold_and_rtl_land_and_disarm(px4_gcs: tuple[MockPX4, Gcs]) -> None:
    mock, gcs = px4_gcs
    mock.world.clock.speed = 100.0
    mock.params.values["RTL_RETURN_ALT"] = (20.0, mav.MAV_PARAM_TYPE_REAL32)
    assert mock.arm() == mav.MAV_RESULT_ACCEPTED
    gcs.mav.command_long_send(1, 1, mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, NAN, NAN, NAN, 15.0)
    assert (await gcs.expect("COMMAND_ACK")).result == mav.MAV_RESULT_ACCEPTED
    await wait_for(lambda: mock.mode == Px4Mode.AUTO_LOITER and mock.model.state.up > 14.0)
    gcs.mav.command_long_send(1, 1, mav.MAV_CMD_DO_SET_MODE, 0, 129, 4, 5, 0, 0, 0, 0)  # AUTO / RTL
    await wait_for(lambda: not mock.armed, timeout_s=10.0)
    assert mock.model.state.up == 0.0 and mock.landed


async def test_low_battery_returns_to_launch_and_gps_loss_lands() -> None:
    world = World(clock=SimClock(100.0))
    profile = replace(STORK_I, endurance_s=200.0)
    async with MockPX4(world, Px4Config(target=("127.0.0.1", free_udp_port()), profile=profile,
                                        battery_pct=40.0)) as mock:
        mock.arm()
        mock.request_mode(Px4Mode.AUTO_TAKEOFF)
        await wait_for(lambda: mock.mode == Px4Mode.AUTO_RTL, timeout_s=10.0)
        assert "Low battery level! Returning to launch" in mock.statustexts
    async with MockPX4(World(clock=SimClock(50.0)), Px4Config(target=("127.0.0.1", free_udp_port()))) as mock:
        mock.arm()
        mock.request_mode(Px4Mode.AUTO_TAKEOFF)
        await wait_for(lambda: mock.model.state.up > 2.0)
        mock.faults.gps_lost = True
        await wait_for(lambda: mock.mode == Px4Mode.AUTO_LAND)
        assert mock.arm_refusal() == "Arming denied: no global position"


async def test_pymavlink_mavwp_uploads_downloads_and_reads_the_mode() -> None:
    port = free_udp_port()
    async with MockPX4(World(), Px4Config(target=("127.0.0.1", port))) as mock:
        result = await asyncio.to_thread(mavwp_session, port)
        assert result["upload_ack"] == mav.MAV_MISSION_ACCEPTED
        assert result["downloaded"] == [(mav.MAV_CMD_NAV_WAYPOINT, pytest.approx(41.1790 + i * 1e-4, abs=1e-5))
                                        for i in range(4)]  # float MISSION_ITEM: float32 degrees
        assert result["modes"] == ["LOITER", "MISSION"]
        assert len(mock.mission.mission) == 4 and mock.mode == Px4Mode.AUTO_MISSION


def mavwp_session(port: int) -> dict[str, object]:
    """An independent client: pymavlink's mavutil + mavwp, float MISSION_ITEMs, legacy requests."""
    master = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255, source_component=190)
    try:
        master.wait_heartbeat(timeout=5)
        modes = [master.flightmode]
        loader = mavwp.MAVWPLoader(target_system=1, target_component=1)
        for i in range(4):
            loader.add(mavutil.mavlink.MAVLink_mission_item_message(
                1, 1, i, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT, mav.MAV_CMD_NAV_WAYPOINT, int(i == 0), 1,
                0, 0, 0, 0, LEIXOES_LAT + i * 1e-4, LEIXOES_LON, 10.0))
        master.waypoint_count_send(loader.count())
        while True:
            msg = master.recv_match(type=["MISSION_REQUEST", "MISSION_REQUEST_INT", "MISSION_ACK"],
                                    blocking=True, timeout=5)
            if msg.get_type() == "MISSION_ACK":
                break
            master.mav.send(loader.wp(msg.seq))
        downloaded = []
        master.waypoint_request_list_send()
        count = master.recv_match(type="MISSION_COUNT", blocking=True, timeout=5).count
        for seq in range(count):
            master.waypoint_request_send(seq)
            item = master.recv_match(type="MISSION_ITEM", blocking=True, timeout=5)
            downloaded.append((item.command, round(item.x, 7)))
        master.mav.mission_ack_send(1, 1, mav.MAV_MISSION_ACCEPTED)
        master.set_mode_px4("MISSION", None, None)
        for _ in range(20):
            hb = master.recv_match(type="HEARTBEAT", blocking=True, timeout=2)
            if hb is not None and master.flightmode == "MISSION":
                break
        modes.append(master.flightmode)
        return {"upload_ack": msg.type, "downloaded": downloaded, "modes": modes}
    finally:
        master.close()


async def wait_for(condition: object, timeout_s: float = 5.0) -> None:
    loop = asyncio.get_running_loop()
    deadline = loop.time() + timeout_s
    while not condition():  # type: ignore[operator]
        if loop.time() > deadline:
            raise AssertionError("condition not met in time")
        await asyncio.sleep(0.01)


def test_dose_map_coverage_and_overspray() -> None:
    dose = DoseMap(half_size_m=50.0, cell_m=1.0)
    slick = Point(0, 0).buffer(10.0)
    for x in range(-10, 11):
        dose.deposit(float(x), 0.0, 4.0, 1.0)
    assert dose.total_kg() == pytest.approx(21.0)
    assert 0.0 < dose.coverage_of(slick) < 0.5
    assert dose.overspray_kg(slick) == pytest.approx(dose.total_kg() - dose.kg_inside(slick))


def test_slick_drifts_with_current_and_three_percent_of_the_wind() -> None:
    world = World(wind=Vector2.from_bearing(10.0, 90.0), current=Vector2(0.0, 0.5), slick=Point(0, 0).buffer(5))
    moved = world.slick_at(100.0)
    assert moved is not None
    assert moved.centroid.x == pytest.approx(30.0, abs=1e-6) and moved.centroid.y == pytest.approx(50.0, abs=1e-6)
    assert math.isclose(world.slick_drift.speed, math.hypot(0.3, 0.5))


async def test_sim_command_runs_both_mocks_on_the_ports_it_is_given(tmp_path: object) -> None:
    uav_gcs = await MavlinkEndpoint(system_id=255, component_id=190).open()
    asv_gcs = await MavlinkEndpoint(system_id=255, component_id=190).open()
    proc = await asyncio.create_subprocess_exec(
        sys.executable, "-m", "groundstation", "sim", "--speed", "10", "--duration", "4",
        "--uav-target", f"127.0.0.1:{uav_gcs.local_port}", "--uav-bind", "127.0.0.1:0",
        "--asv-target", f"127.0.0.1:{asv_gcs.local_port}", "--asv-bind", "127.0.0.1:0",
        "--camera-port", "0", "--camera-fps", "1", "--deny-arm",
        stdout=asyncio.subprocess.PIPE, stderr=asyncio.subprocess.PIPE)
    try:
        uav_hb = await uav_gcs.recv_match("HEARTBEAT", timeout_s=15.0)
        asv_hb = await asv_gcs.recv_match("HEARTBEAT", timeout_s=5.0)
        assert uav_hb.autopilot == mav.MAV_AUTOPILOT_PX4 and uav_hb.get_srcSystem() == 1
        assert asv_hb.type == mav.MAV_TYPE_SURFACE_BOAT
        uav_gcs.mav.command_long_send(1, 1, mav.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
        ack = await uav_gcs.recv_match("COMMAND_ACK", timeout_s=3.0)
        assert ack.result == mav.MAV_RESULT_DENIED  # --deny-arm
        out, err = await asyncio.wait_for(proc.communicate(), 20.0)
        assert proc.returncode == 0, err.decode()
        assert b"MAVSDK udpin://0.0.0.0:" in out and b"/stream.mjpg" in out
    finally:
        if proc.returncode is None:
            proc.kill()
            await proc.wait()
        uav_gcs.close()
        asv_gcs.close()


async def test_fence_and_rally_are_stored_apart_and_fence_items_are_refused_in_a_mission(
        px4_gcs: tuple[MockPX4, Gcs]) -> None:
    mock, gcs = px4_gcs
    vertex = mav.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION
    gcs.mav.mission_count_send(1, 1, 3, mav.MAV_MISSION_TYPE_FENCE)
    for seq in range(3):
        request = await gcs.expect(("MISSION_REQUEST", "MISSION_REQUEST_INT"))
        assert request.mission_type == mav.MAV_MISSION_TYPE_FENCE
        gcs.mav.mission_item_int_send(1, 1, seq, mav.MAV_FRAME_GLOBAL_INT, vertex, 0, 1, 3, 0, 0, 0,
                                      LAT7 + seq * 1000, LON7 + (seq % 2) * 1000, 0.0, mav.MAV_MISSION_TYPE_FENCE)
    ack = await gcs.expect("MISSION_ACK")
    assert (ack.type, ack.mission_type) == (mav.MAV_MISSION_ACCEPTED, mav.MAV_MISSION_TYPE_FENCE)
    assert len(mock.mission.stored[mav.MAV_MISSION_TYPE_FENCE]) == 3 and mock.mission.mission == []
    assert await gcs.upload([(mav.MAV_FRAME_GLOBAL_INT, vertex)]) == mav.MAV_MISSION_ERROR


async def test_second_partner_mid_upload_gets_an_error_and_the_transfer_goes_on(
        px4_gcs: tuple[MockPX4, Gcs]) -> None:
    mock, gcs = px4_gcs
    other = await MavlinkEndpoint(system_id=200, component_id=190, target=mock.endpoint.local_address).open()
    try:
        gcs.mav.mission_count_send(1, 1, 2, 0)
        await gcs.expect("MISSION_REQUEST")
        gcs.item_int(0)
        await gcs.expect("MISSION_REQUEST_INT")
        other.mav.mission_count_send(1, 1, 5, 0)
        assert (await other.recv_match("MISSION_ACK", 2.0)).type == mav.MAV_MISSION_ERROR
        gcs.item_int(1)  # the mock answers whoever spoke last: our GCS again
        assert (await gcs.expect("MISSION_ACK")).type == mav.MAV_MISSION_ACCEPTED
        assert len(mock.mission.mission) == 2
    finally:
        other.close()


@pytest.mark.parametrize("mode", list(Px4Mode))
def test_every_px4_mode_round_trips_through_custom_mode(mode: Px4Mode) -> None:
    assert Px4Mode.from_custom_mode(mode.custom_mode) is mode
    if mode is not Px4Mode.AUTO_READY:  # pymavlink has no name for AUTO_READY
        assert mavutil.interpret_px4_mode(0, mode.custom_mode) != "UNKNOWN"


def test_flight_model_keeps_speed_and_acceleration_limits_and_arrives() -> None:
    from groundstation.sim.px4_flight import Multicopter, Target

    model = Multicopter(STORK_I)
    model.state.up = 10.0
    target = Target(200.0, 0.0, 10.0, speed_mps=50.0)  # asks more than STORK I's 10 m/s
    speeds = []
    for _ in range(1200):
        before = model.state.ground_speed
        model.step(0.05, target, Vector2(0.0, 6.0))
        speeds.append(model.state.ground_speed)
        assert abs(model.state.ground_speed - before) <= STORK_I.accel_mps2 * 0.05 + 1e-9
    assert max(speeds) <= STORK_I.max_speed_mps + 1e-9
    assert model.state.east == pytest.approx(200.0) and model.state.ground_speed == pytest.approx(0.0)
    assert abs(model.state.roll_rad) > 0.01  # holding the track against a cross wind means leaning into it


def test_climb_rate_and_landing_descent_profile() -> None:
    from groundstation.sim.px4_flight import DESCENT_MAX_MPS, LAND_SPEED_MPS, Multicopter, Target

    model = Multicopter(STORK_I)
    model.step(1.0, Target(0.0, 0.0, 30.0, 5.0), Vector2())
    assert model.state.up == pytest.approx(STORK_I.climb_rate_mps)
    model.state.up = 30.0
    model.step(1.0, Target(0.0, 0.0, 0.0, 5.0, descent_profile=True), Vector2())
    assert model.state.vu == pytest.approx(-DESCENT_MAX_MPS)
    model.state.up = 3.0
    model.step(0.1, Target(0.0, 0.0, 0.0, 5.0, descent_profile=True), Vector2())
    assert model.state.vu == pytest.approx(-LAND_SPEED_MPS)
