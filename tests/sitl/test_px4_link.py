"""Px4Link against real PX4 v1.16 SITL: a sortie flown and completed as PX4 ends it, and PX4's refusals.

One PX4 per module (the ``px4`` fixture, speed 4); the tests run in file order on the same vehicle, each
leaving it landed and disarmed. Completion is judged the way PX4 ends a sortie: the current item stays at
the RTL item (count - 1), the vehicle disarms after landing and the mode goes back to Mission.
"""

from __future__ import annotations

import asyncio
import math
from collections.abc import AsyncIterator, Callable

import pytest

from groundstation.errors import CommandDenied, MissionRejected
from groundstation.links.px4 import Px4Link
from groundstation.model import NAN, GeoPoint, MavCmd, MavFrame, Mission, MissionItem, VehicleState

LAT, LON = 41.1770, -8.7150  # the px4 fixture's home (tests/conftest.py SITL_HOME)
M_PER_DEG = 111_320.0
DROPPING = "Dropping subscription callbacks"


def waypoint(north_m: float, east_m: float, alt_m: float = 10.0) -> MissionItem:
    return MissionItem(MavCmd.NAV_WAYPOINT, MavFrame.GLOBAL_RELATIVE_ALT_INT, 0.0, 0.0, 0.0, NAN,
                       LAT + north_m / M_PER_DEG, LON + east_m / (M_PER_DEG * math.cos(math.radians(LAT))), alt_m)


def actuator(on: bool) -> MissionItem:
    return MissionItem(MavCmd.DO_SET_ACTUATOR, MavFrame.MISSION, param1=1.0 if on else 0.0)


RTL = MissionItem(MavCmd.NAV_RETURN_TO_LAUNCH, MavFrame.MISSION)


def mission(*items: MissionItem) -> Mission:
    return Mission("uav1", "uav", GeoPoint(LAT, LON, 0.0), items)


#: One small sortie as the planner writes it: fly to the leg, spray along it, sprayer off, RTL.
SORTIE = mission(waypoint(0.0, 15.0), actuator(True), waypoint(15.0, 15.0), actuator(False), RTL)


class Watch:
    """Every state of ``link.states()``, read by one task; :meth:`until` waits for one that matches."""

    def __init__(self, link: Px4Link) -> None:
        self.seen: list[VehicleState] = []
        self._arrived = asyncio.Event()
        self._task = asyncio.create_task(self._run(link))

    async def _run(self, link: Px4Link) -> None:
        async for state in link.states():
            self.seen.append(state)
            self._arrived.set()

    async def until(self, check: Callable[[VehicleState], bool], timeout_s: float, what: str,
                    since: int | None = None) -> VehicleState:
        index = len(self.seen) if since is None else since
        try:
            async with asyncio.timeout(timeout_s):
                while True:
                    while index < len(self.seen):
                        state = self.seen[index]
                        index += 1
                        if check(state):
                            return state
                    self._arrived.clear()
                    await self._arrived.wait()
        except TimeoutError:
            last = self.seen[-1] if self.seen else None
            raise AssertionError(f"no state with {what} within {timeout_s:.0f} s; last: {last}") from None

    async def stop(self) -> None:
        self._task.cancel()
        await asyncio.gather(self._task, return_exceptions=True)


@pytest.fixture
async def link(px4) -> AsyncIterator[Px4Link]:
    assert px4.home == (LAT, LON)
    link = Px4Link("uav1", px4.api_url)
    await link.connect(timeout_s=60.0)
    yield link
    await link.close()
    assert px4.alive(), "PX4 died while the link talked to it"


async def landed(watch: Watch, timeout_s: float = 120.0) -> VehicleState:
    """After a flight: disarmed on the ground (PX4 disarms by itself once landed)."""
    return await watch.until(lambda s: not s.armed and s.mode != "UNKNOWN", timeout_s, "disarmed")


