"""``groundstation demo``: the whole operation hands-free against the project's mock vehicles.

It starts, on loopback: a simulated world at the Leixoes origin with a synthetic drifting slick,
a mock PX4 UAV (MAVLink/UDP, flown by the real MAVSDK link), a mock ArduPilot ASV
(MAVLink/UDP, the real pymavlink link), the mock UAV's camera as an MJPEG stream, and the real
service in auto mode. It then does what an operator would through the REST API: report the
slick's rough position. The pipeline climbs the UAV until the slick is in view, maps it,
plans both vehicles, approves (auto), uploads, starts and monitors to completion.

The mission report (``--report FILE``) is measured against the simulator's truth, never the plan:

- ``uav_coverage``: share of the true slick that received product according to the mock's spray
  log, in the slick's own frame (each drop is moved back by the drift since t = 0);
  ``uav_coverage_half_rate``: the same, counting only cells that got at least half the planned rate;
- ``asv_min_clearance_m``: the smallest distance from the ASV's actual track (sampled from the
  mock) to the slick at that moment (negative = inside the oil);
- ``asv_loop_closed``: the actual track passed every loop waypoint it was given (as planned, or moved
  with the drift when the service knows it) within the acceptance radius and came back to the first;
- durations (wall and simulated) and the product used.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import logging
import math
import secrets
import sys
import tempfile
import time
import webbrowser
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import httpx
import numpy as np
from shapely.geometry import Point, Polygon, shape

from groundstation.errors import GroundStationError, InputError
from groundstation.geo import LEIXOES_LAT, LEIXOES_LON, LocalFrame
from groundstation.model import STORK_I, GeoPoint

log = logging.getLogger(__name__)

ROOT = Path(__file__).resolve().parents[2]


def add_demo_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--headless", action="store_true", help="no browser; run to completion and exit")
    parser.add_argument("--speed", type=float, default=5.0, help="simulated seconds per wall second (default 5)")
    parser.add_argument("--report", type=Path, help="write the JSON mission report here")
    parser.add_argument("--port", type=int, default=8080, help="service port (0 = any free port; default 8080)")
    parser.add_argument("--no-browser", action="store_true", help="do not open the dashboard")
    parser.add_argument("--slick", type=Path, help="slick outline (GeoJSON, WGS84) instead of the synthetic blob")
    parser.add_argument("--seed", type=int, default=3, help="seed of the synthetic slick (default 3)")
    parser.add_argument("--radius-m", type=float, default=50.0, help="radius of the synthetic slick (default 50)")
    parser.add_argument("--drift-mps", type=float, default=0.1,
                        help="slick drift speed towards the north-east, m/s (default 0.1))")
    parser.add_argument("--drift-model", choices=("forecast", "estimate", "none"), default="forecast",
                        help="what the service knows of the drift: the forecast current (the simulator's own; "
                             "default), only what it measures with the camera, or nothing (it then plans as if the "
                             "slick stood still)")
    parser.add_argument("--rate-kg-per-ha", type=float, default=4.0,
                        help="powder application rate (default 4 kg/ha: one 4.9 kg load covers the demo slick)")
    parser.add_argument("--data-dir", type=Path, help="service data directory (default: a temporary one)")
    parser.add_argument("--timeout", type=float, default=280.0, help="give up after this many wall seconds")


def run_demo(args: argparse.Namespace) -> int:
    return asyncio.run(_main(args))


# ---------------------------------------------------------------------- the simulated scene

@dataclass(frozen=True)
class Scenario:
    frame: LocalFrame
    slick_enu: Polygon
    uav_home: GeoPoint
    asv_home: GeoPoint
    reported: tuple[float, float]          # lat, lon the operator is told (not exact)
    drift_en_mps: tuple[float, float]


def make_scenario(args: argparse.Namespace) -> Scenario:
    frame = LocalFrame(LEIXOES_LAT, LEIXOES_LON)
    if args.slick:
        try:
            data = json.loads(Path(args.slick).read_text())
        except (OSError, ValueError) as exc:
            raise InputError(f"cannot read the demo slick {args.slick}: {exc}") from exc
        geom = shape(data["features"][0]["geometry"] if "features" in data else data)
        slick = frame.geom_to_enu(geom)
        if not isinstance(slick, Polygon):
            slick = max(slick.geoms, key=lambda p: p.area)
    else:
        from groundstation.sim.render import random_slick

        slick = random_slick(np.random.default_rng(args.seed), (0.0, 0.0), args.radius_m, lobes=4)
    c = slick.centroid
    minx, miny, maxx, maxy = slick.bounds

    def geo(e: float, n: float) -> GeoPoint:
        lon, lat = frame.to_wgs84(e, n)
        return GeoPoint(float(lat), float(lon), 0.0)

    uav_home = geo(c.x - 30.0, miny - 60.0)
    asv_home = geo(c.x + 20.0, miny - 45.0)
    rep = geo(c.x + 8.0, c.y - 6.0)                 # the report is a few metres off
    heading = math.radians(45.0)
    drift = (args.drift_mps * math.sin(heading), args.drift_mps * math.cos(heading))
    return Scenario(frame, slick, uav_home, asv_home, (rep.lat_deg, rep.lon_deg), drift)


@dataclass
class Truth:
    """What the simulator knows: the ASV's actual track (sampled) and when things happened."""

    asv_track: list[tuple[float, float, float]] = field(default_factory=list)   # sim t, east, north
    uav_track: list[tuple[float, float, float, float]] = field(default_factory=list)


