"""The mock ArduPilot boat seen from a bare MAVLink ground station on loopback UDP, and its kinematics."""

from __future__ import annotations

import asyncio
import contextlib
import math
from collections.abc import AsyncIterator

import pytest

from support import GcsBase
from groundstation.geo import LocalFrame
from groundstation.model import ROAZ_II, GeoPoint
from groundstation.sim.asv import MODES, AsvFaults, BoatState, MockASV, step_boat
from groundstation.sim.transport import DIALECT as mav
from groundstation.sim.transport import MavlinkEndpoint
from groundstation.sim.world import SimClock, Vector2, World

pytestmark = pytest.mark.timeout(60)

HOME = GeoPoint(41.1790, -8.7150)
FRAME = LocalFrame(HOME.lat_deg, HOME.lon_deg)
SYSID = 2


def e7(east_m: float, north_m: float) -> tuple[int, int]:
    lon, lat = FRAME.to_wgs84(east_m, north_m)
    return round(float(lat) * 1e7), round(float(lon) * 1e7)


#: ArduRover (and the mock, by default) asks items with the legacy MISSION_REQUEST.
REQUESTS = ("MISSION_REQUEST", "MISSION_REQUEST_INT")


class Gcs(GcsBase):
    """A bare ground station (pymavlink codec on a UDP endpoint) talking to the mock boat."""

    def item(self, seq: int, east_m: float = 0.0, north_m: float = 0.0, command: int = 16,
             frame: int = mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, p1: float = 0.0, p2: float = 0.0) -> None:
        x, y = e7(east_m, north_m) if frame != mav.MAV_FRAME_MISSION else (0, 0)
        self.mav.mission_item_int_send(SYSID, 1, seq, frame, command, 0, 1, p1, p2, 0.0, 0.0, x, y, 0.0, 0)

    async def upload(self, points: list[tuple[float, float]]) -> int:
        """Home + points as waypoints; returns the final MISSION_ACK type."""
        self.mav.mission_count_send(SYSID, 1, len(points) + 1, 0)
        while True:
            msg = await self.expect(("MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"))
            if msg.get_type() == "MISSION_ACK":
                return msg.type
            east, north = (0.0, 0.0) if msg.seq == 0 else points[msg.seq - 1]
            self.item(msg.seq, east, north)

    async def command(self, command: int, *params: float) -> int:
        values = (list(params) + [0.0] * 7)[:7]
        self.mav.command_long_send(SYSID, 1, command, 0, *values)
        ack = await self.expect("COMMAND_ACK")
        assert ack.command == command
        return ack.result

    async def collect(self, seconds: float) -> list[object]:
        """Every message of the next ``seconds``."""
        loop = asyncio.get_running_loop()
        end, out = loop.time() + seconds, []
        with contextlib.suppress(TimeoutError):
            while (left := end - loop.time()) > 0:
                out.append(await self.ep.recv(left))
        return out

    async def heartbeat(self, timeout_s: float = 2.0) -> object:
        return await self.expect("HEARTBEAT", timeout_s)


@pytest.fixture
async def boat_gcs() -> AsyncIterator[tuple[MockASV, Gcs]]:
    endpoint = await MavlinkEndpoint(system_id=255, component_id=190).open()
    mock = await MockASV(target=endpoint.local_address, sysid=SYSID, home=HOME, speed_factor=20.0,
                         request_resend_s=0.2, upload_timeout_s=1.0).start()
    gcs = Gcs(endpoint)
    await gcs.heartbeat()
    yield mock, gcs
    await mock.stop()
    endpoint.close()


async def test_heartbeat_is_an_ardupilot_boat(boat_gcs: tuple[MockASV, Gcs]) -> None:
    _, gcs = boat_gcs
    hb = await gcs.heartbeat()
    assert (hb.get_srcSystem(), hb.get_srcComponent()) == (SYSID, 1)
    assert hb.type == mav.MAV_TYPE_SURFACE_BOAT and hb.autopilot == mav.MAV_AUTOPILOT_ARDUPILOTMEGA
    assert hb.custom_mode == MODES["MANUAL"] == 0        # ArduRover after INITIALISING
    assert hb.system_status == mav.MAV_STATE_ACTIVE       # even disarmed, as ArduRover
    assert not hb.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED


