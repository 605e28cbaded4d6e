"""One set of probes, two autopilots: the project's mock PX4 must answer as real PX4 v1.16 SITL does.

Every expected answer below was measured on real PX4 v1.16 SITL (SIH quadrotor, ``--speed 4``) with these
same probes; the mock was then fixed until it gives the same. The numbers in the test names are the
differences listed in issue #11; docs/vehicles.md has the table.
"""

from __future__ import annotations

import asyncio
import math
import time

import pytest

from groundstation.links.px4 import Px4Link, to_raw_items
from groundstation.model import GeoPoint, Mission, MissionItem
from probes import INT32_MIN, NAN, Gcs, actuator, mav, rtl, waypoint
from targets import Target

ACCEPTED, TEMP_REJECTED, DENIED, UNSUPPORTED = (mav.MAV_RESULT_ACCEPTED, mav.MAV_RESULT_TEMPORARILY_REJECTED,
                                                mav.MAV_RESULT_DENIED, mav.MAV_RESULT_UNSUPPORTED)


def sortie(home: tuple[float, float]) -> list[tuple]:
    """Waypoint, sprayer on, waypoint, sprayer off, waypoint, RTL: the shape of a planned sortie."""
    return [waypoint(home, 30, 0), actuator(True), waypoint(home, 60, 0), actuator(False), waypoint(home, 60, 20),
            rtl()]


#: How long (s, wall) a probe listens after the ACK for the STATUSTEXT saying why. Real PX4 v1.16 sends the
#: reason around its ACK, mostly after it, but "Mission start denied! No valid mission" was also seen *before*
#: the ACK (twice on 2026-12-24, once in a clean-clone run): the probes judge the texts from the command's send
#: to the end of this window, as the links do (a reason is what comes after the command was sent).
REASON_WINDOW_S = 6.0


def joined(texts: list[str]) -> str:
    """STATUSTEXT chunks as one text (PX4 splits texts over 50 bytes)."""
    return "".join(texts)


# ----------------------------------------------------------------------------- start


def test_17_start_texts_end_in_a_tab_and_none_keeps_the_vehicle_from_arming(target: Target, gcs: Gcs) -> None:
    """A preflight text at start (PX4: "Preflight: GPS Vertical Pos Drift too high" while its EKF settles) is
    transient: once the vehicle is up, arming is accepted."""
    # PX4's texts end in a tab, except its preflight health reports (measured: "Preflight: GPS Vertical Pos
    # Drift too high" came without one, a few seconds after "Ready for takeoff!")
    assert all(text.endswith("\t") for text in target.startup_texts
               if len(text) < 50 and not text.startswith("Preflight")), target.startup_texts
    refusals = []
    deadline = time.monotonic() + 90.0
    while (answer := gcs.arm()).result != ACCEPTED and time.monotonic() < deadline:
        refusals.append((answer.result_name, answer.texts_after_ack()))
        gcs.wait_sim(2.0)
    assert answer.result == ACCEPTED, f"still refused after 90 s: {refusals[-3:]}"
    assert all(any("Preflight" in t for t in texts) for _, texts in refusals if texts), refusals
    assert gcs.arm(False).result == ACCEPTED
    gcs.wait_until(lambda: not gcs.armed, 10.0, "disarmed")


# ----------------------------------------------------------------------------- modes and commands


def test_01_mission_mode_without_a_mission_on_the_ground_is_accepted(gcs: Gcs) -> None:
    assert gcs.clear() == mav.MAV_MISSION_ACCEPTED
    assert gcs.set_mode("MISSION").result == ACCEPTED
    gcs.wait_until(lambda: gcs.mode == "MISSION", 15.0, "mode MISSION")


def test_02_14_mission_start_without_a_mission_is_denied_with_the_reason_after_the_ack(gcs: Gcs) -> None:
    gcs.clear()
    answer = gcs.command(mav.MAV_CMD_MISSION_START, 0, 0, text_window_s=REASON_WINDOW_S)
    assert answer.result == DENIED
    assert answer.texts == ["Mission start denied! No valid mission\t"], answer.sequence     # before or after the ACK


def test_03_14_arming_in_mission_mode_without_a_mission_is_denied_after_the_ack(gcs: Gcs) -> None:
    gcs.clear()
    assert gcs.set_mode("MISSION").result == ACCEPTED
    answer = gcs.arm(text_window_s=REASON_WINDOW_S)
    assert answer.result == TEMP_REJECTED
    assert joined(answer.texts) == "Arming denied: Resolve system health failures first\t", answer.sequence
    assert not gcs.armed


