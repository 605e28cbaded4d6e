"""MAVLink 2 signing and spoofing on the ASV link, against the mock boat over real loopback UDP.

The attacker's packets are packed by pymavlink itself (tests/mavlink_forge.py): unsigned, signed with a
wrong key, with the largest timestamp, replayed after a restart.
"""

from __future__ import annotations

import asyncio
import contextlib
import hashlib
import math
import time
from collections.abc import AsyncIterator
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from groundstation.errors import CommandDenied, InputError, LinkTimeout
from groundstation.geo import LocalFrame
from groundstation.links.asv import AsvLink, AsvLinkConfig, key_from_passphrase
from groundstation.links.asv_signing import VerifyFirstMAVLink, load_signing_key
from groundstation.model import GeoPoint, MavCmd, MavFrame, Mission, MissionItem
from groundstation.sim.asv import MockASV
from mavlink_forge import MAX_TIMESTAMP, WRONG_KEY, Spoofer, pack

pytestmark = pytest.mark.timeout(60)

HOME = GeoPoint(41.1790, -8.7150)
FRAME = LocalFrame(HOME.lat_deg, HOME.lon_deg)
KEY = bytes(range(32))


def grid_mission(n: int, spacing_m: float = 40.0) -> Mission:
    items = []
    for i in range(n):
        lon, lat = FRAME.to_wgs84(i * spacing_m, 0.0)
        items.append(MissionItem(int(MavCmd.NAV_WAYPOINT), int(MavFrame.GLOBAL_RELATIVE_ALT), 0.0, 0.0, 0.0,
                                 math.nan, float(lat), float(lon), 0.0))
    return Mission("asv1", "asv", HOME, tuple(items))


def held_items(mock: MockASV) -> list[tuple[int, int, int]]:
    return [(m.command, m.x, m.y) for m in mock.mission]


def expected_items(mission: Mission) -> list[tuple[int, int, int]]:
    return [(i.command, round(i.lat_deg * 1e7), round(i.lon_deg * 1e7)) for i in mission.items]


def config(**overrides: object) -> AsvLinkConfig:
    return AsvLinkConfig(listen=("127.0.0.1", 0), **overrides)  # type: ignore[arg-type]


@contextlib.asynccontextmanager
async def boat(config: AsvLinkConfig | None = None, connect: bool = True,
               **mock_args: object) -> AsyncIterator[tuple[AsvLink, MockASV]]:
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


@contextlib.asynccontextmanager
async def spoofer() -> AsyncIterator[Spoofer]:
    attacker = await Spoofer().open()
    try:
        yield attacker
    finally:
        await attacker.close()


async def messages_grow(link: AsvLink, by: int = 5, timeout_s: float = 5.0) -> None:
    start = link.telemetry_messages
    async with asyncio.timeout(timeout_s):
        while link.telemetry_messages < start + by:
            await asyncio.sleep(0.05)


async def test_signed_link_uploads_to_a_signed_vehicle() -> None:
    mission = grid_mission(10)
    async with boat(config(signing_key=KEY), signing_key=KEY) as (link, mock):
        await link.upload_mission(mission)
        assert held_items(mock) == expected_items(mission)
        assert link.signing_stats["good"] > 0


async def test_unsigned_sender_cannot_change_the_mission() -> None:
    from pymavlink.dialects.v20 import ardupilotmega as mavlink

    mission = grid_mission(10)
    async with boat(config(signing_key=KEY), signing_key=KEY) as (link, mock):
        await link.upload_mission(mission)
        intruder = mavlink.MAVLink(None, 255, 190)
        loop = asyncio.get_running_loop()
        transport, _ = await loop.create_datagram_endpoint(asyncio.DatagramProtocol, local_addr=("127.0.0.1", 0))
        try:
            for msg in (mavlink.MAVLink_mission_clear_all_message(mock.sysid, 1, 0),
                        mavlink.MAVLink_mission_count_message(mock.sysid, 1, 1, 0),
                        mavlink.MAVLink_command_long_message(mock.sysid, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)):
                transport.sendto(msg.pack(intruder), mock.address)
            await asyncio.sleep(0.3)
        finally:
            transport.close()
        assert held_items(mock) == expected_items(mission)
        assert not mock.armed
        assert mock.endpoint.counters.rejected_unsigned >= 3


async def test_wrong_key_never_connects_and_is_counted() -> None:
    async with boat(config(signing_key=bytes(32)), connect=False, signing_key=KEY) as (link, _):
        with pytest.raises(LinkTimeout) as err:
            await link.connect(timeout_s=1.5)
        assert link.signing_stats["bad_signature"] > 0
    assert "signing key" in str(err.value)


async def test_unsigned_vehicle_is_ignored_by_a_signed_link() -> None:
    async with boat(config(signing_key=KEY), connect=False) as (link, _):
        with pytest.raises(LinkTimeout):
            await link.connect(timeout_s=1.2)
        assert link.signing_stats["unsigned"] > 0


