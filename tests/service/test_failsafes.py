"""Issue #17, "failsafes unreported": what the vehicle does by itself is an alert, the mission interrupted, and the
commands that make no sense then are refused with the reason (the mocks over real UDP, their fault switches).

GPS loss on the UAV is in test_one_truth.py. Here: low battery (PX4 and ArduRover both return to launch by
themselves: an RTL not commanded by us), GPS loss on the boat (ArduRover's EKF failsafe holds), and a disarm
in flight / while driving (the UAV's kill switch; the boat disarmed through its radio by someone else).
"""

from __future__ import annotations

import asyncio
from collections.abc import Callable
from typing import Any

import pytest

from service_kit import Live, Mocks, all_connected, heard_on_websocket, wait_for

pytestmark = pytest.mark.timeout(300)


async def _command(live: Live, vehicle: str, command: str, plan_id: int | None = None) -> Any:
    return await live.post(f"/api/vehicles/{vehicle}/commands", json={"command": command, "plan_id": plan_id})


def _uav_low_battery(mocks: Mocks, live: Live) -> None:
    mocks.uav.battery_pct = 14.0          # below PX4's low-battery RTL level (15 %)


def _uav_kill_switch(mocks: Mocks, live: Live) -> None:
    mocks.uav.disarm(force=True)          # the pilot's kill switch: motors off in the air


def _asv_low_battery(mocks: Mocks, live: Live) -> None:
    mocks.asv.faults.battery_pct = 15.0   # below ArduRover's BATT_LOW (20 %): RTL


def _asv_gps_lost(mocks: Mocks, live: Live) -> None:
    mocks.asv.faults.gps_lost = True      # EKF failsafe: HOLD


def _asv_disarmed(mocks: Mocks, live: Live) -> None:
    # someone else disarms the boat over the same radio (not one of this service's commands)
    asyncio.get_running_loop().create_task(live.services.fleet.get("asv1").link.disarm())


#: (vehicle, fault, failsafe kinds expected in the alerts, refused command, words of the refusal)
CASES = {
    "uav-low-battery": ("uav1", _uav_low_battery, {"battery", "mode"}, "resume", "battery is at"),
    "uav-disarm-in-flight": ("uav1", _uav_kill_switch, {"disarm"}, "resume", "disarmed on the ground"),
    "asv-low-battery": ("asv1", _asv_low_battery, {"battery", "mode"}, "resume", "battery is at"),
    "asv-gps-lost": ("asv1", _asv_gps_lost, {"gps", "mode"}, "start", "no GPS fix"),
    "asv-disarmed-while-driving": ("asv1", _asv_disarmed, {"disarm"}, "resume", "is disarmed"),
}


@pytest.mark.parametrize("case", sorted(CASES))
async def test_failsafe_is_an_alert_the_mission_interrupted_and_commands_refused_with_the_reason(
        case: str, make_service: Any, mocks: Mocks, blob_geojson: dict[str, Any]) -> None:
    vehicle, fault, kinds, refused, reason = CASES[case]
    async with make_service(vehicles=mocks.vehicles) as live:
        await wait_for(lambda: all_connected(live), 120)
        async with heard_on_websocket(live.server.ws_url, live.services.token) as heard:
            spill = (await live.post("/api/spills", json=blob_geojson)).json()
            r = await live.post("/api/plans", json={"spill_id": spill["id"], "swath_width_m": 12})
            assert r.status_code == 201, r.text
            plan_id = int(r.json()["id"])
            assert (await live.post(f"/api/plans/{plan_id}/approve")).status_code == 200
            assert (await _command(live, vehicle, "upload", plan_id)).status_code == 200
            assert (r := await _command(live, vehicle, "start")).status_code == 200, r.text
            mission_id = live.services.fleet.get(vehicle).mission_id
            store = live.services.store.missions
            await wait_for(lambda: store.get(mission_id)["current"] >= 2, 120, 0.2)

            fault(mocks, live)
            await wait_for(lambda: store.get(mission_id)["status"] == "interrupted", 120, 0.2)
            await wait_for(lambda: kinds <= _failsafe_kinds(heard, vehicle), 30, 0.2)    # on the WebSocket
            events = (await live.get("/api/events")).json()
            alerts = [e for e in events if e["kind"] == "alert" and (e["data"] or {}).get("failsafe")]
            assert kinds <= {e["data"]["failsafe"] for e in alerts if e["vehicle_id"] == vehicle}, alerts
            assert any(f"Mission {mission_id} interrupted" in e["message"] for e in alerts), alerts
            await _until_state_shows(live, vehicle, case)

            r = await _command(live, vehicle, refused)
            assert r.status_code == 409, r.text
            assert reason in r.json()["message"], r.text
            assert store.get(mission_id)["status"] == "interrupted"
            assert (await _command(live, vehicle, "pause")).status_code == 409    # an interrupted mission


def _failsafe_kinds(heard: list[dict[str, Any]], vehicle: str) -> set[str]:
    return {str(m["data"]["data"]["failsafe"]) for m in heard
            if m.get("type") == "alert" and m["data"].get("vehicle_id") == vehicle
            and (m["data"].get("data") or {}).get("failsafe")}


async def _until_state_shows(live: Live, vehicle: str, case: str) -> None:
    """The refusal is judged on the service's own view of the vehicle: wait until its telemetry shows the fault."""
    import math

    checks: dict[str, Callable[[Any], bool]] = {
        "uav-low-battery": lambda s: s.battery_pct <= 20,
        "uav-disarm-in-flight": lambda s: not s.armed,
        "asv-low-battery": lambda s: s.battery_pct <= 20,
        "asv-gps-lost": lambda s: not math.isfinite(s.lat_deg),
        "asv-disarmed-while-driving": lambda s: not s.armed,
    }
    handle = live.services.fleet.get(vehicle)
    await wait_for(lambda: handle.state is not None and checks[case](handle.state), 30, 0.2)
