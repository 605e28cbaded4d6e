"""``groundstation sim``: run the mock UAV (PX4) and mock ASV (ArduPilot Rover) until Ctrl-C.

As PX4 SITL does it: the UAV sends MAVLink 2 to UDP 127.0.0.1:14540 from port 14580 and
answers whoever talks to it; the ASV sends to 127.0.0.1:14541 from 14581. Both start at the
Leixoes origin. The UAV's camera is an MJPEG stream on http://127.0.0.1:8081/stream.mjpg.
"""

from __future__ import annotations

import argparse
import logging
import math
from dataclasses import replace
from typing import TYPE_CHECKING, Any

from groundstation.commands.arguments import accept_negative_values, latlon, number_pair
from groundstation.errors import InputError

if TYPE_CHECKING:  # the simulator is imported when it runs: `groundstation --help` stays cheap
    import contextlib

    from groundstation.sim.vehicles import CameraStream, LinkFaults, MockASV, MockPX4, World

#: Leixoes harbour, the thesis' field test (as groundstation.geo.LEIXOES_LAT / LEIXOES_LON).
LEIXOES = (41.1790, -8.7150)

log = logging.getLogger("groundstation.sim")

DESCRIPTION = """\
Run the mock UAV (PX4 multirotor) and mock ASV (ArduPilot Rover boat) until Ctrl-C.
As PX4 SITL does it, the UAV sends MAVLink 2 to UDP 127.0.0.1:14540 from port 14580 and
answers whoever talks to it; the ASV sends to 127.0.0.1:14541 from 14581. Both start at
the Leixoes origin. The UAV camera is MJPEG on http://127.0.0.1:8081/stream.mjpg.
"""

EPILOG = """\
connect to it:
  MAVSDK (this project's Px4Link): udpin://0.0.0.0:14540   (ASV link: udpin 14541)
  MAVProxy:  mavproxy.py --master=udpin:0.0.0.0:14540
  QGroundControl listens on 14550: run with --uav-target 127.0.0.1:14550
faults apply to both vehicles; several can be combined, e.g.
  groundstation sim --speed 20 --loss 10 --latency 0.05 --deny-arm --reject-mission NO_SPACE
"""


def _address(text: str) -> tuple[str, int]:
    host, _, port = text.rpartition(":")
    try:
        number = int(port)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"{text!r} is not HOST:PORT (e.g. 127.0.0.1:14540)") from exc
    if not 0 <= number <= 65535:
        raise argparse.ArgumentTypeError(f"port {number} is out of range 0-65535")
    return host or "127.0.0.1", number