@pytest.mark.parametrize("mode", ["STABILIZED", "MANUAL", "POSCTL", "TAKEOFF", "RTL", "LAND", "MISSION", "LOITER"])
def test_04_every_mode_is_accepted_on_the_ground_without_rc(gcs: Gcs, mode: str) -> None:
    assert gcs.set_mode(mode).result == ACCEPTED
    gcs.wait_until(lambda: gcs.mode == mode, 15.0, f"mode {mode}")
    assert not gcs.armed


def test_05_takeoff_while_disarmed_is_accepted_and_selects_takeoff(gcs: Gcs) -> None:
    answer = gcs.command(mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, NAN, NAN, NAN, NAN)
    assert answer.result == ACCEPTED
    gcs.wait_until(lambda: gcs.mode == "TAKEOFF", 15.0, "mode TAKEOFF")
    gcs.wait_sim(2.0)
    assert not gcs.armed


def test_06_servo_is_unsupported_as_a_command_the_actuator_is_accepted(gcs: Gcs) -> None:
    assert gcs.command(mav.MAV_CMD_DO_SET_SERVO, 9, 1900).result == UNSUPPORTED
    assert gcs.command(mav.MAV_CMD_DO_SET_ACTUATOR, 0, NAN, NAN, NAN, NAN, NAN, 0).result == ACCEPTED
    assert gcs.command(mav.MAV_CMD_DO_SET_MISSION_CURRENT, 1).result == UNSUPPORTED


# ----------------------------------------------------------------------------- mission protocol


ARM_ITEM = (mav.MAV_FRAME_MISSION, mav.MAV_CMD_COMPONENT_ARM_DISARM, (1.0, 0.0, 0.0, 0.0), 0, 0, 0.0)
SERVO_ITEM = (mav.MAV_FRAME_MISSION, mav.MAV_CMD_DO_SET_SERVO, (9.0, 1900.0, 0.0, 0.0), 0, 0, 0.0)
GLOBAL_DO_ITEM = (mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, mav.MAV_CMD_DO_SET_ACTUATOR, (1.0, NAN, NAN, NAN), 0, 0, 0.0)


@pytest.mark.parametrize("bad", [ARM_ITEM, SERVO_ITEM, GLOBAL_DO_ITEM], ids=["arm-item", "servo-item", "global-do"])
def test_07_an_unsupported_item_refuses_the_upload_and_the_old_mission_stays(
        target: Target, gcs: Gcs, bad: tuple) -> None:
    good = sortie(target.home)
    assert gcs.upload(good) == mav.MAV_MISSION_ACCEPTED
    first = len(gcs.texts)
    assert gcs.upload([waypoint(target.home, 10, 0), bad, waypoint(target.home, 20, 0)]) == mav.MAV_MISSION_UNSUPPORTED
    gcs.wait_sim(1.0)
    assert "IGN MISSION_ITEM: Invalid item\t" in gcs.texts[first:]
    assert len(gcs.download()) == len(good)