async def sample_tracks(world: Any, uav: Any, asv: Any, truth: Truth, every_s: float = 0.05) -> None:
    while True:
        t = world.clock.now()
        truth.asv_track.append((t, asv.boat.east_m, asv.boat.north_m))
        s = uav.model.state
        truth.uav_track.append((t, s.east, s.north, s.up))
        await asyncio.sleep(every_s)


# ---------------------------------------------------------------------- the report (truth)

def uav_coverage(world: Any, slick0: Polygon, drift: tuple[float, float], vehicle_id: str = "uav1",
                 min_kg_per_m2: float = 1e-9) -> float:
    """Share of the slick (in its own frame) that got at least ``min_kg_per_m2``, from the mock's spray log."""
    from groundstation.sim.world import DoseMap

    minx, miny, maxx, maxy = slick0.bounds
    half = max(abs(minx), abs(maxx), abs(miny), abs(maxy)) + 100.0
    dose = DoseMap(half_size_m=half, cell_m=0.5)
    for d in world.spray.drops:
        if d.vehicle_id == vehicle_id:
            dose.deposit(d.east_m - drift[0] * d.time_s, d.north_m - drift[1] * d.time_s, d.width_m, d.kg)
    return dose.coverage_of(slick0, min_kg_per_m2)


def asv_clearance(track: list[tuple[float, float, float]], slick0: Polygon, drift: tuple[float, float],
                  started_s: float) -> float:
    """Smallest signed distance from the actual track to the slick at that time (inside < 0)."""
    best = math.inf
    for t, e, n in track:
        if t < started_s:
            continue
        p = Point(e - drift[0] * t, n - drift[1] * t)     # the boat in the slick's frame
        d = -slick0.exterior.distance(p) if slick0.contains(p) else slick0.distance(p)
        best = min(best, d)
    return best


def loop_closed(track: list[tuple[float, float, float]], loop_en: list[tuple[float, float]],
                radius_m: float, started_s: float, closing: tuple[float, float] | None = None) -> bool:
    """The track passed every loop waypoint in order and returned to the first (or to ``closing``: where
    the mission's last waypoint, the first one moved on with the drift, put it)."""
    pts = np.array([(e, n) for t, e, n in track if t >= started_s])
    if len(pts) == 0 or len(loop_en) < 3:
        return False
    i = 0
    for target in [*loop_en, closing or loop_en[0]]:
        d = np.hypot(pts[i:, 0] - target[0], pts[i:, 1] - target[1])
        hits = np.nonzero(d <= radius_m)[0]
        if len(hits) == 0:
            return False
        i += int(hits[0])
    return True


