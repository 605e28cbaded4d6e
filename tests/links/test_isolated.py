"""IsolatedLink: the PX4 link (MAVSDK) in its own supervised process, against the mock PX4 on real loopback UDP.

The child process is killed for real (SIGKILL, SIGSEGV, SIGSTOP for a hang) in the middle of a command:
the service side gets a clean typed error naming what happened, the other vehicle's link carries on, and
the link comes back (new process, connected, re-synced) for the next call.
"""

from __future__ import annotations

import asyncio
import math
import os
import signal
from collections.abc import AsyncIterator

import pytest

from support import free_udp_port
from groundstation.errors import LinkError
from groundstation.geo import LEIXOES_LAT, LEIXOES_LON
from groundstation.links.base import VehicleLink
from groundstation.links.isolated import DIED, IsolatedLink
from groundstation.links.px4 import Px4Timeouts
from groundstation.model import NAN, GeoPoint, MavCmd, MavFrame, Mission, MissionItem, VehicleState
from groundstation.sim.px4 import MockPX4, Px4Config
from groundstation.sim.world import SimClock, World

HOME = GeoPoint(LEIXOES_LAT, LEIXOES_LON, 0.0)


def mission(n_items: int) -> Mission:
    """``n_items`` - 1 waypoints on a 10 m grid north-east of home, then RTL."""
    items = [MissionItem(MavCmd.NAV_WAYPOINT, MavFrame.GLOBAL_RELATIVE_ALT_INT, 0.0, 0.0, 0.0, NAN,
                         LEIXOES_LAT + 10.0 * (k % 7) / 111_000.0,
                         LEIXOES_LON + 10.0 * (k // 7 % 7) / (111_000.0 * math.cos(math.radians(LEIXOES_LAT))), 10.0)
             for k in range(n_items - 1)]
    return Mission("uav1", "uav", HOME, (*items, MissionItem(MavCmd.NAV_RETURN_TO_LAUNCH, MavFrame.MISSION)))


async def start_pair(vehicle_id: str = "uav1", hang_s: float = 15.0) -> tuple[MockPX4, IsolatedLink]:
    port = free_udp_port()
    mock = await MockPX4(World(clock=SimClock(speed=5.0)), Px4Config(vehicle_id=vehicle_id,
                                                                    target=("127.0.0.1", port))).start()
    link = IsolatedLink(vehicle_id, "uav", "groundstation.links.px4:Px4Link",
                        {"vehicle_id": vehicle_id, "url": f"udpin://127.0.0.1:{port}",
                         "timeouts": Px4Timeouts(command_s=8.0)}, hang_s=hang_s)
    await link.connect(timeout_s=30.0)
    return mock, link


@pytest.fixture
async def pair() -> AsyncIterator[tuple[MockPX4, IsolatedLink]]:
    mock, link = await start_pair()
    yield mock, link
    await link.close()
    await mock.stop()


async def next_state(stream: AsyncIterator[VehicleState], timeout_s: float = 20.0) -> VehicleState:
    return await asyncio.wait_for(anext(stream), timeout_s)


async def test_isolated_link_is_a_vehicle_link_that_uploads_verifies_and_streams(
        pair: tuple[MockPX4, IsolatedLink]) -> None:
    mock, link = pair
    assert isinstance(link, VehicleLink)
    assert link.home is not None and link.home.lat_deg == pytest.approx(LEIXOES_LAT, abs=1e-6)
    assert link.child_pid is not None and link.child_pid != os.getpid()
    await link.upload_mission(mission(12))
    assert len(mock.mission.mission) == 12
    assert len((await link.download_mission()).items) == 12
    stream = aiter(link.states())
    try:
        while not math.isfinite((state := await next_state(stream)).lat_deg):
            pass  # the first states may carry only mode / arming, before the first position
        assert state.vehicle_id == "uav1" and state.lat_deg == pytest.approx(LEIXOES_LAT, abs=1e-4)
        await link.arm()
        await link.start_mission()
        while not ((state := await next_state(stream)).armed and state.mode == "MISSION"):
            pass
    finally:
        await stream.aclose()


async def _upload_in_flight(mock: MockPX4, link: IsolatedLink, items: int) -> asyncio.Task[None]:
    """An upload the mock stalls (it cuts its link after 40 items for 10 s), started and seen stalling."""
    mock.faults.mission.drop_link_after_items, mock.faults.mission.drop_link_s = 40, 10.0
    upload = asyncio.create_task(link.upload_mission(mission(items)))
    async with asyncio.timeout(20):
        while mock.endpoint.counters.dropped_in == 0:
            await asyncio.sleep(0.02)
    return upload


@pytest.mark.timeout(120)
@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGSEGV])
async def test_child_killed_mid_upload_gives_a_clean_error_and_the_link_comes_back(
        pair: tuple[MockPX4, IsolatedLink], sig: signal.Signals) -> None:
    mock, link = pair
    await link.upload_mission(mission(9))
    stream = aiter(link.states())
    await next_state(stream)
    upload = await _upload_in_flight(mock, link, 300)
    pid = link.child_pid
    assert pid is not None
    os.kill(pid, sig)
    with pytest.raises(LinkError) as err:
        await asyncio.wait_for(upload, 10)
    assert err.value.result == DIED
    message = str(err.value)
    assert f"died of {sig.name}" in message and "mission upload failed" in message and "unknown" in message
    with pytest.raises(LinkError) as ended:  # the state stream ends with the same cause
        while True:
            await next_state(stream, 10)
    assert ended.value.result == DIED
    # What the service's supervisor does next: connect again; the link is back in a new process.
    mock.faults.mission.drop_link_after_items = None
    await asyncio.sleep(10.5)  # the mock's own link cut ends (a fault of the mock, not of the link)
    await link.connect(timeout_s=30.0)
    assert link.restarts == 1 and link.child_pid not in (None, pid)
    assert f"died of {sig.name}" in link.last_crash
    assert len(mock.mission.mission) == 9  # the vehicle kept its mission: never half of the new one
    await link.upload_mission(mission(15))
    assert len(mock.mission.mission) == 15
    stream = aiter(link.states())
    try:
        assert (await next_state(stream)).vehicle_id == "uav1"
    finally:
        await stream.aclose()


