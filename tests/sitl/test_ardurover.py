"""The ASV link drives real ArduRover 4.5.7 SITL (a motor boat) through a whole border loop.

One boat for the module (``--speed 4``, SERIAL0 to a UDP port the link listens on); the tests run in
order on it: arming refused before the EKF is ready, the GCS failsafe read, a servo channel in use
refused, the planner's loop around a small slick flown with the sprinkler switching, pause / resume,
HOLD + disarm at the end, then RTL, abort, and the GCS failsafe holding the boat when the link goes.
"""

from __future__ import annotations

import asyncio
import contextlib
import math
import time
from collections.abc import AsyncIterator, Iterator
from dataclasses import dataclass, field

import pytest
from shapely.geometry import MultiPolygon, Point

import sitl_support
from groundstation.errors import CommandDenied, MissionRejected
from groundstation.geo import LocalFrame
from groundstation.links.asv import AsvLink, AsvLinkConfig
from groundstation.links.asv_transfer import TransferState
from groundstation.model import ROAZ_II, BorderParams, GeoPoint, MavCmd, MavFrame, Mission, MissionItem, Spill
from groundstation.planning.contour import plan_border
from groundstation.planning.missions import SprinklerServo, asv_mission
from sitl_support import ArduRoverSitl, start_ardurover
from support import free_udp_port

pytestmark = [pytest.mark.asv, pytest.mark.timeout(300)]

HOME = (41.1770, -8.7150)
FRAME = LocalFrame(*HOME)
SLICK = Point(0.0, 90.0).buffer(30.0)          # a round slick 90 m north of home, 30 m radius
AIM, PUMP = 9, 10                               # free channels on the motor boat (SERVO9/10_FUNCTION 0)


@pytest.fixture(scope="module")
def rover(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[ArduRoverSitl, int]]:
    port = free_udp_port()
    owner = request.module.__name__
    boat = start_ardurover(tmp_path_factory.mktemp("ardurover"), HOME, f"udpclient:127.0.0.1:{port}", speed=4.0,
                           owner=owner)
    try:
        yield boat, port
    finally:
        boat.stop()
        sitl_support.RUNNING.get(owner, []).remove(boat)


@contextlib.asynccontextmanager
async def connected(rover: tuple[ArduRoverSitl, int], **overrides: object) -> AsyncIterator[AsvLink]:
    boat, port = rover
    config = AsvLinkConfig(listen=("127.0.0.1", port), command_timeout_s=1.0, arm_wait_s=90.0,
                           **overrides)  # type: ignore[arg-type]
    link = AsvLink("asv1", config)
    try:
        await link.connect(timeout_s=30)
        yield link
    finally:
        await link.close()
    assert boat.alive(), "ArduRover died while the link talked to it"


def loop_mission(home: GeoPoint = GeoPoint(*HOME)) -> tuple[Mission, object]:
    spill = Spill(MultiPolygon([SLICK]), FRAME, name="sitl-round")
    plan = plan_border(spill, ROAZ_II, BorderParams(border_offset_m=10.0, spacing_m=30.0), start_enu=(0.0, 0.0))
    mission = asv_mission(plan, FRAME, home, sprinkler_servo=SprinklerServo(AIM), pump_servo=PUMP)
    return mission, plan


@dataclass
class Track:
    """What the link reported while the boat sailed: ENU positions in AUTO, modes, servo outputs."""

    points: list[tuple[float, float]] = field(default_factory=list)
    modes: list[str] = field(default_factory=list)
    pump: set[int] = field(default_factory=set)
    aim: set[int] = field(default_factory=set)


async def record(link: AsvLink, track: Track) -> None:
    async for state in link.states():
        if not track.modes or track.modes[-1] != state.mode:
            track.modes.append(state.mode)
        track.pump.add(link.servo_pwm.get(PUMP, 0))
        track.aim.add(link.servo_pwm.get(AIM, 0))
        if state.mode == "AUTO" and state.armed and math.isfinite(state.lat_deg):
            east, north = FRAME.to_enu(state.lon_deg, state.lat_deg)
            track.points.append((float(east), float(north)))


async def until(predicate: object, timeout_s: float, what: str) -> None:
    deadline = time.monotonic() + timeout_s
    while not predicate():  # type: ignore[operator]
        if time.monotonic() > deadline:
            raise AssertionError(f"not within {timeout_s:g} s: {what}")
        await asyncio.sleep(0.05)