def test_key_from_passphrase_is_mavproxys() -> None:
    import hashlib

    from groundstation.links.asv import key_from_passphrase

    assert key_from_passphrase("roaz") == hashlib.sha256(b"roaz").digest()
    assert len(key_from_passphrase("")) == 32


# ------------------------------------------------------------------ verify first, then store


def test_pymavlink_2_4_50_alone_is_jammed_by_one_forged_packet() -> None:
    """The upstream behaviour the link works round: the stock codec stores a forged packet's timestamp."""
    stock = mavlink.MAVLink(None, 255, 190)
    stock.signing.secret_key, stock.signing.timestamp, stock.robust_parsing = KEY, 0, True
    forged = pack(mavlink.MAVLink_heartbeat_message(11, 3, 0, 0, 4, 3), 2, 1, WRONG_KEY, MAX_TIMESTAMP)
    genuine = pack(mavlink.MAVLink_heartbeat_message(11, 3, 0, 0, 4, 3), 2, 1, KEY, 1_000)
    stock.parse_buffer(forged)
    assert stock.signing.stream_timestamps[(0, 2, 1)] == MAX_TIMESTAMP     # stored before the signature failed
    assert [m.get_type() for m in stock.parse_buffer(genuine) or ()] == ["BAD_DATA"]   # the boat is now "old"
    ours = VerifyFirstMAVLink(None, 255, 190)
    ours.robust_parsing = True
    ours.start_signing(KEY, link_id=1)
    ours.parse_buffer(forged)
    assert (0, 2, 1) not in ours.signing.stream_timestamps and ours.counters.bad_signature == 1
    assert [m.get_type() for m in ours.parse_buffer(genuine) or ()] == ["HEARTBEAT"]


async def test_signed_link_survives_a_forged_max_timestamp_packet_and_keeps_commanding() -> None:
    async with boat(config(signing_key=KEY), signing_key=KEY, telemetry_hz=20.0) as (link, mock), \
            spoofer() as attacker:
        stream = (0, mock.sysid, 1)
        before = link._endpoint.mav.signing.stream_timestamps[stream]
        fake_position = mavlink.MAVLink_global_position_int_message(0, 100_000_000, 0, 0, 0, 0, 0, 0, 0)
        for msg in (mavlink.MAVLink_heartbeat_message(11, 3, 0, 0, 4, 3), fake_position):
            attacker.send(pack(msg, mock.sysid, 1, WRONG_KEY, MAX_TIMESTAMP, link_id=0), link.local_address)
        await messages_grow(link)                                  # the boat's telemetry still comes in
        after = link._endpoint.mav.signing.stream_timestamps[stream]
        await link.set_mode("GUIDED")                              # and commands still get through
        assert mock.mode == "GUIDED"
        assert before <= after < MAX_TIMESTAMP
        assert link.signing_stats["bad_signature"] >= 2
        assert abs(link.snapshot.lat_deg - HOME.lat_deg) < 0.01    # latitude 10.0 was never shown


