"""Issue #17, "failsafes seen", on real PX4 v1.16 SITL: a geofence breach is recognised from PX4's own words.

The mock PX4 has no geofence; PX4 v1.16 does. Its health check says (STATUSTEXT, critical) "Geofence: exceeding
maximum distance to Home" once the vehicle is farther than ``GF_MAX_HOR_DIST`` from home, and its failsafe takes
``GF_ACTION``: 1 (Warning) flies on; 3 (Return) says "Failsafe activated: entering Hold for 5 seconds"
(COM_FAIL_ACT_T) and returns. The slick is 200 m north of home: the service plans, uploads and starts the sortie
(its default UAV link, MAVSDK in its own process); once PX4 is 120 m out a 100 m fence around home is drawn (PX4
refuses to start a mission with a waypoint outside its fence: "Geofence violation for waypoint 1"). First as a
warning (and then a 5 m ceiling): the service must raise a geofence alert (events and WebSocket) and the mission run on; then the action
is raised to Return: PX4 holds and returns by itself, the mission must become interrupted (its geofence action),
and a resume be refused (it would fly out again).

Why a warning, and a ceiling too: the link reports the vehicle's latest STATUSTEXT (the isolated link's child
once a second), and PX4 sends "Geofence: ..." and "Failsafe activated" in the same instant, so the first breach's
text is not always seen (a Return is then still an interrupting mode failsafe, not named a geofence one). A
second breach (the ceiling, 5 m) while the first lasts is said alone.
One PX4 (claimed instance), --speed 4: about 40 s of wall time.
"""

from __future__ import annotations

import asyncio
import json
import math
import subprocess
import time
from collections.abc import AsyncIterator
from pathlib import Path
from typing import Any

import httpx
import pytest

from service_kit import heard_on_websocket, wait_for
from sitl_support import Px4Sitl, start_px4
from support import SCENARIOS

from groundstation.service.app import build_services, create_app
from groundstation.service.config import config_from_mapping
from groundstation.service.server import running

TOKEN = "sitl-failsafe-token-0123456789"
FENCE_M = 100.0
#: Below the sortie's flying height (10 m): the fence's ceiling, drawn second.
CEILING_M = 5.0
GF_ACTION_WARN = 1
GF_ACTION_RETURN = 3
PX4_BIN = Path.home() / ".cache" / "px4-sitl-v1.16.0" / "px4-sitl" / "bin"

pytestmark = pytest.mark.timeout(240)
M_PER_DEG = 111_320.0
SLICK = SCENARIOS / "thesis-blob.geojson"


def slick_and_home() -> tuple[dict[str, Any], tuple[float, float]]:
    """The thesis-blob slick, and a home 200 m south of it (beyond the 100 m fence)."""
    from shapely.geometry import shape

    if not SLICK.exists():
        pytest.skip(f"shared scenario not found: {SLICK}")
    slick_fc = json.loads(SLICK.read_text())
    minx, miny, maxx, _ = shape(slick_fc["features"][0]["geometry"]).bounds
    return slick_fc, (miny - 200.0 / M_PER_DEG, (minx + maxx) / 2.0)


def px4_param(px4: Px4Sitl, name: str, value: float) -> str:
    """``param set`` in the running PX4 (its own client command, as on its console)."""
    done = subprocess.run([str(PX4_BIN / "px4-param"), "--instance", str(px4.instance), "set", name, f"{value:g}"],
                          cwd=px4.workdir / "rootfs", capture_output=True, text=True, timeout=30)
    assert done.returncode == 0, done.stdout + done.stderr
    return done.stdout.strip()


@pytest.fixture
def fenced_px4(tmp_path: Path) -> Any:
    _, home = slick_and_home()
    px4 = start_px4(tmp_path / "px4", home, speed=4.0, owner=__name__)
    try:
        px4_param(px4, "GF_ACTION", GF_ACTION_WARN)        # the fence itself is set once it flies (see the test)
        yield px4
    finally:
        px4.stop()


@pytest.fixture
async def service(tmp_path: Path, fenced_px4: Px4Sitl) -> AsyncIterator[tuple[Any, httpx.AsyncClient]]:
    home = fenced_px4.home
    config = config_from_mapping({
        "data_dir": tmp_path / "data", "token": TOKEN, "static_dir": None,
        "vehicles": [{"vehicle_id": "uav1", "kind": "uav", "url": fenced_px4.api_url,
                      "home_lat_deg": home[0], "home_lon_deg": home[1]}]})
    services = build_services(config, env={})
    async with running(create_app(services)) as server:
        async with httpx.AsyncClient(base_url=server.url, timeout=60.0,
                                     headers={"Authorization": f"Bearer {TOKEN}"}) as client:
            yield server, client