def _key(text: str) -> bytes:
    try:
        key = bytes.fromhex(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError("the signing key is 64 hex digits (32 bytes)") from exc
    if len(key) != 32:
        raise argparse.ArgumentTypeError(f"the signing key is 32 bytes (64 hex digits), got {len(key)} bytes")
    return key


def register(subparsers: Any) -> None:
    p = accept_negative_values(subparsers.add_parser(
        "sim", help="run the mock UAV (PX4) and mock ASV on UDP", description=DESCRIPTION, epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter))
    _add_vehicle_args(p)
    _add_world_args(p)
    _add_fault_args(p)
    p.set_defaults(func=run)


def _add_vehicle_args(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("vehicles and addresses")
    g.add_argument("--uav-target", type=_address, default=("127.0.0.1", 14540), metavar="HOST:PORT",
                   help="where the UAV sends (default 127.0.0.1:14540)")
    g.add_argument("--uav-bind", type=_address, default=("127.0.0.1", 14580), metavar="HOST:PORT",
                   help="the UAV's own port, answered on (default 127.0.0.1:14580; port 0 = any)")
    g.add_argument("--asv-target", type=_address, default=("127.0.0.1", 14541), metavar="HOST:PORT",
                   help="where the ASV sends (default 127.0.0.1:14541)")
    g.add_argument("--asv-bind", type=_address, default=("127.0.0.1", 14581), metavar="HOST:PORT",
                   help="the ASV's own port (default 127.0.0.1:14581)")
    g.add_argument("--no-uav", action="store_true", help="run the ASV only")
    g.add_argument("--no-asv", action="store_true", help="run the UAV only")
    g.add_argument("--uav-home", "--home", type=latlon, default=LEIXOES, metavar="LAT,LON",
                   help="the UAV's launch point, the world's origin (default Leixoes 41.1790,-8.7150)")
    g.add_argument("--asv-start", type=latlon, default=None, metavar="LAT,LON",
                   help="the ASV's start (default: --uav-home)")
    g.add_argument("--signing-key", type=_key, metavar="HEX",
                   help="MAVLink 2 signing key, 64 hex digits: sign everything, ignore unsigned packets")
    g.add_argument("--camera-port", type=int, default=8081, metavar="PORT",
                   help="UAV camera MJPEG port (default 8081; 0 = any free port)")
    g.add_argument("--camera-fps", type=float, default=2.0, help="camera frames per second (default 2)")
    g.add_argument("--no-camera", action="store_true", help="no camera stream")


def _add_world_args(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("world")
    g.add_argument("--speed", type=float, default=1.0, metavar="FACTOR",
                   help="simulated seconds per wall second (default 1; 20 flies 20x faster); the UAV's "
                        "heartbeat and telemetry rates are per simulated second, as PX4 SITL in lockstep")
    wind = g.add_mutually_exclusive_group()
    wind.add_argument("--wind-mps", type=number_pair, default=None, metavar="EAST,NORTH",
                      help="wind at 10 m, toward, m/s (as plan --wind-mps; default 0,0)")
    wind.add_argument("--wind", type=number_pair, default=None, metavar="MPS,TOWARDS_DEG",
                      help="the same as speed and the compass bearing it blows towards (older form)")
    current = g.add_mutually_exclusive_group()
    current.add_argument("--current-mps", type=number_pair, default=None, metavar="EAST,NORTH",
                         help="sea current, toward, m/s (as plan --current-mps; default 0,0)")
    current.add_argument("--current", type=number_pair, default=None, metavar="MPS,TOWARDS_DEG",
                         help="the same as speed and compass bearing (older form)")
    g.add_argument("--slick", metavar="FILE", help="a slick file (GeoJSON, KML, shapefile ...) that drifts "
                   "with the current and 3%% of the wind; the camera sees it")
    g.add_argument("--duration-s", "--duration", type=float, metavar="S",
                   help="stop after S wall seconds (default: Ctrl-C)")


def _add_fault_args(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("faults (both vehicles)")
    g.add_argument("--loss-pct", "--loss", type=float, default=0.0, metavar="PCT",
                   help="packet loss each way, percent")
    g.add_argument("--latency-s", "--latency", type=float, default=0.0, metavar="S",
                   help="extra latency each way, seconds")
    g.add_argument("--drop-link", type=number_pair, metavar="AFTER_S,FOR_S",
                   help="cut the link AFTER_S seconds after start for FOR_S seconds")
    g.add_argument("--reject-mission", choices=("NO_SPACE", "DENIED"), help="refuse every mission upload")
    g.add_argument("--drop-link-after-items", type=int, metavar="N",
                   help="UAV: cut the link for 10 s after N items of an upload")
    g.add_argument("--deny-arm", action="store_true", help="refuse to arm (COMMAND_ACK DENIED)")
    g.add_argument("--ignore-command", type=int, action="append", default=[], metavar="MAV_CMD",
                   help="never answer this MAV_CMD number (repeatable), e.g. 400 = arm")
    g.add_argument("--gps-lost", action="store_true", help="no GPS fix: no arming, landing / hold failsafe")
    g.add_argument("--battery-pct", "--battery", type=float, metavar="PCT",
                   help="start with this battery level (low -> RTL)")


# ----------------------------------------------------------------------------- building


def _vector(cartesian: tuple[float, float] | None, polar: tuple[float, float] | None) -> Any:
    """EAST,NORTH (m/s) or the older MPS,TOWARDS_DEG, as a world vector (zero when neither)."""
    from groundstation.sim.vehicles import Vector2

    if cartesian is not None:
        return Vector2(*cartesian)
    return Vector2.from_bearing(*polar) if polar is not None else Vector2()


def build_world(args: argparse.Namespace) -> World:
    from groundstation.geo import LocalFrame
    from groundstation.sim.vehicles import SimClock, World

    if not (math.isfinite(args.speed) and args.speed > 0):
        raise InputError(f"--speed {args.speed}: give a factor > 0 (1 = real time)")
    frame = LocalFrame(*args.uav_home)
    world = World(frame=frame, clock=SimClock(args.speed), wind=_vector(args.wind_mps, args.wind),
                  current=_vector(args.current_mps, args.current))
    if args.slick:
        from groundstation.io.spill import read_spill

        world.slick = read_spill(args.slick, frame=frame).geometry
    return world


def _link_faults(args: argparse.Namespace) -> LinkFaults:
    from groundstation.sim.vehicles import LinkFaults

    if not 0.0 <= args.loss_pct <= 100.0:
        raise InputError(f"--loss-pct {args.loss_pct}: give a percentage 0-100")
    return LinkFaults(loss_out_pct=args.loss_pct, loss_in_pct=args.loss_pct, latency_s=max(args.latency_s, 0.0))


def build_uav(args: argparse.Namespace, world: World) -> MockPX4:
    from groundstation.model import STORK_I, GeoPoint
    from groundstation.sim.transport import DIALECT as mav
    from groundstation.sim.vehicles import MissionFaults, MockPX4, Px4Config, Px4Faults

    faults = Px4Faults(link=_link_faults(args), gps_lost=args.gps_lost, ignore_commands=set(args.ignore_command),
                       mission=MissionFaults(reject_result=_mission_result(args.reject_mission),
                                             drop_link_after_items=args.drop_link_after_items))
    if args.deny_arm:
        faults.command_results[mav.MAV_CMD_COMPONENT_ARM_DISARM] = mav.MAV_RESULT_DENIED
    config = Px4Config(target=args.uav_target, bind=args.uav_bind, home=GeoPoint(*args.uav_home),
                       profile=replace(STORK_I, home=GeoPoint(*args.uav_home)), signing_key=args.signing_key,
                       battery_pct=100.0 if args.battery_pct is None else args.battery_pct)
    return MockPX4(world, config, faults)


def _mission_result(name: str | None) -> int | None:
    from groundstation.sim.transport import DIALECT as mav

    return None if name is None else int(getattr(mav, f"MAV_MISSION_{name}"))


def build_asv(args: argparse.Namespace, world: World) -> MockASV:
    from groundstation.model import GeoPoint
    from groundstation.sim.transport import DIALECT as mav
    from groundstation.sim.vehicles import AsvFaults, MockASV

    faults = AsvFaults(mission_reject=args.reject_mission, gps_lost=args.gps_lost, battery_pct=args.battery_pct,
                       ignore_commands=set(args.ignore_command))
    if args.deny_arm:
        faults.deny_commands[mav.MAV_CMD_COMPONENT_ARM_DISARM] = "DENIED"
    return MockASV(target=args.asv_target, bind=args.asv_bind, home=GeoPoint(*(args.asv_start or args.uav_home)),
                   faults=faults,
                   link_faults=_link_faults(args), signing_key=args.signing_key, world=world)


# ----------------------------------------------------------------------------- running


def run(args: argparse.Namespace) -> int:
    if args.no_uav and args.no_asv:
        raise InputError("--no-uav and --no-asv together leave nothing to run; drop one")
    try:
        import asyncio

        asyncio.run(_main(args))
    except OSError as exc:
        raise InputError(f"cannot open a port: {exc}; another simulator or PX4 SITL may be running - stop it "
                         "or choose other ports (--uav-bind, --asv-bind, --camera-port)") from exc
    return 0


async def _main(args: argparse.Namespace) -> None:
    import contextlib

    from groundstation.sim.vehicles import CameraStream, mock_pose_source

    world = build_world(args)
    async with contextlib.AsyncExitStack() as stack:
        uav = None if args.no_uav else await stack.enter_async_context(build_uav(args, world))
        asv = None if args.no_asv else await _start_asv(stack, build_asv(args, world))
        camera = None
        if uav is not None and not args.no_camera:
            camera = CameraStream(world, mock_pose_source(uav), fps=args.camera_fps, port=args.camera_port)
            await stack.enter_async_context(camera)
        _announce(args, uav, asv, camera)
        await _supervise(args, uav, asv)


async def _start_asv(stack: contextlib.AsyncExitStack, asv: MockASV) -> MockASV:
    await asv.start()
    stack.push_async_callback(asv.stop)
    return asv


def _announce(args: argparse.Namespace, uav: MockPX4 | None, asv: MockASV | None,
              camera: CameraStream | None) -> None:
    if uav is not None:
        host, port = uav.endpoint.local_address
        print(f"UAV  (PX4, sysid 1)  sends to {args.uav_target[0]}:{args.uav_target[1]} from {host}:{port}"
              f"  -> MAVSDK udpin://0.0.0.0:{args.uav_target[1]}", flush=True)
    if asv is not None:
        host, port = asv.endpoint.local_address
        print(f"ASV  (Rover, sysid {asv.sysid})  sends to {args.asv_target[0]}:{args.asv_target[1]} from "
              f"{host}:{port}", flush=True)
    if camera is not None:
        print(f"UAV camera  {camera.url}", flush=True)
    print(f"home {args.uav_home[0]:.5f},{args.uav_home[1]:.5f}  speed x{args.speed:g}  (Ctrl-C to stop)", flush=True)


async def _supervise(args: argparse.Namespace, uav: MockPX4 | None, asv: MockASV | None) -> None:
    import asyncio

    loop = asyncio.get_running_loop()
    started = loop.time()
    dropped = False
    while args.duration_s is None or loop.time() - started < args.duration_s:
        if args.drop_link and not dropped and loop.time() - started >= args.drop_link[0]:
            for vehicle in (uav, asv):
                if vehicle is not None:
                    vehicle.endpoint.drop_link(args.drop_link[1])
            dropped = True
            log.info("link cut for %.1f s", args.drop_link[1])
        await asyncio.sleep(0.2)