@pytest.mark.timeout(240)
async def test_upload_verify_fly_and_complete_one_sortie(px4, link: Px4Link, capfd: pytest.CaptureFixture[str]) -> None:
    watch = Watch(link)
    try:
        await link.upload_mission(SORTIE)
        back = await link.download_mission()
        assert [(i.command, i.frame) for i in back.items] == [(i.command, int(i.frame)) for i in SORTIE.items]
        for got, sent in zip(back.items, SORTIE.items):
            if sent.is_global:
                assert (got.lat_deg, got.lon_deg, got.param7) == pytest.approx(
                    (sent.lat_deg, sent.lon_deg, sent.param7), abs=1e-7)
        await link.arm()
        await link.start_mission()  # returns once the heartbeat says MISSION
        start = len(watch.seen)
        await watch.until(lambda s: s.armed and s.mode == "MISSION" and s.alt_m > 5.0, 60, "armed, climbing in MISSION")
        await watch.until(lambda s: s.sprayer_on, 60, "the sprayer on along the leg", since=start)
        await watch.until(lambda s: s.mode == "RETURN_TO_LAUNCH", 90, "RTL at the end of the sortie")
        rtl = await watch.until(lambda s: s.mission_current == len(SORTIE) - 1, 30, "current = the RTL item")
        assert not rtl.sprayer_on
        end = await landed(watch)
        back_in_mission = await watch.until(lambda s: s.mode == "MISSION", 30, "mode back to MISSION after landing",
                                            since=watch.seen.index(end))
        # PX4 ends a sortie there: current stays at the RTL item (count - 1), never count.
        assert back_in_mission.mission_count == len(SORTIE) and back_in_mission.mission_current == len(SORTIE) - 1
        assert all(s.link_ok for s in watch.seen), "the link reported the heartbeat lost during the flight"
        flown = [s for s in watch.seen[start:] if math.isfinite(s.lat_deg)]
        assert max(s.alt_m for s in flown) > 8.0
        assert max(s.lon_deg for s in flown) > LON + 12.0 / (M_PER_DEG * math.cos(math.radians(LAT)))
        assert max(s.lat_deg for s in flown) > LAT + 12.0 / M_PER_DEG
    finally:
        await watch.stop()
    out, err = capfd.readouterr()
    assert DROPPING not in out + err, "MAVSDK dropped telemetry callbacks: the link does not keep up with PX4"


@pytest.mark.timeout(240)
async def test_identical_reupload_flies_from_item_0(px4, link: Px4Link) -> None:
    """PX4 keeps its current item when the same mission comes again (here: the RTL item, from the sortie
    flown before); the link sets it to 0, so the sortie is flown again instead of returning at once."""
    watch = Watch(link)
    try:
        await link.upload_mission(SORTIE)
        await link.upload_mission(SORTIE)
        await watch.until(lambda s: s.mission_count == len(SORTIE) and s.mission_current == 0, 20, "current item 0")
        await link.arm()
        await link.start_mission()
        start = len(watch.seen)
        first_wp = await watch.until(lambda s: s.mission_current >= 1, 60, "past the first waypoint", since=start)
        # the sprayer-on item after the first waypoint (PX4 may report it for a moment) or the leg, not the RTL item
        assert first_wp.mode == "MISSION" and first_wp.mission_current in (1, 2), first_wp
        leg = await watch.until(lambda s: s.mission_current >= 2, 60, "on the leg", since=start)
        assert leg.mission_current in (2, 3), leg  # the leg or the sprayer-off item at its end: still the sortie
        assert not any(s.mode == "RETURN_TO_LAUNCH" for s in watch.seen[start:watch.seen.index(leg)])
        await watch.until(lambda s: s.mode == "RETURN_TO_LAUNCH" and s.mission_current == len(SORTIE) - 1, 90,
                          "RTL at the end")
        await landed(watch)
    except BaseException:
        await _bring_down(link, watch)  # the next test of this PX4 must find it on the ground, not mid-sortie
        raise
    finally:
        await watch.stop()


async def _bring_down(link: Px4Link, watch: Watch) -> None:
    """After a failed flight: return to launch and wait until it is disarmed on the ground (best effort)."""
    try:
        if watch.seen and watch.seen[-1].armed:
            await link.return_to_launch()
            await landed(watch)
    except Exception:  # noqa: BLE001 - the test's own failure is the one to report
        pass


async def test_do_item_with_a_global_frame_is_refused_and_px4_keeps_its_mission(link: Px4Link) -> None:
    await link.upload_mission(SORTIE)
    bad_item = MissionItem(MavCmd.DO_SET_ACTUATOR, MavFrame.GLOBAL_RELATIVE_ALT, param1=1.0, param5=LAT, param6=LON,
                           param7=10.0)
    bad = mission(waypoint(0.0, 10.0), bad_item, waypoint(10.0, 10.0), RTL)
    with pytest.raises(MissionRejected) as err:
        await link.upload_mission(bad)
    message = str(err.value)
    assert err.value.result == "UNSUPPORTED"
    assert "frame 2 MISSION" in message and "item 1" in message and "keeps its previous mission" in message
    assert "Invalid item" in message  # PX4's own words, sent after its MISSION_ACK
    held = await link.download_mission()
    assert [(i.command, i.frame) for i in held.items] == [(i.command, int(i.frame)) for i in SORTIE.items]