async def test_mode_change_is_acked_and_heartbeat_goes_out_at_once(boat_gcs: tuple[MockASV, Gcs]) -> None:
    mock, gcs = boat_gcs
    gcs.mav.command_long_send(SYSID, 1, 176, 0, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, MODES["GUIDED"], 0, 0, 0, 0, 0)
    got = await gcs.collect(0.3)                   # well before the next 1 Hz heartbeat
    assert [m.result for m in got if m.get_type() == "COMMAND_ACK"] == [mav.MAV_RESULT_ACCEPTED]
    assert [m.custom_mode for m in got if m.get_type() == "HEARTBEAT"][-1] == 15
    assert mock.mode == "GUIDED"
    assert await gcs.command(176, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 99) == mav.MAV_RESULT_FAILED


async def test_auto_needs_a_mission(boat_gcs: tuple[MockASV, Gcs]) -> None:
    mock, gcs = boat_gcs
    assert await gcs.command(176, 1, MODES["AUTO"]) == mav.MAV_RESULT_FAILED
    assert mock.mode == "MANUAL"


async def test_upload_keeps_home_at_seq_0_and_download_shows_it(boat_gcs: tuple[MockASV, Gcs]) -> None:
    mock, gcs = boat_gcs
    assert await gcs.upload([(0, 50), (40, 80)]) == mav.MAV_MISSION_ACCEPTED
    assert len(mock.mission) == 2
    gcs.mav.mission_request_list_send(SYSID, 1, 0)
    count = await gcs.expect("MISSION_COUNT")
    assert count.count == 3
    gcs.mav.mission_request_int_send(SYSID, 1, 0, 0)
    home = await gcs.expect("MISSION_ITEM_INT")
    assert home.frame == mav.MAV_FRAME_GLOBAL and (home.x, home.y) == (round(HOME.lat_deg * 1e7), round(HOME.lon_deg * 1e7))
    gcs.mav.mission_request_int_send(SYSID, 1, 2, 0)
    item = await gcs.expect("MISSION_ITEM_INT")
    assert item.frame == mav.MAV_FRAME_GLOBAL_RELATIVE_ALT  # ArduPilot reports the non-INT frame number
    assert (item.x, item.y) == e7(40, 80)


async def test_out_of_order_item_gets_invalid_sequence_and_upload_goes_on(boat_gcs: tuple[MockASV, Gcs]) -> None:
    mock, gcs = boat_gcs
    gcs.mav.mission_count_send(SYSID, 1, 3, 0)
    assert (await gcs.expect(REQUESTS)).seq == 0
    gcs.item(2, 10, 10)
    assert (await gcs.expect("MISSION_ACK")).type == mav.MAV_MISSION_INVALID_SEQUENCE
    gcs.item(0)
    assert (await gcs.expect(REQUESTS)).seq == 1


async def test_vehicle_re_requests_then_cancels_a_stalled_upload(boat_gcs: tuple[MockASV, Gcs]) -> None:
    mock, gcs = boat_gcs
    assert await gcs.upload([(0, 50)]) == mav.MAV_MISSION_ACCEPTED
    gcs.mav.mission_count_send(SYSID, 1, 5, 0)
    seqs = [(await gcs.expect(REQUESTS, 1.0)).seq for _ in range(3)]
    assert seqs == [0, 0, 0]                       # re-requested every request_resend_s
    ack = await gcs.expect("MISSION_ACK", 2.0)
    assert ack.type == mav.MAV_MISSION_OPERATION_CANCELLED
    assert len(mock.mission) == 1                  # the previous mission stays