def winding_turns(points: list[tuple[float, float]], centre: tuple[float, float]) -> float:
    angles = [math.atan2(n - centre[1], e - centre[0]) for e, n in points]
    total = sum((b - a + math.pi) % (2 * math.pi) - math.pi for a, b in zip(angles, angles[1:]))
    return abs(total) / (2 * math.pi)


# ------------------------------------------------------------------ on a fresh boat


async def test_arming_before_the_ekf_is_ready_is_refused_with_the_boats_words_then_waits(rover) -> None:
    async with connected(rover) as link:
        assert (link.snapshot.link_ok, link.target_system) == (True, 1)
        with pytest.raises(CommandDenied) as early:
            await link.arm(wait_s=0.0)
        start = time.monotonic()
        await link.arm()                                    # retries until the EKF uses GPS
        waited_s = time.monotonic() - start
        await until(lambda: link.snapshot.armed, 10, "armed in the heartbeat")
        await link.disarm()
        await until(lambda: not link.snapshot.armed, 10, "disarmed in the heartbeat")
    assert early.value.result == "FAILED"
    assert "Arm: " in str(early.value), str(early.value)     # e.g. "Arm: Gyros not healthy", "Arm: Accels inconsistent"
    print(f"early refusal: {early.value}\narmed after waiting {waited_s:.1f} s")


async def test_the_gcs_failsafe_is_read_on_connect_and_is_off_by_default(rover) -> None:
    async with connected(rover) as link:
        failsafe = link.gcs_failsafe
    assert failsafe is not None and failsafe.off
    assert (failsafe.enabled, failsafe.timeout_s, failsafe.action) == (0, 5.0, 2)
    assert "OFF" in failsafe.describe() and "carries on" in failsafe.describe()


async def test_a_sprinkler_on_a_channel_in_use_is_refused_before_anything_is_sent(rover) -> None:
    mission, _ = loop_mission()
    steering = MissionItem(int(MavCmd.DO_SET_SERVO), int(MavFrame.MISSION), 1.0, 1900.0)   # SERVO1 = steering
    bad = Mission("asv1", "asv", mission.home, mission.items[:2] + (steering,) + mission.items[2:])
    async with connected(rover) as link:
        await link.upload_mission(mission)
        count_before = link.snapshot.mission_count
        with pytest.raises(MissionRejected) as err:
            await link.upload_mission(bad)
        held = await link.download_mission()
    assert err.value.result == "SERVO_IN_USE" and "\n" not in str(err.value)
    assert "channel 1 is in use (SERVO1_FUNCTION = 26, GroundSteering)" in str(err.value)
    assert len(held.items) == count_before == len(mission.items)      # the good mission is still there


# ------------------------------------------------------------------ the loop


async def test_the_border_loop_is_flown_on_real_ardurover(rover) -> None:
    mission, plan = loop_mission(home=GeoPoint(HOME[0] + 0.01, HOME[1]))     # item 0 1.1 km off: ignored
    track = Track()
    async with connected(rover) as link:
        await link.upload_mission(mission)
        start = FRAME.to_enu(link.snapshot.lon_deg, link.snapshot.lat_deg)
        assert link.transfer_state is TransferState.DONE        # verified by download (home replaced, DO frame 0)
        held = await link.download_mission()
        recorder = asyncio.create_task(record(link, track))
        try:
            await link.start_mission()
            navs = link.progress.nav_items
            await until(lambda: len(link.progress.reached) >= 2, 60, "two waypoints reached")
            await link.pause()
            await until(lambda: link.snapshot.mode == "HOLD", 10, "HOLD in the heartbeat")
            paused_at = list(link.progress.reached)
            await asyncio.sleep(2.0)                             # 8 s simulated: no waypoint while holding
            assert link.progress.reached == paused_at
            await link.resume()
            await until(lambda: link.snapshot.mode == "AUTO", 10, "AUTO again")
            await asyncio.wait_for(link.finished.wait(), 120)
            await until(lambda: not link.snapshot.armed and link.snapshot.mode == "HOLD", 10, "HOLD and disarmed")
            await until(lambda: link.servo_pwm.get(PUMP) == 1100, 10, f"pump off in SERVO_OUTPUT_RAW ({link.servo_pwm})")
            track.pump.add(link.servo_pwm[PUMP])
        finally:
            recorder.cancel()
        here = FRAME.to_enu(link.snapshot.lon_deg, link.snapshot.lat_deg)
        home = (await link.download_mission()).home                # set by now (the upload may precede it)
        texts = [t for _, _, t in link.status_texts]
    do_frames = {item.frame for item in held.items if item.command == MavCmd.DO_SET_SERVO}
    assert do_frames == {0}                                       # sent in frame 2, stored without a frame
    # item 0 is the boat's own home (where it was armed; a disarmed Rover moves its home along with it), not ours
    home_enu = FRAME.to_enu(home.lon_deg, home.lat_deg)
    assert min(math.dist(home_enu, start), math.dist(home_enu, here)) < 20.0, (home_enu, start, here)
    assert set(navs) <= set(link.progress.reached), (navs, link.progress.reached)
    assert "HOLD and disarmed" in link.finish_note
    assert "Mission Complete" in texts
    assert {1900, 1100} <= track.pump          # pump on, then off (sent by the link: ArduRover skips that last DO item)
    aims = {pwm for pwm in track.aim if pwm}
    assert len(aims) >= 2, track.aim                              # the aim servo moved between legs
    clearance = min(SLICK.distance(Point(p)) for p in track.points)
    turns = winding_turns(track.points, (0.0, 90.0))
    print(f"{len(mission.items)} items, {len(navs)} waypoints reached {link.progress.reached}; "
          f"min clearance {clearance:.1f} m (offset 10 m); {turns:.2f} turns round the slick; pump {sorted(track.pump)}, "
          f"aim {sorted(aims)}; modes {track.modes}; {link.finish_note}")
    assert clearance >= 5.0
    assert turns >= 0.95
    assert plan.metrics  # the plan the boat flew came from the project's offset planner