async def test_servo_item_is_refused_naming_the_command_not_the_frame(link: Px4Link) -> None:
    await link.upload_mission(SORTIE)
    servo = mission(waypoint(0.0, 10.0), MissionItem(MavCmd.DO_SET_SERVO, MavFrame.MISSION, param1=9, param2=1900),
                    waypoint(10.0, 10.0), RTL)
    with pytest.raises(MissionRejected) as err:
        await link.upload_mission(servo)
    message = str(err.value)
    assert err.value.result == "UNSUPPORTED"
    assert "DO_SET_SERVO (183)" in message and "DO_SET_ACTUATOR (187)" in message and "frame 2" not in message
    assert len((await link.download_mission()).items) == len(SORTIE)


@pytest.mark.timeout(120)
async def test_arming_denied_quotes_px4s_own_reason_never_an_older_text(link: Px4Link) -> None:
    """PX4 refuses to arm in LAND mode on the ground and says why after the ACK; the text before it (the
    refused upload's "IGN MISSION_ITEM: Invalid item") must not be quoted."""
    bad = mission(waypoint(0.0, 10.0), MissionItem(MavCmd.DO_SET_ACTUATOR, MavFrame.GLOBAL, param1=1.0, param5=LAT,
                                                   param6=LON, param7=10.0), RTL)
    with pytest.raises(MissionRejected) as rejected:
        await link.upload_mission(bad)
    assert "Invalid item" in str(rejected.value)
    watch = Watch(link)
    try:
        await link.land()  # accepted on the ground: mode LAND, in which PX4 denies arming
        await watch.until(lambda s: s.mode == "LAND" and not s.armed, 20, "LAND mode on the ground")
        with pytest.raises(CommandDenied) as err:
            await link.arm()
        await link.pause()  # leave it in HOLD, where the next test can arm it
        await watch.until(lambda s: s.mode == "HOLD", 20, "HOLD mode on the ground")
    finally:
        await watch.stop()
    message = str(err.value)
    assert err.value.result == "COMMAND_DENIED"
    assert "Vehicle says: 'Arming denied" in message, message
    assert "Invalid item" not in message


@pytest.mark.timeout(300)
async def test_start_right_after_a_large_upload_flies_the_mission(px4, link: Px4Link) -> None:
    """1,500 items, then at once arm and start: start_mission returns only with MISSION mode in the heartbeat
    (retrying while PX4 says Mission is "currently not available"), and the vehicle flies the mission."""
    grid = [waypoint(3.0 * (k % 5), 3.0 * ((k // 5) % 5)) for k in range(1499)]
    big = mission(*grid, RTL)
    watch = Watch(link)
    try:
        await link.upload_mission(big)
        await link.arm()
        await link.start_mission()
        start = len(watch.seen)
        state = await watch.until(lambda s: s.mode == "MISSION" and s.armed, 10, "armed in MISSION", since=start - 1)
        assert state.mission_count == len(big)
        await watch.until(lambda s: s.mission_current >= 2 and s.alt_m > 5.0, 90, "flying the mission (item 2)")
        assert all(s.armed for s in watch.seen[start:]), "PX4 disarmed by itself after the start"
        await link.return_to_launch()
        await landed(watch)
    finally:
        await watch.stop()
    assert "auto preflight disarming" not in px4.console_text().split("Executing Mission")[-1]


@pytest.mark.timeout(180)
async def test_the_service_default_isolated_link_talks_to_real_px4(px4) -> None:
    """The link as the service wires it (MAVSDK in its own process): connect, upload, verify, download."""
    from groundstation.links.isolated import IsolatedLink

    link = IsolatedLink("uav1", "uav", "groundstation.links.px4:Px4Link", {"vehicle_id": "uav1", "url": px4.api_url})
    try:
        await link.connect(timeout_s=60.0)
        assert link.home is not None and abs(link.home.lat_deg - LAT) < 1e-4
        await link.upload_mission(SORTIE)
        held = await link.download_mission()
        assert [(i.command, i.frame) for i in held.items] == [(i.command, int(i.frame)) for i in SORTIE.items]
        assert link.restarts == 0
    finally:
        await link.close()
    assert px4.alive()
