"""``groundstation demo``: the whole operation hands-free against the project's mock vehicles.

It starts, on loopback: a simulated world at the Leixoes origin with a synthetic drifting slick,
a mock PX4 UAV (MAVLink/UDP, flown by the real MAVSDK link), a mock ArduPilot ASV
(MAVLink/UDP, the real pymavlink link), the mock UAV's camera as an MJPEG stream, and the real
service in auto mode. It then does what an operator would through the REST API: report the
slick's rough position. The pipeline climbs the UAV until the slick is in view, maps it,
plans both vehicles, approves (auto), uploads, starts and monitors to completion.

The mission report (``--report FILE``) is measured against the simulator's truth, never the plan:
coverage of the true slick by the UAV's spray log, the ASV's actual clearance from the oil and whether
its loop closed, durations and product used (:mod:`groundstation.demo.report`).

The mocks are wired to the service from outside, as an operator's vehicles would be: the service is
built from a configuration naming their UDP ports and knows nothing of the simulator.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import logging
import secrets
import shutil
import socket
import sys
import tempfile
import time
import webbrowser
from dataclasses import replace
from pathlib import Path
from typing import Any

import httpx

from groundstation.commands.arguments import accept_negative_values
from groundstation.demo.options import add_demo_arguments
from groundstation.demo.report import build_report
from groundstation.demo.scene import Scenario, Truth, make_scenario, sample_tracks
from groundstation.errors import GroundStationError
from groundstation.geo import LocalFrame
from groundstation.model import STORK_I
from groundstation.planning.missions import nav_positions
from groundstation.service.app import build_services, create_app
from groundstation.service.codec import flown_mission
from groundstation.service.config import config_from_mapping
from groundstation.service.pipeline import OperationSettings, attach_pipeline
from groundstation.service.plans import PlanRequest
from groundstation.service.server import running
from groundstation.sim.asv import MockASV
from groundstation.sim.camera_stream import CameraStream, mock_pose_source
from groundstation.sim.px4 import MockPX4, Px4Config
from groundstation.sim.world import SimClock, Vector2, World

log = logging.getLogger(__name__)


def run_demo(args: argparse.Namespace) -> int:
    """The demo with the options of :func:`~groundstation.demo.options.add_demo_arguments`; 0 when completed."""
    return asyncio.run(_main(args))


async def _main(args: argparse.Namespace) -> int:
    temporary = args.data_dir is None
    data_dir = args.data_dir or Path(tempfile.mkdtemp(prefix="groundstation-demo-"))
    try:
        return await _demo(args, data_dir, temporary)
    finally:
        if temporary:       # after everything that wrote there has stopped (the store closes with the service)
            shutil.rmtree(data_dir, ignore_errors=True)


async def _demo(args: argparse.Namespace, data_dir: Path, temporary: bool) -> int:
    wall0 = time.monotonic()
    scenario = make_scenario(args)
    world = World(frame=scenario.frame, clock=SimClock(args.speed), slick=scenario.slick_enu,
                  current=Vector2(*scenario.drift_en_mps))
    uav_port, asv_port = _free_udp_port(), _free_udp_port()
    plan = PlanRequest(spill_id=0, application_rate_kg_per_ha=args.rate_kg_per_ha)
    # the spreader's flow is set to the plan's rate at the UAV's cruise speed, as a crew would calibrate it
    flow = plan.application_rate_kg_per_ha / 1e4 * plan.coverage().swath_m * STORK_I.cruise_speed_mps
    token = secrets.token_urlsafe(24)
    stopping = _Stopwatch()
    # the exit stack unwinds in reverse: stopwatch, camera stream, service (operation, fleet, store), ASV, UAV
    async with contextlib.AsyncExitStack() as stack:
        stack.callback(stopping.report)
        uav = await stack.enter_async_context(_started(MockPX4(
            world=world, config=replace(Px4Config(), target=("127.0.0.1", uav_port), home=scenario.uav_home,
                                        flow_kg_per_s=flow))))
        asv = await stack.enter_async_context(_started(MockASV(
            target=("127.0.0.1", asv_port), home=scenario.asv_home, world=world)))
        stream = await CameraStream(world, mock_pose_source(uav), fps=4.0).start()
        try:
            config = _service_config(args, data_dir, token, uav_port, asv_port, asv, stream, scenario)
            services = build_services(config, clock=world.clock.now)   # the drift runs on simulated time
            operation = attach_pipeline(services, OperationSettings(auto=True, plan=plan))
            server = await stack.enter_async_context(running(create_app(services), config.host, config.port))
        finally:
            # the camera goes before the service: the service's camera reader waits for its thread, which
            # waits for a frame this very event loop would have to send (a 5 s read timeout per exit)
            stack.push_async_callback(_quietly, stream.stop)
        stack.callback(stopping.start)
        kept = " (temporary: removed at exit; --data-dir DIR keeps it)" if temporary else ""
        print(f"demo: service on {server.url} (token {token}); data in {data_dir}{kept}", file=sys.stderr,
              flush=True)
        if not args.headless:
            print(f"demo: dashboard at {server.url}/?token={token}", flush=True)
        if not args.headless and not args.no_browser:
            webbrowser.open(f"{server.url}/?token={token}")
        truth = Truth()
        sampler = asyncio.create_task(sample_tracks(world, uav, asv, truth), name="demo-sampler")
        sim_times: dict[str, float] = {}
        try:
            await _operate(server.url, token, scenario, services, operation, world, sim_times,
                           args.timeout - (time.monotonic() - wall0))
        finally:
            sampler.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await sampler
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


class _Stopwatch:
    """How long the demo took to shut down (said in the log: a slow exit is seen)."""

    def __init__(self) -> None:
        self.started: float | None = None

    def start(self) -> None:
        self.started = time.monotonic()

    def report(self) -> None:
        if self.started is not None:
            log.info("demo: shut down in %.1f s (camera, service, vehicles)", time.monotonic() - self.started)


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


def _service_config(args: argparse.Namespace, data_dir: Path, token: str, uav_port: int, asv_port: int,
                    asv: MockASV, stream: CameraStream, scenario: Scenario) -> Any:
    """The service's configuration naming the mocks' UDP ports and the camera stream, as an operator's would."""
    return config_from_mapping({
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


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


async def _quietly(stop: Any) -> None:
    """A mock's stop, whose failure must not hide the demo's result."""
    with contextlib.suppress(Exception):
        await stop()


@contextlib.asynccontextmanager
async def _started(thing: Any) -> Any:
    await thing.start()
    try:
        yield thing
    finally:
        await _quietly(thing.stop)


def main(argv: list[str] | None = None) -> int:
    parser = accept_negative_values(argparse.ArgumentParser(prog="groundstation demo", description=__doc__,
                                                            formatter_class=argparse.RawDescriptionHelpFormatter))
    add_demo_arguments(parser)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    return run_demo(parser.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