async def test_a_spoofers_commands_to_a_signed_boat_are_refused_and_counted() -> None:
    mission = grid_mission(6)
    async with boat(config(signing_key=KEY), signing_key=KEY) as (link, mock), spoofer() as attacker:
        await link.upload_mission(mission)
        arm = mavlink.MAVLink_command_long_message(mock.sysid, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
        clear = mavlink.MAVLink_mission_clear_all_message(mock.sysid, 1, 0)
        for msg in (arm, clear):
            attacker.send(pack(msg, 255, 190), mock.address)                             # unsigned
            attacker.send(pack(msg, 255, 190, WRONG_KEY, MAX_TIMESTAMP, link_id=1), mock.address)  # wrong key
        await asyncio.sleep(0.5)
        await link.set_mode("HOLD")                               # our stream still works on the boat
        counters = mock.endpoint.mav.counters
    assert not mock.armed and held_items(mock) == expected_items(mission)
    assert counters.unsigned >= 2 and counters.bad_signature >= 2
    assert "COMMAND_ACK" not in attacker.received_types()


async def test_the_link_signs_with_the_vehicles_clock_when_it_runs_ahead() -> None:
    """SITL under --speed 4 runs 71 s ahead after 25 s: a wall-clock signer is refused as stale by the boat."""
    async with boat(config(signing_key=KEY), signing_key=KEY, clock_ahead_s=600.0) as (link, mock), \
            spoofer() as wall_clock_gcs:
        await link.upload_mission(grid_mission(4))                 # works: the link follows the boat's clock
        assert len(mock.mission) == 4
        assert link.signing_timestamp >= mock.endpoint.mav.signing.timestamp - 6_000_000
        # the same key with wall-clock timestamps (pymavlink's setup_signing default), as a new stream
        wall_now = int((time.time() - 1420070400) * 100_000)
        arm = mavlink.MAVLink_command_long_message(mock.sysid, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
        wall_clock_gcs.send(pack(arm, 254, 190, KEY, wall_now, link_id=3), mock.address)
        await asyncio.sleep(0.3)
    assert not mock.armed and mock.endpoint.mav.counters.stale >= 1


async def test_replays_are_refused_after_a_restart_when_the_timestamps_are_kept(tmp_path: Path) -> None:
    state = tmp_path / "asv1.signing.json"
    async with boat(config(signing_key=KEY, signing_state_file=str(state)), signing_key=KEY) as (link, mock):
        recorded = pack(mavlink.MAVLink_global_position_int_message(0, 100_000_000, 0, 0, 0, 0, 0, 0, 0),
                        mock.sysid, 1, KEY, mock.endpoint.mav.signing.timestamp, link_id=0)   # a genuine packet
        await messages_grow(link, by=10)
        old = (mock.sysid, mock.endpoint.mav.signing.timestamp)
    saved = state.read_text()
    assert str(old[0]) in saved
    for keep_state, refused in ((True, "replayed"), (False, None)):
        cfg = config(signing_key=KEY, signing_state_file=str(state) if keep_state else None, check_failsafe=False)
        async with AsvLink("asv1", cfg) as restarted, spoofer() as attacker:
            attacker.send(recorded, restarted.local_address)
            await asyncio.sleep(0.2)
            stats = restarted.signing_stats
        if refused:
            assert stats[refused] == 1 and stats["good"] == 0
        else:
            assert stats["good"] == 1     # without the kept timestamps the recording is taken as new


async def test_install_signing_key_sets_up_an_unsigned_boat_then_everything_is_signed() -> None:
    async with boat() as (link, mock):
        await link.install_signing_key(KEY)
        await link.upload_mission(grid_mission(3))
        assert mock.endpoint.mav.signing.secret_key == KEY and len(mock.mission) == 3
        assert link.signing_stats["good"] > 0
        await link.arm()
        with pytest.raises(CommandDenied, match="armed"):
            await link.install_signing_key(bytes(32))


# ------------------------------------------------------------------ spoofing without signing


async def test_a_spoofer_heard_after_the_boat_gets_no_command_meant_for_it() -> None:
    """Unsigned default: the link is bound to the address the boat was first heard from."""
    async with boat() as (link, mock), spoofer() as attacker:
        boat_address = link.binding.address
        fake_position = mavlink.MAVLink_global_position_int_message(0, 100_000_000, 0, 0, 0, 0, 0, 0, 0)
        for _ in range(5):
            attacker.send(pack(mavlink.MAVLink_heartbeat_message(11, 3, 65, 0, 4, 3), mock.sysid, 1),
                          link.local_address)
            attacker.send(pack(fake_position, mock.sysid, 1), link.local_address)
            await asyncio.sleep(0.05)
        for mode in ("GUIDED", "HOLD", "GUIDED", "HOLD"):
            await link.set_mode(mode)
        await asyncio.sleep(0.2)
        assert link.binding.address == boat_address
        assert mock.endpoint.counters.received_by_type["COMMAND_LONG"] >= 4
    assert "COMMAND_LONG" not in attacker.received_types() and not attacker.received
    assert link.signing_stats["spoofed"] >= 10
    assert abs(link.snapshot.lat_deg - HOME.lat_deg) < 0.01


# ------------------------------------------------------------------ keys from the config


def test_signing_key_from_hex_or_file(tmp_path: Path) -> None:
    hexkey = hashlib.sha256(b"roaz").hexdigest()
    assert load_signing_key(hexkey, None) == key_from_passphrase("roaz")
    (tmp_path / "k").write_text(hexkey + "\n")
    (tmp_path / "raw").write_bytes(KEY)
    assert load_signing_key(None, tmp_path / "k") == key_from_passphrase("roaz")
    assert load_signing_key(None, tmp_path / "raw") == KEY
    assert load_signing_key(None, None) is None
    with pytest.raises(InputError, match="64 hex digits"):
        load_signing_key("abc", None)
    with pytest.raises(InputError, match="cannot read"):
        load_signing_key(None, tmp_path / "missing")
    with pytest.raises(InputError, match="not both"):
        load_signing_key(hexkey, tmp_path / "k")


async def test_the_service_config_gives_the_link_its_key_and_keeps_its_timestamps(tmp_path: Path) -> None:
    from groundstation.service.config import load_config
    from groundstation.service.wiring import make_link

    (tmp_path / "asv1.key").write_text(KEY.hex())
    (tmp_path / "gs.toml").write_text(f'[[vehicles]]\nvehicle_id = "asv1"\nkind = "asv"\nurl = "udpin:127.0.0.1:0"\n'
                                      f'signing_key_file = "{tmp_path / "asv1.key"}"\n')
    link = make_link(load_config(tmp_path / "gs.toml", env={}).vehicles[0])
    address = await link.open()
    async with MockASV(target=address, home=HOME, signing_key=KEY) as mock:
        try:
            await link.connect(timeout_s=5)
            await link.upload_mission(grid_mission(3))
            stats = link.signing_stats
        finally:
            await link.close()
        assert len(mock.mission) == 3
    assert stats["good"] > 0
    assert (tmp_path / "asv1.key.state.json").exists()
