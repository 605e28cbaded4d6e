"""Planning in a child process of its own: a plan that is cancelled (its client left, the operation stopped)
is really stopped - its process killed, its CPU and memory given back - not left running in a thread.

One process per plan, forked from a ``forkserver`` that has imported the planner once (so a plan starts in
milliseconds, without the service's threads, sockets or event loop), at most :data:`MAX_RUNNING` at once (the
machine's cores; a plan waiting for a slot waits, cancellable). The child gets a :class:`PlanJob` of plain
values (no links, no locks) and sends back the plan, its missions and exports, or the error it raised. It
also watches the service: when the service's end of its ``alive`` pipe closes (the service stopped or died,
``kill -9`` included) it exits at once.

    planner = PlanProcesses()
    plan, missions, geojson, kml = await planner.run(job)     # cancel the task: the process is killed
"""

from __future__ import annotations

import asyncio
import contextlib
import multiprocessing
import os
import threading
from dataclasses import dataclass
from multiprocessing.connection import Connection
from typing import Any

from groundstation.errors import GroundStationError, PlanningError
from groundstation.geo import LocalFrame
from groundstation.io.geojson import plan_to_geojson
from groundstation.io.kml import plan_to_kml
from groundstation.model import GeoPoint, Mission, Plan, Spill, VehicleProfile
from groundstation.planning.missions import asv_mission, uav_mission
from groundstation.planning.team import plan_operation

#: Plans computed at the same time (the other plans wait for a slot).
MAX_RUNNING = 2
#: Seconds a killed planner process is given to be reaped.
REAP_S = 5.0

PlanResult = tuple[Plan, list[Mission], dict[str, Any], str]


@dataclass(frozen=True)
class PlanJob:
    """Everything one plan needs, as plain values (pickled to the child)."""

    spill: Spill
    coverage: Any                                   # CoverageParams
    border: Any                                     # BorderParams
    uavs: tuple[VehicleProfile, ...]
    asvs: tuple[VehicleProfile, ...]
    #: vehicle id -> where it starts (WGS84)
    homes: dict[str, GeoPoint]
    #: ASV vehicle id -> (sprinkler aim servo channel, pump servo channel)
    asv_servos: dict[str, tuple[int | None, int | None]]


def plan_and_missions(job: PlanJob) -> PlanResult:
    """The planner, the mission writer and the GeoJSON / KML exports (all pure): what the child runs."""
    frame = job.spill.frame
    plan = plan_operation(job.spill, list(job.uavs), list(job.asvs), job.coverage, job.border,
                          [_enu(frame, job.homes[p.vehicle_id]) for p in job.uavs],
                          [_enu(frame, job.homes[p.vehicle_id]) for p in job.asvs])
    # one mission per sortie: PX4 ends a mission at its RTL, so each sortie is uploaded on its own
    missions = [uav_mission(c, frame, job.homes[c.vehicle_id], sortie=i)
                for c in plan.uav for i in range(len(c.sorties))]
    for b in plan.asv:
        if b.waypoints:
            aim, pump = job.asv_servos[b.vehicle_id]
            missions.append(asv_mission(b, frame, job.homes[b.vehicle_id], sprinkler_servo=aim, pump_servo=pump))
    geojson = plan_to_geojson(plan)
    for feature in geojson["features"]:
        feature["properties"].setdefault("layer", feature["properties"].get("kind"))
    return plan, missions, geojson, plan_to_kml(plan)


def _enu(frame: LocalFrame, point: GeoPoint) -> tuple[float, float]:
    e, n = frame.to_enu(point.lon_deg, point.lat_deg)
    return float(e), float(n)


# ---------------------------------------------------------------------------------------------- the child

def _child(job: PlanJob, result: Connection, alive: Connection) -> None:
    threading.Thread(target=_exit_with_the_service, args=(alive,), daemon=True).start()
    try:
        answer: tuple[Any, ...] = ("ok", plan_and_missions(job))
    except GroundStationError as exc:
        answer = ("error", type(exc).__name__, str(exc))
    except Exception as exc:  # a planner bug: said as such, never a silent death
        answer = ("error", "PlanningError", f"the planner failed: {type(exc).__name__}: {exc}")
    result.send(answer)
    result.close()


