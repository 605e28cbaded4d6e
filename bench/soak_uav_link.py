"""Soak: the UAV link under heavy packet loss with commands flowing, to show the service side never dies.

The mock PX4 drops ``--loss-pct`` of the datagrams each way; the link (``--mode isolated``: the service's
default, MAVSDK in a supervised child process; ``inprocess``: Px4Link in this process, as before) gets a
command every half second for ``--minutes``: upload (9 items, verified), download, arm, start, pause, RTL, while
its state stream is read. Every call must end with a result, a typed refusal or a timeout, within its
bound; child deaths are counted (and recovered from). Not part of ``python -m bench`` (it runs for 20 min by
default): ``python bench/soak_uav_link.py --minutes 3`` for a short run; writes
bench/results/soak_uav_link.json.
"""

from __future__ import annotations

import argparse
import asyncio
import collections
import socket
import sys
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.common import write_result  # noqa: E402
from groundstation.errors import LinkError  # noqa: E402
from groundstation.geo import LEIXOES_LAT, LEIXOES_LON  # noqa: E402
from groundstation.links.isolated import IsolatedLink  # noqa: E402
from groundstation.links.px4 import Px4Link  # noqa: E402
from groundstation.model import NAN, GeoPoint, MavCmd, MavFrame, Mission, MissionItem  # noqa: E402
from groundstation.sim.px4 import MockPX4, Px4Config  # noqa: E402
from groundstation.sim.world import SimClock, World  # noqa: E402

#: A call taking longer than this is a hang, not a clean timeout (the link's own bounds are 10-30 s).
CALL_BOUND_S = 200.0
#: Between two commands (an operator's pace, sped up).
PAUSE_S = 0.5


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def mission() -> Mission:
    items = [MissionItem(MavCmd.NAV_WAYPOINT, MavFrame.GLOBAL_RELATIVE_ALT_INT, 0.0, 0.0, 0.0, NAN,
                         LEIXOES_LAT + k * 5e-5, LEIXOES_LON + (k % 2) * 5e-5, 10.0) for k in range(8)]
    return Mission("uav1", "uav", GeoPoint(LEIXOES_LAT, LEIXOES_LON),
                   (*items, MissionItem(MavCmd.NAV_RETURN_TO_LAUNCH, MavFrame.MISSION)))


async def read_states(link: Any, counts: collections.Counter[str]) -> None:
    while True:
        try:
            async for _ in link.states():
                counts["states"] += 1
        except LinkError as exc:
            counts[f"states ended {exc.result}"] += 1
        await asyncio.sleep(1.0)
        try:
            await link.connect(timeout_s=30.0)  # what the service's supervisor does
        except LinkError as exc:
            counts[f"reconnect {exc.result}"] += 1


async def soak(minutes: float, loss_pct: float, mode: str) -> dict[str, Any]:
    port = free_udp_port()
    mock = await MockPX4(World(clock=SimClock(speed=4.0)), Px4Config(target=("127.0.0.1", port))).start()
    url = f"udpin://127.0.0.1:{port}"
    link: Any = (IsolatedLink("uav1", "uav", "groundstation.links.px4:Px4Link", {"vehicle_id": "uav1", "url": url})
                 if mode == "isolated" else Px4Link("uav1", url))
    await link.connect(timeout_s=30.0)
    mock.endpoint.faults.loss_in_pct = mock.endpoint.faults.loss_out_pct = loss_pct
    outcomes: collections.Counter[str] = collections.Counter()
    stream: collections.Counter[str] = collections.Counter()
    reader = asyncio.create_task(read_states(link, stream))
    commands = [("upload", lambda: link.upload_mission(mission())), ("download", link.download_mission),
                ("arm", link.arm), ("start", link.start_mission), ("pause", link.pause),
                ("rtl", link.return_to_launch)]
    longest: dict[str, float] = {}
    t0 = time.monotonic()
    k = 0
    while time.monotonic() - t0 < minutes * 60.0:
        name, call = commands[k % len(commands)]
        k += 1
        start = time.monotonic()
        try:
            await asyncio.wait_for(call(), CALL_BOUND_S)
            outcomes[f"{name} ok"] += 1
        except TimeoutError:
            outcomes[f"{name} HUNG (> {CALL_BOUND_S:.0f} s)"] += 1
        except LinkError as exc:
            outcomes[f"{name} {type(exc).__name__} {exc.result}"] += 1
        longest[name] = max(longest.get(name, 0.0), time.monotonic() - start)
        await asyncio.sleep(PAUSE_S)
    reader.cancel()
    await asyncio.gather(reader, return_exceptions=True)
    await link.close()
    await mock.stop()
    return {"mode": mode, "minutes": minutes, "loss_pct_each_way": loss_pct, "commands": k,
            "outcomes": dict(sorted(outcomes.items())), "longest_call_s": longest,
            "states": dict(stream), "child_restarts": getattr(link, "restarts", None),
            "last_crash": getattr(link, "last_crash", None), "service_process_alive": True}


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=20.0)
    parser.add_argument("--loss-pct", type=float, default=50.0)
    parser.add_argument("--mode", choices=("isolated", "inprocess"), default="isolated")
    args = parser.parse_args(argv)
    result = asyncio.run(soak(args.minutes, args.loss_pct, args.mode))
    print(result)
    write_result(f"soak_uav_link_{args.mode}", result)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
