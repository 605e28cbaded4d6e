"""The WebSocket fan-out (service/events.py): a subscriber too slow to keep up loses telemetry, never alerts.

Seen under load (tests/service/test_failsafes.py at load 20 on 2 cores): a failsafe alert that the database
had stored never reached the WebSocket client, because the bus dropped a full queue's *oldest* message
whatever its kind.
"""

from __future__ import annotations

import asyncio
import json

from groundstation.service.events import EventBus


async def _drain(sub) -> list[dict]:
    out = []
    while sub.messages:
        out.append(json.loads(await sub.get()))
    return out


async def test_a_slow_subscriber_loses_states_but_keeps_every_alert_in_order() -> None:
    bus = EventBus(queue_size=100)
    async with bus.subscribe() as slow:
        for i in range(3000):
            bus.publish("vehicle", {"vehicle_id": "uav1", "i": i})
            if i % 500 == 250:
                bus.publish("alert", {"message": f"failsafe {i}"})
            if i == 2999:
                bus.publish("mission", {"id": 7, "status": "interrupted"})
        assert len(slow.messages) == 100 and slow.dropped == 3000 + 6 + 1 - 100
        got = await _drain(slow)
    alerts = [m["data"]["message"] for m in got if m["type"] == "alert"]
    assert alerts == [f"failsafe {i}" for i in range(250, 3000, 500)]
    assert got[-1]["type"] == "mission"
    seqs = [m["seq"] for m in got]
    assert seqs == sorted(seqs)                                          # publish order kept
    states = [m["data"]["i"] for m in got if m["type"] == "vehicle"]
    assert states == list(range(3000 - len(states), 3000))               # the newest states are the ones kept


async def test_a_queue_full_of_alerts_drops_the_oldest_alert_and_counts_it() -> None:
    bus = EventBus(queue_size=5)
    async with bus.subscribe() as slow:
        for i in range(8):
            bus.publish("alert", {"n": i})
        assert slow.dropped == 3
        assert [m["data"]["n"] for m in await _drain(slow)] == [3, 4, 5, 6, 7]


async def test_a_waiting_subscriber_is_woken_by_the_next_message() -> None:
    bus = EventBus()
    async with bus.subscribe() as sub:
        waiting = asyncio.ensure_future(sub.get())
        await asyncio.sleep(0.01)
        assert not waiting.done()
        bus.publish("event", {"message": "hello"})
        text = await asyncio.wait_for(waiting, 5)
    assert json.loads(text)["data"] == {"message": "hello"}
    assert bus.subscribers == 0