def _exit_with_the_service(alive: Connection) -> None:
    with contextlib.suppress(EOFError, OSError):
        alive.recv()                 # nothing is ever sent: returns (EOF) when the service's end closes
    os._exit(3)


# ---------------------------------------------------------------------------------------------- the service

def _context() -> Any:
    ctx = multiprocessing.get_context("forkserver")
    ctx.set_forkserver_preload([__name__])
    return ctx


class PlanProcesses:
    """Runs :class:`PlanJob` s in child processes (see the module's docstring); ``running``: pid -> job."""

    def __init__(self, max_running: int = MAX_RUNNING) -> None:
        self._slots = asyncio.Semaphore(max_running)
        self._ctx: Any = None
        self.running: dict[int, PlanJob] = {}
        #: planner processes killed before they answered (cancelled plans)
        self.killed = 0

    async def run(self, job: PlanJob) -> PlanResult:
        async with self._slots:
            return await self._run(job)

    async def _run(self, job: PlanJob) -> PlanResult:
        self._ctx = self._ctx or _context()
        result_r, result_w = self._ctx.Pipe(duplex=False)
        alive_r, alive_w = self._ctx.Pipe(duplex=False)
        proc = self._ctx.Process(target=_child, args=(job, result_w, alive_r), name="gs-plan", daemon=True)
        # in a thread: the first start waits for the forkserver to import the planner (a second or two)
        starting = asyncio.ensure_future(asyncio.to_thread(proc.start))
        try:
            await asyncio.shield(starting)
        except asyncio.CancelledError:
            def abandon(_: Any) -> None:             # once it has started: end it, close our ends
                for end in (result_w, alive_r, alive_w, result_r):
                    end.close()
                self.killed += _end(proc)
            starting.add_done_callback(abandon)
            raise
        result_w.close()                             # the child's ends: held by the child alone now
        alive_r.close()
        self.running[proc.pid] = job
        try:
            await _readable(result_r)
            try:
                answer = result_r.recv()
            except EOFError:
                raise PlanningError(f"the planner process died (exit code {proc.exitcode}) before it answered; "
                                    "the plan may be too big for this machine's memory: widen the swath or "
                                    "simplify the outline") from None
        finally:
            self.running.pop(proc.pid, None)
            alive_w.close()
            result_r.close()
            self.killed += _end(proc)                # cancelled (or done): nothing of it keeps running
        return _unpacked(answer)


def _end(proc: Any) -> bool:
    """Kill the planner process if it still runs (True: it did), and reap it in the background (no await:
    this runs while the plan's task is being cancelled, maybe twice)."""
    if proc.pid is None:                             # never started
        return False
    killed = proc.is_alive()
    if killed:
        proc.kill()
    threading.Thread(target=proc.join, args=(REAP_S,), name="gs-plan-reaper", daemon=True).start()
    return killed


async def _readable(conn: Connection) -> None:
    loop = asyncio.get_running_loop()
    ready: asyncio.Future[None] = loop.create_future()

    def readable() -> None:
        if not ready.done():
            ready.set_result(None)
    loop.add_reader(conn.fileno(), readable)
    try:
        await ready
    finally:
        loop.remove_reader(conn.fileno())
        os.set_blocking(conn.fileno(), True)     # uvloop's add_reader made it non-blocking: recv needs it whole


def _unpacked(answer: tuple[Any, ...]) -> PlanResult:
    if answer[0] == "ok":
        return answer[1]  # type: ignore[no-any-return]
    import groundstation.errors as errors

    kind = getattr(errors, answer[1], PlanningError)
    if not (isinstance(kind, type) and issubclass(kind, GroundStationError)):
        kind = PlanningError
    try:
        exc = kind(answer[2])
    except TypeError:                                # an error class with other arguments
        exc = PlanningError(answer[2])
    raise exc