async def test_download_during_upload_is_denied(boat_gcs: tuple[MockASV, Gcs]) -> None:
    _, gcs = boat_gcs
    gcs.mav.mission_count_send(SYSID, 1, 4, 0)
    await gcs.expect(REQUESTS)
    gcs.mav.mission_request_list_send(SYSID, 1, 0)
    assert (await gcs.expect("MISSION_ACK")).type == mav.MAV_MISSION_DENIED


async def test_too_many_items_is_no_space(boat_gcs: tuple[MockASV, Gcs]) -> None:
    mock, gcs = boat_gcs
    gcs.mav.mission_count_send(SYSID, 1, mock.max_items + 2, 0)
    assert (await gcs.expect("MISSION_ACK")).type == mav.MAV_MISSION_NO_SPACE


async def test_clear_and_set_current(boat_gcs: tuple[MockASV, Gcs]) -> None:
    mock, gcs = boat_gcs
    await gcs.upload([(0, 50), (0, 100), (0, 150)])
    gcs.mav.mission_set_current_send(SYSID, 1, 3)
    current = await gcs.expect("MISSION_CURRENT")
    while current.seq != 3:
        current = await gcs.expect("MISSION_CURRENT")
    gcs.mav.mission_clear_all_send(SYSID, 1, 0)
    assert (await gcs.expect("MISSION_ACK")).type == mav.MAV_MISSION_ACCEPTED
    assert mock.mission == []


async def test_telemetry_set(boat_gcs: tuple[MockASV, Gcs]) -> None:
    _, gcs = boat_gcs
    wanted = {"GLOBAL_POSITION_INT", "ATTITUDE", "VFR_HUD", "SYS_STATUS", "BATTERY_STATUS", "GPS_RAW_INT",
              "MISSION_CURRENT", "SERVO_OUTPUT_RAW"}
    seen: set[str] = set()
    while not wanted <= seen:
        seen.add((await gcs.expect(tuple(wanted), 2.5)).get_type())
    pos = await gcs.expect("GLOBAL_POSITION_INT")
    assert (pos.lat, pos.lon) == (round(HOME.lat_deg * 1e7), round(HOME.lon_deg * 1e7))


async def test_mission_runs_with_item_reached_and_sprinkler_log(boat_gcs: tuple[MockASV, Gcs]) -> None:
    mock, gcs = boat_gcs
    gcs.mav.mission_count_send(SYSID, 1, 5, 0)
    plan = {1: ("wp", 0, 40), 2: ("servo", 10, 1900), 3: ("wp", 40, 80), 4: ("servo", 10, 1100)}
    while True:
        msg = await gcs.expect((*REQUESTS, "MISSION_ACK"))
        if msg.get_type() == "MISSION_ACK":
            break
        kind, a, b = plan.get(msg.seq, ("wp", 0, 0))
        if kind == "wp":
            gcs.item(msg.seq, a, b)
        else:
            gcs.item(msg.seq, command=183, frame=mav.MAV_FRAME_MISSION, p1=a, p2=b)
    assert await gcs.command(400, 1) == mav.MAV_RESULT_ACCEPTED
    assert await gcs.command(300, 0, 0) == mav.MAV_RESULT_ACCEPTED
    reached = [(await gcs.expect("MISSION_ITEM_REACHED", 20)).seq for _ in range(2)]
    assert reached == [1, 3]
    on, off = mock.world.spray.segments("asv1")[0]
    assert off is not None and on.north_m == pytest.approx(40, abs=mock.wp_radius_m + 1)
    assert mock.world.spray.total_kg("asv1") > 0
    assert all(d.time_s <= off.time_s + 0.5 for d in mock.world.spray.drops)


async def test_gps_loss_puts_a_driving_boat_in_hold(boat_gcs: tuple[MockASV, Gcs]) -> None:
    mock, gcs = boat_gcs
    await gcs.command(176, 1, MODES["GUIDED"])
    mock.faults.gps_lost = True
    await asyncio.sleep(0.2)
    assert mock.mode == "HOLD"
    gps = await gcs.expect("GPS_RAW_INT", 2.0)
    assert gps.fix_type < 2