async def test_rtl_and_abort_on_real_ardurover(rover) -> None:
    async with connected(rover) as link:
        await link.upload_mission(loop_mission()[0])
        await link.start_mission()
        await until(lambda: link.snapshot.ground_speed_mps > 1.0, 30, "under way")
        await link.return_to_launch()
        await until(lambda: link.snapshot.mode == "RTL", 10, "RTL in the heartbeat")
        await link.abort()
        await until(lambda: link.snapshot.mode == "HOLD", 10, "HOLD in the heartbeat")
        await link.disarm()
        await until(lambda: not link.snapshot.armed, 10, "disarmed")


async def test_a_lost_link_holds_the_boat_once_the_gcs_failsafe_is_set(rover) -> None:
    boat, port = rover
    # FS_GCS_TIMEOUT counts simulated time: 5 s at --speed 4 is 1.25 s wall, so heartbeat 4 times a second
    async with connected(rover, set_gcs_failsafe_s=5.0, heartbeat_interval_s=0.25) as link:
        failsafe = link.gcs_failsafe
        await link.upload_mission(loop_mission()[0])
        await link.start_mission()
        await until(lambda: link.snapshot.mode == "AUTO" and link.snapshot.armed, 10, "armed in AUTO")
    # the ground station is gone: listen on its port without sending anything
    modes = await listen_modes(port, seconds=6.0)
    assert failsafe is not None and not failsafe.off and failsafe.timeout_s == 5.0 and failsafe.action == 2
    assert 4 in modes, f"the boat never switched to HOLD without its GCS; modes seen {modes}"
    async with connected(rover) as link:                # take it back and make it safe
        await link.disarm()
        await until(lambda: not link.snapshot.armed, 10, "disarmed")
        texts = [t for _, _, t in link.status_texts]
    print(f"modes without the GCS: {modes}; texts after: {texts[-5:]}")


async def listen_modes(port: int, seconds: float) -> list[int]:
    from pymavlink.dialects.v20 import ardupilotmega as mavlink

    codec = mavlink.MAVLink(None)
    codec.robust_parsing = True
    modes: list[int] = []

    class Sink(asyncio.DatagramProtocol):
        def datagram_received(self, data: bytes, addr: tuple[str, int]) -> None:
            for msg in codec.parse_buffer(data) or ():
                if msg.get_type() == "HEARTBEAT" and msg.get_srcSystem() == 1 and (not modes or modes[-1] != msg.custom_mode):
                    modes.append(int(msg.custom_mode))

    transport, _ = await asyncio.get_running_loop().create_datagram_endpoint(Sink, local_addr=("127.0.0.1", port))
    try:
        await asyncio.sleep(seconds)
    finally:
        transport.close()
        await asyncio.sleep(0)             # closed on the next loop pass: then the port is free again
    return modes
