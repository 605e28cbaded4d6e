"""MAVLink 2 signing end to end with real ArduRover 4.5.7 SITL.

The key is installed over SERIAL0 (the port a GCS uses first: ArduPilot accepts unsigned packets there
by design) with SETUP_SIGNING; the signed link then talks to the boat on SERIAL1, where unsigned and
badly signed packets are dropped. A forged packet with the largest timestamp jams neither end, and
the link signs with the boat's clock, which runs ahead of the wall clock under ``--speed 4``.
"""

from __future__ import annotations

import asyncio
import contextlib
import time
from collections.abc import AsyncIterator, Iterator
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

import sitl_support
from groundstation.links.asv import AsvLink, AsvLinkConfig
from groundstation.links.asv_signing import SIGNING_EPOCH_UNIX_S
from groundstation.model import GeoPoint, MavCmd, MavFrame, Mission, MissionItem
from mavlink_forge import MAX_TIMESTAMP, WRONG_KEY, Spoofer, pack
from sitl_support import ArduRoverSitl, start_ardurover
from support import free_udp_port

pytestmark = [pytest.mark.asv, pytest.mark.timeout(240)]

HOME = (41.1770, -8.7150)
KEY = bytes(range(1, 33))


@pytest.fixture(scope="module")
def rover(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[ArduRoverSitl, int, int]]:
    serial0, serial1 = free_udp_port(), free_udp_port()
    owner = request.module.__name__
    boat = start_ardurover(tmp_path_factory.mktemp("ardurover-signing"), HOME, f"udpclient:127.0.0.1:{serial0}",
                           speed=4.0, owner=owner, extra=("--serial1", f"udpclient:127.0.0.1:{serial1}"))
    try:
        yield boat, serial0, serial1
    finally:
        boat.stop()
        sitl_support.RUNNING.get(owner, []).remove(boat)


def link_on(port: int, **overrides: object) -> AsvLink:
    return AsvLink("asv1", AsvLinkConfig(listen=("127.0.0.1", port), command_timeout_s=1.0, **overrides))  # type: ignore[arg-type]


def small_mission() -> Mission:
    items = tuple(MissionItem(int(MavCmd.NAV_WAYPOINT), int(MavFrame.GLOBAL_RELATIVE_ALT), 0, 0, 0, float("nan"),
                              HOME[0] + k * 0.0004, HOME[1], 0.0) for k in (1, 2, 3))
    return Mission("asv1", "asv", GeoPoint(*HOME), items)


@contextlib.asynccontextmanager
async def spoofer() -> AsyncIterator[Spoofer]:
    attacker = await Spoofer().open()
    try:
        yield attacker
    finally:
        await attacker.close()


async def wait_for(predicate: object, timeout_s: float, what: str) -> None:
    deadline = time.monotonic() + timeout_s
    while not predicate():  # type: ignore[operator]
        if time.monotonic() > deadline:
            raise AssertionError(f"not within {timeout_s:g} s: {what}")
        await asyncio.sleep(0.05)


async def test_signing_set_up_over_serial0_then_a_signed_link_on_serial1_survives_forgery_and_spoofing(
        rover: tuple[ArduRoverSitl, int, int], tmp_path: Path) -> None:
    boat, serial0, serial1 = rover
    installer = link_on(serial0)
    try:
        await installer.connect(timeout_s=30)
        await installer.install_signing_key(KEY, timeout_s=10)          # SETUP_SIGNING, then a signed heartbeat
    finally:
        await installer.close()

    link = link_on(serial1, signing_key=KEY, signing_state_file=str(tmp_path / "asv1.signing.json"))
    try:
        await link.connect(timeout_s=30)
        await link.upload_mission(small_mission())                        # signed transfer on SERIAL1
        await link.set_mode("GUIDED")
        await wait_for(lambda: link.snapshot.mode == "GUIDED", 10, "GUIDED")
        boat_stream = next(k for k in link._endpoint.mav.signing.stream_timestamps if k[1] == 1)

        async with spoofer() as attacker:
            # 1. a forged packet as the boat, with the largest timestamp, to the link
            forged = pack(mavlink.MAVLink_heartbeat_message(11, 3, 0, 0, 4, 3), 1, 1, WRONG_KEY, MAX_TIMESTAMP,
                          link_id=boat_stream[0])
            attacker.send(forged, link.local_address)
            seen = link.telemetry_messages
            await wait_for(lambda: link.telemetry_messages > seen + 10, 10, "the boat's telemetry after the forgery")
            assert link._endpoint.mav.signing.stream_timestamps[boat_stream] < MAX_TIMESTAMP
            # 2. a spoofer's commands to the boat's SERIAL1: unsigned, and signed with a wrong key at 2^48
            arm = mavlink.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
            hold = mavlink.MAVLink_command_long_message(1, 1, 176, 0, 1, 4, 0, 0, 0, 0, 0)
            for msg in (arm, hold):
                attacker.send(pack(msg, 255, 190), link.binding.address)
                attacker.send(pack(msg, 255, 190, WRONG_KEY, MAX_TIMESTAMP, link_id=link.config.signing_link_id),
                              link.binding.address)
            await asyncio.sleep(1.0)
            assert link.snapshot.mode == "GUIDED" and not link.snapshot.armed     # neither took effect
            # 3. our signed commands still work: the boat verified before it stored
            await link.set_mode("HOLD")
            await wait_for(lambda: link.snapshot.mode == "HOLD", 10, "HOLD")
        wall_timestamp = int((time.time() - SIGNING_EPOCH_UNIX_S) * 100_000)
        ahead_s = (link.signing_timestamp - wall_timestamp) / 100_000
        vehicle_ahead_s = link.vehicle_time_us / 1e6 - time.time()
        stats = link.signing_stats
    finally:
        await link.close()
    assert stats["bad_signature"] >= 1 and stats["good"] > 50, stats
    assert vehicle_ahead_s > 5 and ahead_s > 5, (vehicle_ahead_s, ahead_s)     # the boat's clock, not ours
    assert (tmp_path / "asv1.signing.json").exists()
    print(f"signing stats {stats}; the boat's clock {vehicle_ahead_s:.0f} s ahead of the wall clock, "
          f"our signing timestamp {ahead_s:.0f} s ahead")

    # SERIAL0 still takes unsigned packets (by design): an unsigned link there can command the boat
    plain = link_on(serial0, check_failsafe=False)
    try:
        await plain.connect(timeout_s=30)
        await plain.set_mode("GUIDED")
        await wait_for(lambda: plain.snapshot.mode == "GUIDED", 10, "GUIDED over unsigned SERIAL0")
        await plain.set_mode("HOLD")
    finally:
        await plain.close()
    assert boat.alive()