async def test_low_battery_sends_an_armed_boat_home(boat_gcs: tuple[MockASV, Gcs]) -> None:
    mock, gcs = boat_gcs
    await gcs.upload([(0, 300)])
    await gcs.command(400, 1)
    await gcs.command(300, 0, 0)
    mock.faults.battery_pct = 10.0
    await asyncio.sleep(0.2)
    assert mock.mode == "RTL"


async def test_denied_and_ignored_commands(boat_gcs: tuple[MockASV, Gcs]) -> None:
    mock, gcs = boat_gcs
    mock.faults.deny_commands[400] = "DENIED"
    gcs.mav.command_long_send(SYSID, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
    got = await gcs.collect(0.3)
    assert [m.result for m in got if m.get_type() == "COMMAND_ACK"] == [mav.MAV_RESULT_DENIED]
    assert any("PreArm" in str(m.text) for m in got if m.get_type() == "STATUSTEXT")
    assert not mock.armed
    mock.faults.ignore_commands.add(20)
    gcs.mav.command_long_send(SYSID, 1, 20, 0, 0, 0, 0, 0, 0, 0, 0)
    with pytest.raises(TimeoutError):
        await gcs.expect("COMMAND_ACK", 0.5)


# ------------------------------------------------------------------ kinematics (pure)


def drive(state: BoatState, target: tuple[float, float] | None, seconds: float,
          drift: tuple[float, float] = (0.0, 0.0), speed: float = 2.0) -> None:
    for _ in range(int(seconds / 0.1)):
        step_boat(state, target, speed, ROAZ_II, drift, 0.1)


def test_turning_radius_follows_the_yaw_rate_limit() -> None:
    state = BoatState(surge_mps=2.0)
    rates, radii = [], []
    for _ in range(40):                           # a hard left toward a point behind the left shoulder
        step_boat(state, (-1000.0, 400.0), 2.0, ROAZ_II, (0.0, 0.0), 0.1)
        rates.append(abs(state.yaw_rate_rps))
        radii.append(state.surge_mps / max(abs(state.yaw_rate_rps), 1e-9))
    limit = ROAZ_II.cruise_speed_mps / ROAZ_II.turn_radius_m
    assert max(rates) == pytest.approx(limit)     # turns at the limit, never faster
    assert radii[0] == pytest.approx(ROAZ_II.turn_radius_m, rel=0.05)  # at cruise: the profile's radius
    assert state.heading_rad > math.pi            # it has turned left (west of north)


def test_speed_is_limited_and_accelerates_gradually() -> None:
    state = BoatState()
    step_boat(state, (0.0, 1000.0), 9.0, ROAZ_II, (0.0, 0.0), 1.0)
    assert state.surge_mps == pytest.approx(ROAZ_II.accel_mps2)
    drive(state, (0.0, 10000.0), 60.0, speed=9.0)
    assert state.surge_mps == pytest.approx(ROAZ_II.max_speed_mps)


def test_idle_boat_drifts_with_the_current() -> None:
    state = BoatState()
    drive(state, None, 100.0, drift=(0.3, -0.1))
    assert (state.east_m, state.north_m) == (pytest.approx(30.0, abs=0.5), pytest.approx(-10.0, abs=0.5))


async def test_mock_drifts_by_the_world_current_and_wind() -> None:
    world = World(frame=FRAME, clock=SimClock(50.0), current=Vector2(0.2, 0.0), wind=Vector2(0.0, 10.0))
    mock = await MockASV(target=None, home=HOME, world=world).start()
    try:
        start = world.clock.now()
        await asyncio.sleep(0.4)
        elapsed = world.clock.now() - start
    finally:
        await mock.stop()
    assert mock.boat.east_m == pytest.approx(0.2 * elapsed, rel=0.2)
    assert mock.boat.north_m == pytest.approx(0.03 * 10.0 * elapsed, rel=0.2)


def test_faults_default_to_none() -> None:
    faults = AsvFaults()
    assert faults.mission_reject is None and not faults.gps_lost and faults.battery_pct is None
    assert not math.isnan(ROAZ_II.turn_radius_m)
