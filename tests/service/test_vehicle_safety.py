"""The vehicle answer's ``safety``: the boat's GCS failsafe as read from it and the link's signing counters
(issues #16 and #17), against the project's mock ASV over real UDP. The UAV's MAVSDK link (isolated in its
own process) knows neither: its ``safety`` is null."""

from __future__ import annotations

from collections.abc import AsyncIterator
from typing import Any

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from mavlink_forge import MAX_TIMESTAMP, WRONG_KEY, Spoofer, pack
from service_kit import Live, Mocks, wait_for
from support import free_udp_port

pytestmark = pytest.mark.timeout(240)
KEY = bytes(range(32))


async def _safety(live: Live, vehicle_id: str) -> dict[str, Any] | None:
    return (await live.get(f"/api/vehicles/{vehicle_id}")).json()["safety"]


async def _failsafe_read(live: Live) -> dict[str, Any] | None:
    safety = await _safety(live, "asv1")
    return safety if safety is not None and safety["gcs_failsafe"] is not None else None


async def test_gcs_failsafe_off_by_default_is_reported_then_on_when_the_boat_has_it(make_service: Any,
                                                                                    mocks: Mocks) -> None:
    assert mocks.asv.ardupilot.params["FS_GCS_ENABLE"] == 0.0   # ArduRover's default: no GCS failsafe
    async with make_service(vehicles=mocks.vehicles) as live:
        safety = await wait_for(lambda: _failsafe_read(live), 90)
        failsafe = safety["gcs_failsafe"]
        assert failsafe["off"] is True and failsafe["enabled"] == 0
        assert failsafe["warning"] == "GCS failsafe off: a lost link will not hold the boat"
        assert "FS_GCS_ENABLE 0" in failsafe["text"]
        assert safety["signing"]["on"] is False and safety["signing"]["refused"] == 0
        listed = {v["vehicle_id"]: v for v in (await live.get("/api/vehicles")).json()}
        assert listed["asv1"]["safety"] == safety
        assert listed["uav1"]["safety"] is None and await _safety(live, "uav1") is None

    mocks.asv.ardupilot.params["FS_GCS_ENABLE"] = 1.0           # as set on the boat (FS_ACTION 2 = Hold)
    async with make_service(vehicles=mocks.vehicles) as live:
        failsafe = (await wait_for(lambda: _failsafe_read(live), 90))["gcs_failsafe"]
        assert failsafe["off"] is False and failsafe["enabled"] == 1 and failsafe["warning"] is None
        assert failsafe["action"] == 2 and failsafe["timeout_s"] == 5.0
        assert "Hold after 5 s" in failsafe["text"]


@pytest.fixture
async def signed_boat() -> AsyncIterator[tuple[Any, int]]:
    from groundstation.sim.asv import MockASV

    port = free_udp_port()
    boat = MockASV(target=("127.0.0.1", port), signing_key=KEY)
    await boat.start()
    try:
        yield boat, port
    finally:
        await boat.stop()


async def test_signed_link_counts_unsigned_and_wrongly_signed_packets(make_service: Any,
                                                                      signed_boat: tuple[Any, int]) -> None:
    boat, port = signed_boat
    vehicles = [{"vehicle_id": "asv1", "kind": "asv", "url": f"udpin:127.0.0.1:{port}", "signing_key": KEY.hex()}]
    async with make_service(vehicles=vehicles) as live:
        await wait_for(lambda: _failsafe_read(live), 90)
        signing = (await _safety(live, "asv1"))["signing"]
        assert signing["on"] is True and signing["good"] > 0 and signing["refused"] == 0
        attacker = await Spoofer().open()
        try:
            heartbeat = mavlink.MAVLink_heartbeat_message(11, 3, 0, 0, 4, 3)

            async def refused() -> dict[str, Any] | None:
                attacker.send(pack(heartbeat, boat.sysid, 1), ("127.0.0.1", port))                     # unsigned
                attacker.send(pack(heartbeat, boat.sysid, 1, WRONG_KEY, MAX_TIMESTAMP), ("127.0.0.1", port))
                s = (await _safety(live, "asv1"))["signing"]
                return s if s["unsigned"] >= 2 and s["bad_signature"] >= 2 else None

            signing = await wait_for(refused, 30, 0.3)
        finally:
            await attacker.close()
        assert signing["refused"] >= signing["unsigned"] + signing["bad_signature"] >= 4
        assert (await live.get("/api/health")).json()["vehicles"]["asv1"] == "connected"