def build_report(scenario: Scenario, world: Any, truth: Truth, operation: dict[str, Any],
                 plan: dict[str, Any] | None, asv_mission: list[tuple[float, float]], wall_s: float,
                 args: argparse.Namespace) -> dict[str, Any]:
    run_started = 0.0   # the whole track: the transit to the loop must not cross oil either
    report: dict[str, Any] = {
        "completed": operation.get("state") == "completed",
        "operation": operation,
        "speed": args.speed,
        "wall_time_s": round(wall_s, 2),
        "sim_time_s": round(world.clock.now(), 1),
        "slick_area_m2": round(scenario.slick_enu.area, 1),
        "drift_mps": args.drift_mps,
        "drift_model": args.drift_model,
        "uav_coverage": round(uav_coverage(world, scenario.slick_enu, scenario.drift_en_mps), 4),
        "uav_coverage_half_rate": round(uav_coverage(world, scenario.slick_enu, scenario.drift_en_mps,
                                                     min_kg_per_m2=args.rate_kg_per_ha / 1e4 / 2), 4),
        "uav_product_kg": round(world.spray.total_kg("uav1"), 3),
        "asv_product_kg": round(world.spray.total_kg("asv1"), 3),
        "asv_min_clearance_m": round(asv_clearance(truth.asv_track, scenario.slick_enu, scenario.drift_en_mps,
                                                   run_started), 2),
        # the mission repeats its first waypoint at the end (moved on with the drift): that closes the loop
        "asv_loop_closed": loop_closed(truth.asv_track, asv_mission[:-1], 12.0, run_started,
                                       closing=asv_mission[-1] if asv_mission else None),
        "asv_track_points": len(truth.asv_track),
        "durations_s": {"wall": round(wall_s, 2), "operation_wall": operation.get("times_s", {}),
                        "sim": round(world.clock.now(), 1)},
    }
    report["product_kg"] = round(report["uav_product_kg"] + report["asv_product_kg"], 3)
    if plan is not None:
        report["plan_id"] = plan["id"]
        report["plan"] = {k: plan["report"].get(k) for k in ("product_kg", "spill_area_m2", "compute_time_s", "drift")}
    return report


# ---------------------------------------------------------------------- the run

async def _main(args: argparse.Namespace) -> int:
    from groundstation.service.app import build_services, create_app
    from groundstation.service.config import config_from_mapping
    from groundstation.service.pipeline import OperationSettings, attach_pipeline
    from groundstation.service.plans import PlanRequest
    from groundstation.service.server import running
    from groundstation.sim.asv import MockASV
    from groundstation.sim.camera_stream import CameraStream, mock_pose_source
    from groundstation.sim.px4 import MockPX4, Px4Config
    from groundstation.sim.world import SimClock, Vector2, World

    wall0 = time.monotonic()
    scenario = make_scenario(args)
    world = World(frame=scenario.frame, clock=SimClock(args.speed), slick=scenario.slick_enu,
                  current=Vector2(*scenario.drift_en_mps))
    uav_port, asv_port = _free_udp_port(), _free_udp_port()
    plan = PlanRequest(spill_id=0, application_rate_kg_per_ha=args.rate_kg_per_ha)
    # the spreader's flow is set to the plan's rate at the UAV's cruise speed, as a crew would calibrate it
    flow = plan.application_rate_kg_per_ha / 1e4 * plan.coverage().swath_m * STORK_I.cruise_speed_mps
    data_dir = args.data_dir or Path(tempfile.mkdtemp(prefix="groundstation-demo-"))
    token = secrets.token_urlsafe(24)
    async with contextlib.AsyncExitStack() as stack:
        uav = await stack.enter_async_context(_started(MockPX4(
            world=world, config=replace(Px4Config(), target=("127.0.0.1", uav_port), home=scenario.uav_home,
                                        flow_kg_per_s=flow))))
        asv = await stack.enter_async_context(_started(MockASV(
            target=("127.0.0.1", asv_port), home=scenario.asv_home, world=world)))
        stream = await stack.enter_async_context(_started(CameraStream(world, mock_pose_source(uav), fps=4.0)))
        config = config_from_mapping({
            "host": "127.0.0.1", "port": args.port, "data_dir": str(data_dir), "token": token, "auto": True,
            "vehicles": [{"vehicle_id": "uav1", "kind": "uav", "url": f"udpin://127.0.0.1:{uav_port}"},
                         {"vehicle_id": "asv1", "kind": "asv", "url": f"udpin:127.0.0.1:{asv_port}",
                          "sprinkler_aim_channel": asv.sprinkler.aim_channel,
                          "pump_channel": asv.sprinkler.pump_channel}],
            "camera": {"url": stream.url, "vehicle_id": "uav1"},
            "link_lost_after_s": 5.0,
            # the operator's forecast: the current the slick drifts with (the simulator's own, here)
            "drift": {"current_mps": list(scenario.drift_en_mps) if args.drift_model == "forecast" else [0.0, 0.0],
                      "estimate": args.drift_model == "estimate"},
        })
        services = build_services(config, clock=world.clock.now)   # the drift runs on simulated time
        operation = attach_pipeline(services, OperationSettings(auto=True, plan=plan))
        server = await stack.enter_async_context(running(create_app(services), config.host, config.port))
        print(f"demo: service on {server.url} (token {token}); data in {data_dir}", file=sys.stderr, flush=True)
        if not args.headless:
            print(f"demo: dashboard at {server.url}/?token={token}", flush=True)
        if not args.headless and not args.no_browser:
            webbrowser.open(f"{server.url}/?token={token}")
        truth = Truth()
        sampler = asyncio.create_task(sample_tracks(world, uav, asv, truth))
        sim_times: dict[str, float] = {}
        try:
            await _operate(server.url, token, scenario, services, operation, world, sim_times,
                           args.timeout - (time.monotonic() - wall0))
        finally:
            sampler.cancel()
        described = operation.describe()
        described["sim_times_s"] = sim_times
        plan = services.plans.get(operation.plan_id) if operation.plan_id else None
        asv_loop = _asv_loop_en(services, operation.plan_id, scenario.frame)
        report = build_report(scenario, world, truth, described, plan, asv_loop, time.monotonic() - wall0, args)
        if args.report:
            args.report.parent.mkdir(parents=True, exist_ok=True)
            args.report.write_text(json.dumps(report, indent=2, default=str))
        print(json.dumps({k: report[k] for k in ("completed", "uav_coverage", "asv_min_clearance_m",
                                                  "asv_loop_closed", "product_kg", "wall_time_s")}),
              flush=True)
        if not args.headless:
            print("demo: finished; the service keeps running until Ctrl+C", file=sys.stderr)
            with contextlib.suppress(asyncio.CancelledError):
                while not server.server.should_exit:
                    await asyncio.sleep(0.5)
    return 0 if report["completed"] else 1