async def test_px4_geofence_breach_is_an_alert_the_mission_interrupted_and_resume_refused(
        service: tuple[Any, httpx.AsyncClient], fenced_px4: Px4Sitl) -> None:
    server, client = service
    started = time.monotonic()

    async def connected() -> bool:
        return (await client.get("/api/health")).json()["vehicles"].get("uav1") == "connected"
    await wait_for(connected, 240, 0.5)          # generous: a busy machine

    async with heard_on_websocket(server.ws_url, TOKEN) as heard:
        spill = (await client.post("/api/spills", json=slick_and_home()[0])).json()
        r = await client.post("/api/plans", json={"spill_id": spill["id"], "swath_width_m": 12})
        assert r.status_code == 201, r.text
        plan_id = r.json()["id"]
        assert (await client.post(f"/api/plans/{plan_id}/approve")).status_code == 200
        r = await client.post("/api/vehicles/uav1/commands", json={"command": "upload", "plan_id": plan_id})
        assert r.status_code == 200, r.text
        r = await client.post("/api/vehicles/uav1/commands", json={"command": "start"})
        assert r.status_code == 200, r.text
        mission_id = (await client.get("/api/vehicles/uav1")).json()["mission_id"]

        async def mission_status() -> str:
            return str((await client.get(f"/api/missions/{mission_id}")).json()["status"])

        # PX4 refuses a mission with a waypoint outside its fence ("Geofence violation for waypoint 1", "mission
        # check failed"): the fence is drawn while it flies, and it is then outside it, as after a wind drift
        async def beyond_the_fence() -> bool:
            v = (await client.get("/api/vehicles/uav1")).json()
            if v.get("lat_deg") is None or not v.get("armed"):
                return False
            north = (v["lat_deg"] - fenced_px4.home[0]) * M_PER_DEG
            east = (v["lon_deg"] - fenced_px4.home[1]) * M_PER_DEG * math.cos(math.radians(fenced_px4.home[0]))
            return math.hypot(north, east) > FENCE_M + 20.0
        await wait_for(beyond_the_fence, 90, 0.2)
        px4_param(fenced_px4, "GF_MAX_HOR_DIST", FENCE_M)

        def alerts_heard(kind: str) -> list[dict[str, Any]]:
            return [m["data"] for m in heard if m.get("type") == "alert"
                    and (m["data"].get("data") or {}).get("failsafe") == kind]
        # GF_ACTION 1 (Warning): PX4 says "Geofence: exceeding maximum distance to Home" and flies on. Its
        # "Failsafe activated" comes in the same instant, so that first text may not reach the service (see the
        # module's docstring); a second breach (altitude) is reported with no failsafe text after it
        await asyncio.to_thread(fenced_px4.wait_console, "exceeding maximum distance to Home", 30)
        px4_param(fenced_px4, "GF_MAX_VER_DIST", CEILING_M)
        await asyncio.to_thread(fenced_px4.wait_console, "exceeding maximum altitude above Home", 30)
        await wait_for(lambda: alerts_heard("geofence"), 30, 0.2)
        assert await mission_status() == "running"           # a warning interrupts nothing
        # then the fence's action is raised to Return: PX4 holds COM_FAIL_ACT_T (5 s), then returns by itself
        px4_param(fenced_px4, "GF_ACTION", GF_ACTION_RETURN)

        async def interrupted() -> bool:
            return await mission_status() == "interrupted"
        try:
            await wait_for(interrupted, 60, 0.5)
        except asyncio.TimeoutError:
            events = (await client.get("/api/events", params={"limit": 1000})).json()
            raise AssertionError("not interrupted; the service's events:\n" +
                                 "\n".join(e["message"] for e in events)) from None

        await wait_for(lambda: alerts_heard("mode"), 30, 0.2)
        events = (await client.get("/api/events", params={"limit": 1000})).json()
        failsafes = {e["data"]["failsafe"]: e for e in events if e["kind"] == "alert"
                     and (e["data"] or {}).get("failsafe")}
        story = "\n".join(e["message"] for e in events)
        assert "geofence" in failsafes and "mode" in failsafes, story
        assert "Geofence" in failsafes["geofence"]["message"], story            # PX4's own words
        # GF_ACTION 3: PX4 holds COM_FAIL_ACT_T (5 s), then returns: the failsafe is reported in either mode
        assert "HOLD" in failsafes["mode"]["message"] or "RETURN_TO_LAUNCH" in failsafes["mode"]["message"], story
        assert "geofence action" in failsafes["mode"]["message"], story
        assert f"Mission {mission_id} interrupted" in failsafes["mode"]["message"], story

        # still returning (about 100 m to fly home): resume would fly it out of the fence again
        r = await client.post("/api/vehicles/uav1/commands", json={"command": "resume"})
        assert r.status_code == 409, r.text
        assert "geofence" in r.json()["message"] or "disarmed on the ground" in r.json()["message"], r.text
        assert await mission_status() == "interrupted"
        print(f"\ngeofence breach seen and the mission interrupted {time.monotonic() - started:.0f} s after "
              f"the service started; alerts: {[failsafes[k]['message'] for k in ('geofence', 'mode')]}")