@pytest.mark.timeout(120)
async def test_hung_child_is_killed_and_restarted_and_the_other_vehicle_carries_on() -> None:
    (mock_a, link_a), (mock_b, link_b) = await asyncio.gather(start_pair("uav1", hang_s=3.0),
                                                              start_pair("uav2", hang_s=3.0))
    stream_b = aiter(link_b.states())
    try:
        await next_state(stream_b)
        pid = link_a.child_pid
        assert pid is not None
        os.kill(pid, signal.SIGSTOP)  # a hang inside the library: the process is there, it answers nothing
        arm = asyncio.create_task(link_a.arm())
        seen_b = 0
        while not arm.done():
            await next_state(stream_b, 5.0)
            seen_b += 1
        with pytest.raises(LinkError) as err:
            await arm
        assert err.value.result == DIED and "stopped answering for 3 s and was killed" in str(err.value)
        assert seen_b > 10  # uav2's telemetry flowed all the while
        await link_a.connect(timeout_s=30.0)
        assert link_a.restarts == 1 and link_a.child_pid not in (None, pid)
        await link_a.arm()
        assert mock_a.armed
    finally:
        await stream_b.aclose()
        for link in (link_a, link_b):
            await link.close()
        for mock in (mock_a, mock_b):
            await mock.stop()


def test_service_wiring_isolates_the_uav_link_unless_told_not_to() -> None:
    from groundstation.links.px4 import Px4Link
    from groundstation.service.config import VehicleConfig
    from groundstation.service.wiring import make_link

    isolated = make_link(VehicleConfig("uav1", "uav", "udpin://0.0.0.0:14540"))
    assert isinstance(isolated, IsolatedLink) and isolated.target == "groundstation.links.px4:Px4Link"
    assert isolated.kwargs == {"vehicle_id": "uav1", "url": "udpin://0.0.0.0:14540"}
    in_process = make_link(VehicleConfig("uav1", "uav", "udpin://0.0.0.0:14540", isolated=False))
    assert isinstance(in_process, Px4Link)