async def _operate(url: str, token: str, scenario: Scenario, services: Any, operation: Any, world: Any,
                   sim_times: dict[str, float], timeout_s: float) -> None:
    """What the operator does: wait for both vehicles, report the slick's position, watch."""
    deadline = time.monotonic() + timeout_s
    headers = {"Authorization": f"Bearer {token}"}
    async with httpx.AsyncClient(base_url=url, headers=headers, timeout=60.0) as client:
        while True:
            links = (await client.get("/api/health")).json()["vehicles"]
            if all(v == "connected" for v in links.values()):
                break
            if time.monotonic() > deadline:
                raise GroundStationError(f"the mock vehicles did not connect: {links}")
            await asyncio.sleep(0.3)
        r = await client.post("/api/operation/survey",
                              json={"lat_deg": scenario.reported[0], "lon_deg": scenario.reported[1]})
        if r.status_code != 200:
            raise GroundStationError(f"survey refused: {r.text}")
        last = None
        while time.monotonic() < deadline:
            state = operation.state.value
            if state != last:
                sim_times[state] = world.clock.now()
                print(f"demo: {state} (sim {world.clock.now():.0f} s)", file=sys.stderr, flush=True)
                last = state
            if state in ("completed", "failed"):
                return
            await asyncio.sleep(0.2)
        print("demo: timed out", file=sys.stderr)


def _asv_loop_en(services: Any, plan_id: int | None, frame: LocalFrame) -> list[tuple[float, float]]:
    """The ASV's loop waypoints as uploaded (moved with the drift when the service knows it)."""
    if plan_id is None:
        return []
    from groundstation.planning.missions import nav_positions
    from groundstation.service.codec import flown_mission

    try:
        row = services.store.missions.for_plan_vehicle(plan_id, "asv1")
    except GroundStationError:
        return []
    mission = flown_mission(row)
    out = []
    for lat, lon in nav_positions(mission.items):
        e, n = frame.to_enu(lon, lat)
        out.append((float(e), float(n)))
    return out


def _free_udp_port() -> int:
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@contextlib.asynccontextmanager
async def _started(thing: Any) -> Any:
    await thing.start()
    try:
        yield thing
    finally:
        with contextlib.suppress(Exception):
            await thing.stop()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="groundstation demo", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    add_demo_arguments(parser)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    return run_demo(parser.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
