"""Issue #17, "a timeout taken as a failure when the command took effect": at 50 % loss each way on the ASV link
`start` returned 504 while the boat was under way in AUTO, and the database said "uploaded".

The mock ASV and the service over real UDP; the boat's link loses half the datagrams each way while a command
runs (the mock's LinkFaults). Whatever the service answers, it must be what the boat did: a 200 only when the
boat shows the command's effect, an error only when it does not, and the stored mission's status the boat's.
"""

from __future__ import annotations

import time
from typing import Any

import pytest

from service_kit import Live, Mocks, all_connected, approved_plan, wait_for

pytestmark = pytest.mark.timeout(240)

#: Rounds of upload + start / pause / resume / abort under loss (each command is judged against the boat).
ROUNDS = 7
LOSS_PCT = 50.0


def _loss(mocks: Mocks, pct: float) -> None:
    faults = mocks.asv.link_faults
    faults.loss_in_pct = faults.loss_out_pct = pct


async def _lossy(live: Live, mocks: Mocks, command: str) -> Any:
    """Send ``command`` to the boat with 50 % loss each way, then heal the link (the boat's state is now final)."""
    _loss(mocks, LOSS_PCT)
    try:
        return await live.post("/api/vehicles/asv1/commands", json={"command": command})
    finally:
        _loss(mocks, 0.0)


def _status(live: Live, mission_id: int) -> str:
    return str(live.services.store.missions.get(mission_id)["status"])


def _boat(mocks: Mocks) -> str:
    return f"mode {mocks.asv.mode}, {'armed' if mocks.asv.armed else 'disarmed'}, item {mocks.asv.current_seq}"


def _judge(command: str, answer: Any, status: str, boat_shows: bool, stored_if_done: str, tally: dict[str, int],
           boat: str) -> None:
    """The answer and the stored status say what the boat did (``boat_shows``: it shows the command's effect)."""
    what = f"{command}: answered {answer.status_code} {answer.text[:300]}; boat {boat}; stored {status}"
    if answer.status_code == 200:
        assert boat_shows, what
        assert status == stored_if_done, what
    else:
        assert answer.status_code in (502, 504), what
        assert not boat_shows, what
        assert status != stored_if_done, what
    key = f"{command} {'ok' if answer.status_code == 200 else answer.status_code}"
    tally[key] = tally.get(key, 0) + 1


async def test_commands_under_50_pct_loss_answer_what_the_boat_did(
        make_service: Any, mocks: Mocks, blob_geojson: dict[str, Any]) -> None:
    tally: dict[str, int] = {}
    started = time.monotonic()
    async with make_service(vehicles=mocks.vehicles) as live:
        await wait_for(lambda: all_connected(live), 120)
        plan_id = await approved_plan(live, blob_geojson)
        link = live.services.fleet.get("asv1").link
        for _ in range(ROUNDS):
            if mocks.asv.armed:
                await link.disarm()          # each round arms afresh: start = AUTO, arm, MISSION_START
            r = await live.post("/api/vehicles/asv1/commands",
                                json={"command": "upload", "plan_id": plan_id, "replace": True})
            assert r.status_code == 200, r.text
            mission_id = live.services.fleet.get("asv1").mission_id
            assert mission_id is not None and _status(live, mission_id) == "uploaded"

            answer = await _lossy(live, mocks, "start")
            boat = _boat(mocks)
            running = mocks.asv.mode == "AUTO" and mocks.asv.armed
            _judge("start", answer, _status(live, mission_id), running, "running", tally, boat)
            if not running:
                continue

            answer = await _lossy(live, mocks, "pause")
            _judge("pause", answer, _status(live, mission_id), mocks.asv.mode == "HOLD", "paused", tally,
                   _boat(mocks))
            if mocks.asv.mode == "HOLD":
                answer = await _lossy(live, mocks, "resume")
                _judge("resume", answer, _status(live, mission_id), mocks.asv.mode == "AUTO", "running", tally,
                       _boat(mocks))
            answer = await _lossy(live, mocks, "abort")
            _judge("abort", answer, _status(live, mission_id), mocks.asv.mode == "HOLD", "aborted", tally,
                   _boat(mocks))
            if mocks.asv.mode != "HOLD":
                r = await live.post("/api/vehicles/asv1/commands", json={"command": "abort"})
                assert r.status_code == 200, r.text
    print(f"\n{ROUNDS} rounds at {LOSS_PCT:.0f} % loss each way in {time.monotonic() - started:.0f} s: {tally}")
    assert tally.get("start ok", 0) >= 1, tally