@pytest.mark.timeout(300)
def test_08_09_capacity_and_mission_mode_right_after_a_large_upload(target: Target, gcs: Gcs) -> None:
    gcs.mav.mission_count_send(gcs.sysid, 1, 10001, 0)
    assert gcs.expect("MISSION_ACK", 5.0).type == mav.MAV_MISSION_NO_SPACE
    items = [waypoint(target.home, 10 + i % 50, (i // 50) * 2.0) for i in range(5000)]
    assert gcs.upload(items, timeout_s=240.0) == mav.MAV_MISSION_ACCEPTED
    assert gcs.set_mode("MISSION").result == ACCEPTED  # disarmed: PX4 takes the mode, it checks when arming
    assert gcs.mission_current().total == 5000


def test_10_the_same_mission_again_keeps_the_current_item_a_new_one_starts_at_the_flagged_item(
        target: Target, gcs: Gcs) -> None:
    first = sortie(target.home)
    other = [waypoint(target.home, 35, 0)] + first[1:]
    assert upload_flagged(gcs, first) == mav.MAV_MISSION_ACCEPTED
    assert current_after(gcs, lambda: set_current(gcs, 4)) == 4
    assert current_after(gcs, lambda: upload_flagged(gcs, first)) == 4        # the same again: kept
    assert current_after(gcs, lambda: upload_flagged(gcs, other)) == 0        # another, item 0 flagged: 0
    assert current_after(gcs, lambda: set_current(gcs, 4)) == 4
    assert current_after(gcs, lambda: gcs.upload(first)) == 4                 # another, none flagged: kept
    assert current_after(gcs, lambda: gcs.upload(first[:3])) == 2             # ... within the new count


def upload_flagged(gcs: Gcs, items: list[tuple]) -> int:
    """Upload with item 0 flagged current, as MAVSDK (and this project's link) send it."""
    gcs.drain(0.2)
    gcs.mav.mission_count_send(gcs.sysid, 1, len(items), 0)
    requested = False
    while True:
        try:
            msg = gcs.expect(("MISSION_REQUEST", "MISSION_REQUEST_INT", "MISSION_ACK"), 10.0)
        except TimeoutError:
            if requested:
                raise
            gcs.mav.mission_count_send(gcs.sysid, 1, len(items), 0)  # the count was not heard: again
            continue
        if msg.get_type() == "MISSION_ACK" and (requested or msg.type != 0):
            return int(msg.type)
        if msg.get_type() == "MISSION_ACK":
            continue
        requested = True
        frame, command, p, x, y, z = items[msg.seq]
        gcs.mav.mission_item_int_send(gcs.sysid, 1, msg.seq, frame, command, int(msg.seq == 0), 1, *p, x, y, z, 0)


def current_after(gcs: Gcs, action: object, expect: int | None = None) -> int:
    """MISSION_CURRENT once the action has had 2 simulated seconds to show (it comes once a simulated second)."""
    action()  # type: ignore[operator]
    gcs.wait_sim(2.0)
    return int(gcs.mission_current().seq)


def set_current(gcs: Gcs, seq: int) -> None:
    """MISSION_SET_CURRENT, sent again until MISSION_CURRENT shows it (a message, not a command: no ACK)."""
    for _ in range(5):
        gcs.set_current(seq)
        try:
            gcs.expect("MISSION_CURRENT", 10.0, where=lambda m: m.seq == seq)
            return
        except TimeoutError:
            continue
    raise TimeoutError(f"MISSION_CURRENT never showed {seq} after MISSION_SET_CURRENT")


def test_16_a_do_item_without_coordinates_downloads_as_int32_min_with_the_int_request(gcs: Gcs, target: Target) -> None:
    """A DO item uploaded with float MISSION_ITEM and x = y = NaN (actuators 5 and 6: no change)."""
    lat, lon = target.home
    gcs.mav.mission_count_send(gcs.sysid, 1, 2, 0)
    while True:
        msg = gcs.expect(("MISSION_REQUEST", "MISSION_REQUEST_INT", "MISSION_ACK"), 10.0)
        if msg.get_type() == "MISSION_ACK":
            assert msg.type == mav.MAV_MISSION_ACCEPTED
            break
        if msg.seq == 0:
            gcs.mav.mission_item_send(gcs.sysid, 1, 0, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT, mav.MAV_CMD_NAV_WAYPOINT,
                                      1, 1, 0, 2, 0, NAN, lat + 1e-4, lon, 10, 0)
        else:
            gcs.mav.mission_item_send(gcs.sysid, 1, 1, mav.MAV_FRAME_MISSION, mav.MAV_CMD_DO_SET_ACTUATOR,
                                      0, 1, 1.0, NAN, NAN, NAN, NAN, NAN, 0.0, 0)
    as_int = gcs.download(use_int=True)
    assert (as_int[1].x, as_int[1].y, as_int[1].z) == (INT32_MIN, INT32_MIN, 0.0)
    assert as_int[1].param1 == 1.0 and math.isnan(as_int[1].param2)
    assert as_int[0].x == round((lat + 1e-4) * 1e7) or abs(as_int[0].x - (lat + 1e-4) * 1e7) < 20
    as_float = gcs.download(use_int=False)
    assert math.isnan(as_float[1].x) and math.isnan(as_float[1].y)


# ----------------------------------------------------------------------------- telemetry


def test_15_telemetry_is_dense(target: Target, gcs: Gcs) -> None:
    """PX4 v1.16 at --speed 4 sends ~1,500 messages a wall second on its API link (GLOBAL_POSITION_INT and
    ATTITUDE_QUATERNION 50 per simulated second, ATTITUDE 100); the mock caps each stream at 200 a wall second."""
    gcs.restore_rates()  # PX4's own rates (the fixture slowed the densest streams)
    gcs.drain(1.0)
    counts, sim_s = gcs.rates(4.0)
    per_wall = {kind: n / 4.0 for kind, n in counts.items()}
    assert per_wall.get("GLOBAL_POSITION_INT", 0) >= 80, per_wall
    assert per_wall.get("ATTITUDE", 0) >= 80, per_wall
    assert sum(per_wall.values()) >= 500, per_wall
    assert sim_s > 8.0  # ~4x: times are simulated
    assert counts["GLOBAL_POSITION_INT"] / sim_s >= 20  # per simulated second
    for kind in ("HEARTBEAT", "SYS_STATUS", "EXTENDED_SYS_STATE", "GPS_RAW_INT", "VFR_HUD", "LOCAL_POSITION_NED",
                 "ATTITUDE_QUATERNION", "HIGHRES_IMU", "ODOMETRY", "ALTITUDE", "MISSION_CURRENT"):
        assert counts[kind] > 0, f"no {kind} in 4 s: {per_wall}"


# ----------------------------------------------------------------------------- a sortie


@pytest.mark.timeout(300)
def test_11_12_13_a_sortie_as_px4_flies_it(target: Target, gcs: Gcs) -> None:
    """MISSION_CURRENT (mostly) skips DO items; MISSION_ITEM_REACHED names the DO item after each waypoint, repeated,
    never the RTL item; at the end the current item stays at the RTL item, the mode goes back to Mission,
    disarmed."""
    items = sortie(target.home)
    gcs.set_param("RTL_RETURN_ALT", 15.0)
    gcs.set_param("RTL_DESCEND_ALT", 10.0)
    assert upload_flagged(gcs, items) == mav.MAV_MISSION_ACCEPTED
    gcs.wait_sim(1.0)
    gcs.current.clear()
    gcs.reached.clear()
    assert gcs.arm().result == ACCEPTED
    assert gcs.set_mode("MISSION").result == ACCEPTED
    modes = []
    gcs.wait_until(lambda: record(modes, gcs.mode) and gcs.armed, 10.0, "armed")
    gcs.wait_until(lambda: record(modes, gcs.mode) and not gcs.armed, 240.0, "landed and disarmed")
    gcs.wait_sim(4.0)
    record(modes, gcs.mode)
    final = gcs.mission_current()
    # Every waypoint and the RTL item become current, in order. A DO item runs at once and is current for less
    # than PX4's MISSION_CURRENT period, so PX4 mostly skips it (0, 2, 4, 5), but on a quiet machine real PX4
    # was also seen reporting it (0, 1, 2, 3, 4, 5, in a clean-clone run): either is PX4's answer.
    assert gcs.current == sorted(set(gcs.current)) and {0, 2, 4, 5} <= set(gcs.current) <= set(range(6)), gcs.current
    assert dedup(gcs.reached) == [1, 3, 4]
    assert len(gcs.reached) > 3  # repeated
    assert modes == ["MISSION", "RTL", "MISSION"]
    assert (final.seq, final.total) == (len(items) - 1, len(items))
    assert not gcs.armed


def record(modes: list[str], mode: str) -> bool:
    if not modes or modes[-1] != mode:
        modes.append(mode)
    return True


def dedup(values: list[int]) -> list[int]:
    return [v for i, v in enumerate(values) if i == 0 or values[i - 1] != v]


# ----------------------------------------------------------------------------- through the project's link


def mission_of(target: Target, n_first: float = 30.0) -> Mission:
    """The sortie of :func:`sortie` as the project's Mission (what the planner writes)."""
    lat, lon = target.home
    east = 111_320.0 * math.cos(math.radians(lat))

    def wp(north: float, east_m: float) -> MissionItem:
        return MissionItem(int(mav.MAV_CMD_NAV_WAYPOINT), int(mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT), 0.0, 2.0, 0.0,
                           NAN, lat + north / 111_320.0, lon + east_m / east, 10.0)

    def act(on: bool) -> MissionItem:
        return MissionItem(int(mav.MAV_CMD_DO_SET_ACTUATOR), int(mav.MAV_FRAME_MISSION), 1.0 if on else 0.0,
                           NAN, NAN, NAN, 0.0, 0.0, 0.0)

    back = MissionItem(int(mav.MAV_CMD_NAV_RETURN_TO_LAUNCH), int(mav.MAV_FRAME_MISSION), 0, 0, 0, 0, 0, 0, 0)
    items = (wp(n_first, 0), act(True), wp(60, 0), act(False), wp(60, 20), back)
    return Mission("uav1", "uav", GeoPoint(lat, lon), items)


async def connected(target: Target) -> Px4Link:
    link = Px4Link("uav1", target.url)
    await link.connect(timeout_s=60.0)
    return link


@pytest.mark.timeout(200)
async def test_10_link_the_same_mission_again_keeps_the_current_item(target: Target) -> None:
    link = await connected(target)
    try:
        progress: list[tuple[int, int]] = []
        watch = asyncio.create_task(collect(link, progress))
        # MAVSDK's own mission_raw calls under the link (the link itself sets item 0 after its uploads)
        plugin = link._mission
        await retried(lambda: plugin.upload_mission(to_raw_items(mission_of(target))))
        await retried(lambda: plugin.set_current_mission_item(3))
        assert await settled(progress) == (3, 6)
        await retried(lambda: plugin.upload_mission(to_raw_items(mission_of(target))))
        assert await settled(progress) == (3, 6)
        await retried(lambda: plugin.upload_mission(to_raw_items(mission_of(target, n_first=35.0))))
        assert await settled(progress) == (0, 6)
        watch.cancel()
    finally:
        await link.close()


@pytest.mark.timeout(200)
async def test_01_link_starting_an_empty_mission_on_the_ground_is_accepted(target: Target) -> None:
    """MAVSDK's start_mission is a switch to Mission mode: PX4 takes it on the ground (it checks when arming;
    MAVSDK's own arm() then switches to Hold first, so arming in Mission mode is probed over raw MAVLink, 03)."""
    link = await connected(target)
    try:
        states: list[tuple[str, bool]] = []
        follow = asyncio.create_task(collect_states(link, states))
        await link.clear_mission()
        await link._mission.start_mission()  # MAVSDK's own call (the link's start_mission has its own policy)
        async with asyncio.timeout(10.0):
            while not states or states[-1] != ("MISSION", False):
                await asyncio.sleep(0.1)
        follow.cancel()
        await link._mission.pause_mission()  # back to Hold
    finally:
        await link.close()


@pytest.mark.timeout(300)
async def test_13_link_a_sortie_ends_at_the_rtl_item_disarmed_in_mission_mode(target: Target) -> None:
    link = await connected(target)
    try:
        progress: list[tuple[int, int]] = []
        states: list[tuple[str, bool]] = []
        watch = asyncio.create_task(collect(link, progress))
        follow = asyncio.create_task(collect_states(link, states))
        await retried(lambda: link.upload_mission(mission_of(target)))
        await link.arm()
        await link.start_mission()
        async with asyncio.timeout(240.0):
            while not (states and any(armed for _, armed in states) and not states[-1][1]):
                await asyncio.sleep(0.2)
        await asyncio.sleep(3.0)
        watch.cancel()
        follow.cancel()
        assert progress[-1] == (5, 6) and (6, 6) not in progress
        assert dedup_pairs(states)[-1] == ("MISSION", False)
        assert "RETURN_TO_LAUNCH" in [mode for mode, _ in states]
    finally:
        await link.close()


async def collect(link: Px4Link, out: list[tuple[int, int]]) -> None:
    async for state in link.mission_progress():
        out.append((state.mission_current, state.mission_count))


async def collect_states(link: Px4Link, out: list[tuple[str, bool]]) -> None:
    async for state in link.states():
        if not out or out[-1] != (state.mode, state.armed):
            out.append((state.mode, state.armed))


async def retried(call: object, attempts: int = 3) -> object:
    """A MAVSDK transfer, once more when it timed out: MAVSDK's own transfer timeouts are a few wall seconds,
    and a busy machine can stall PX4 SITL that long (the result is then the same: the vehicle keeps its mission)."""
    for attempt in range(attempts):
        try:
            return await call()  # type: ignore[operator]
        except Exception as exc:  # MissionRawError TIMEOUT, or the link's LinkTimeout
            if "TIMEOUT" not in repr(exc).upper() or attempt == attempts - 1:
                raise
    raise AssertionError("unreachable")


async def settled(progress: list[tuple[int, int]], wait_s: float = 4.0) -> tuple[int, int] | None:
    """The mission progress once it has had ``wait_s`` seconds to arrive."""
    deadline = time.monotonic() + wait_s
    while time.monotonic() < deadline:
        await asyncio.sleep(0.1)
    return progress[-1] if progress else None


def dedup_pairs(values: list[tuple[str, bool]]) -> list[tuple[str, bool]]:
    return [v for i, v in enumerate(values) if i == 0 or values[i - 1] != v]
