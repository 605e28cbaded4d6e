"""Soak: the real service with both mock vehicles behind heavy packet loss, commands flowing, for 20 minutes.

Issue #17's soak: ``groundstation serve`` runs as a real process (its own pid, its UAV link in a supervised
child process, the service's default); the mock PX4 UAV and the mock ArduPilot ASV run in this process.
A small slick is planned (``--swath-m``) and each vehicle gets its mission once; then both links go behind
``--loss-pct`` (default 50 %) packet loss each way (the mocks' own
:class:`~groundstation.sim.transport.LinkFaults`) and one operator loop per vehicle sends, over the REST
API, start, pause, resume, abort, upload (``replace: true``), again and again, for ``--minutes`` (default 20).

Judged:

* **no death** - the service's pid never changes and it never exits; ``/api/health`` is asked every second
  and must answer (slow answers counted);
* **every command answered** - an HTTP answer within :data:`COMMAND_BOUND_S` (2xx, a refusal 4xx/5xx with
  its error code, or the clean timeout 504 ``vehicle_timeout``), counted by outcome; a hang is counted;
* **truthful** - after each answer the service's vehicle (armed, mode) must agree with the mock's own
  within :data:`SETTLE_S` (telemetry crosses the lossy link too), and an answer that says a command took
  effect (2xx) must be true of the mock (start/resume: armed in a mission mode; pause: holding; abort:
  returning, landing, holding or disarmed; upload: the mock holds as many items as the stored mission);
  a 504 while the mock already shows the command in effect is counted as ``timeout_but_in_effect``;
* the UAV link's child-process restarts are counted from the service's log.

Not part of ``python -m bench`` (it runs 20 min): ``python bench/soak_links.py --minutes 0.5`` for a smoke
run. Writes bench/results/soak_links.json (with the machine's cores and load average).
"""

from __future__ import annotations

import argparse
import asyncio
import collections
import json
import os
import re
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import httpx

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.common import ROOT, write_result  # noqa: E402
from groundstation.geo import LEIXOES_LAT, LEIXOES_LON, LocalFrame  # noqa: E402
from groundstation.model import GeoPoint  # noqa: E402
from groundstation.sim.asv import MockASV  # noqa: E402
from groundstation.sim.px4 import MockPX4, Px4Config  # noqa: E402
from groundstation.sim.world import SimClock, World  # noqa: E402

TOKEN = "soak-token-0123456789abcdef"
#: An HTTP answer later than this is a hang, not a clean timeout (the service's own bounds are 10-60 s).
COMMAND_BOUND_S = 180.0
#: How long the service's telemetry may lag the mock's state (it crosses the same lossy link).
SETTLE_S = 15.0
#: Between two commands of one vehicle (an operator's pace, sped up).
PAUSE_S = 1.0
SPEED = 4.0
LOOP = ("start", "pause", "resume", "abort", "upload")
#: A small slick (about 80 m x 65 m) south-west of Leixoes: one short sortie each, quick to upload under loss.
SLICK = {"type": "Feature", "properties": {}, "geometry": {"type": "Polygon", "coordinates": [[
    [-8.7160, 41.1780], [-8.7150, 41.1780], [-8.7150, 41.1786], [-8.7160, 41.1786], [-8.7160, 41.1780]]]}}

# The mode classes the service's names (MAVSDK / the ASV link) and the mocks' own modes fall in.
_SERVICE_CLASS = {"MISSION": "mission", "AUTO": "mission", "HOLD": "hold", "LOITER": "hold",
                  "RETURN_TO_LAUNCH": "rtl", "RTL": "rtl", "SMART_RTL": "rtl", "LAND": "land", "TAKEOFF": "takeoff"}
_PX4_CLASS = {"AUTO_MISSION": "mission", "AUTO_LOITER": "hold", "AUTO_RTL": "rtl", "AUTO_LAND": "land",
              "AUTO_TAKEOFF": "takeoff"}
#: What a 2xx answer claims of the vehicle (mode classes; None: any mode, disarmed allowed).
_CLAIMS = {"start": {"mission"}, "resume": {"mission"}, "pause": {"hold"}, "abort": {"rtl", "land", "hold"}}


def free_port(kind: int) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def service_view(vehicle: dict[str, Any]) -> tuple[bool, str]:
    return bool(vehicle.get("armed")), _SERVICE_CLASS.get(str(vehicle.get("mode")), "other")


def mock_view(mock: Any) -> tuple[bool, str]:
    if isinstance(mock, MockPX4):
        return bool(mock.armed), _PX4_CLASS.get(mock.mode.name, "other")
    mode = str(mock.mode)
    return bool(mock.armed), _SERVICE_CLASS.get(mode, "other")


def mock_items(mock: Any) -> int:
    return len(mock.mission.mission) if isinstance(mock, MockPX4) else len(mock.mission)


def claim_true(command: str, mock: Any, stored_count: int | None) -> bool:
    armed, cls = mock_view(mock)
    if command == "upload":
        return stored_count is not None and mock_items(mock) in (stored_count, stored_count - 1)
    if command == "abort":
        return cls in _CLAIMS["abort"] or not armed
    if command == "pause":
        return cls in _CLAIMS["pause"]
    if command in ("start", "resume"):
        # a short mission may already be over (PX4 returns and lands, the boat holds at the end)
        return (armed and cls in _CLAIMS[command]) or getattr(mock, "mission_complete", False) or cls in ("rtl", "land")
    return True


def status_true(status: str | None, mock: Any) -> bool:
    """Whether the stored mission status is true of the mock (None: no mission from us)."""
    armed, cls = mock_view(mock)
    if status == "running":
        return armed or getattr(mock, "mission_complete", False)
    if status == "paused":
        return cls == "hold"
    if status in ("uploaded", "aborted", "interrupted", "superseded"):
        return not (armed and cls == "mission")
    return True


def percentile(values: list[float], q: float) -> float:
    if not values:
        return 0.0
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(round(q * (len(ordered) - 1))))]


@dataclass
class Tally:
    outcomes: collections.Counter[str] = field(default_factory=collections.Counter)
    by_vehicle: dict[str, collections.Counter[str]] = field(default_factory=lambda: collections.defaultdict(
        collections.Counter))
    durations: dict[str, list[float]] = field(default_factory=lambda: collections.defaultdict(list))
    truth: collections.Counter[str] = field(default_factory=collections.Counter)
    settle_s: list[float] = field(default_factory=list)
    disagreements: list[dict[str, Any]] = field(default_factory=list)
    health: collections.Counter[str] = field(default_factory=collections.Counter)
    health_s: list[float] = field(default_factory=list)
    health_failures: list[str] = field(default_factory=list)
    load: list[tuple[float, float, float]] = field(default_factory=list)
    service_cpu_s: float = 0.0

    def note(self, kind: str, sample: dict[str, Any]) -> None:
        """Keep a sample of what was not true (the counts are in ``truth``)."""
        if len(self.disagreements) < 40:
            self.disagreements.append({"kind": kind, **sample})


class Soak:
    def __init__(self, minutes: float, loss_pct: float, workdir: Path, swath_m: float = 40.0) -> None:
        self.minutes, self.loss_pct, self.workdir, self.swath_m = minutes, loss_pct, workdir, swath_m
        self.tally = Tally()
        self.port = free_port(socket.SOCK_STREAM)
        self.url = f"http://127.0.0.1:{self.port}"
        self.log_path = workdir / "service.log"
        self.proc: subprocess.Popen[bytes] | None = None
        self.pid = 0
        self.mocks: dict[str, Any] = {}
        self.died: list[str] = []
        self.seeded: dict[str, int] = {}

    # ------------------------------------------------------------------ set-up
    async def start_mocks(self) -> list[dict[str, Any]]:
        uav_port, asv_port = free_port(socket.SOCK_DGRAM), free_port(socket.SOCK_DGRAM)
        world = World(frame=LocalFrame(LEIXOES_LAT, LEIXOES_LON), clock=SimClock(SPEED))
        uav = MockPX4(world=world, config=replace(Px4Config(), target=("127.0.0.1", uav_port),
                                                  home=GeoPoint(LEIXOES_LAT - 0.0012, LEIXOES_LON - 0.0010, 0.0)))
        asv = MockASV(target=("127.0.0.1", asv_port), world=world,
                      home=GeoPoint(LEIXOES_LAT - 0.0014, LEIXOES_LON - 0.0004, 0.0))
        await uav.start()
        await asv.start()
        self.mocks = {"uav1": uav, "asv1": asv}
        return [{"vehicle_id": "uav1", "kind": "uav", "url": f"udpin://127.0.0.1:{uav_port}"},
                {"vehicle_id": "asv1", "kind": "asv", "url": f"udpin:127.0.0.1:{asv_port}"}]

    def start_service(self, vehicles: list[dict[str, Any]]) -> None:
        top = {"port": self.port, "data_dir": str(self.workdir / "data"), "token": TOKEN, "auto": False}
        lines = [f"{k} = {json.dumps(v)}" for k, v in top.items()]
        for v in vehicles:
            lines += ["", "[[vehicles]]", *[f"{k} = {json.dumps(x)}" for k, x in v.items()]]
        config = self.workdir / "groundstation.toml"
        config.write_text("\n".join(lines) + "\n")
        with open(self.log_path, "ab") as log:
            self.proc = subprocess.Popen([sys.executable, "-m", "groundstation", "serve", "--config", str(config)],
                                         cwd=ROOT, stdout=log, stderr=log, env={**os.environ, "PYTHONUNBUFFERED": "1"})
        self.pid = self.proc.pid

    async def until_connected(self, client: httpx.AsyncClient, timeout_s: float = 180.0) -> None:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            self.check_alive()
            try:
                links = (await client.get("/api/health")).json()["vehicles"]
                if links and all(v == "connected" for v in links.values()):
                    return
            except httpx.HTTPError:
                pass
            await asyncio.sleep(0.5)
        raise RuntimeError(f"the vehicles did not connect within {timeout_s:.0f} s; see {self.log_path}")

    async def approved_plan(self, client: httpx.AsyncClient) -> int:
        spill = (await client.post("/api/spills", json=SLICK)).raise_for_status().json()
        plan = (await client.post("/api/plans", json={"spill_id": spill["id"], "swath_width_m": self.swath_m})
                ).raise_for_status().json()
        (await client.post(f"/api/plans/{plan['id']}/approve")).raise_for_status()
        return int(plan["id"])

    def check_alive(self) -> None:
        assert self.proc is not None
        code = self.proc.poll()
        if code is not None and not self.died:
            self.died.append(f"the service (pid {self.pid}) exited with {code}")
            raise RuntimeError(self.died[-1])

    async def seed(self, client: httpx.AsyncClient, plan_id: int) -> dict[str, int]:
        """Before the loss: each vehicle gets the plan's mission once (set-up, not counted), so the first
        start / pause / resume of the loop reach the vehicle even if no upload gets through the loss."""
        counts = {}
        for vid in self.mocks:
            r = await client.post(f"/api/vehicles/{vid}/commands", json={"command": "upload", "plan_id": plan_id},
                                  timeout=COMMAND_BOUND_S)
            r.raise_for_status()
            counts[vid] = await self._stored_count(client, vid) or 0
        return counts

    # ------------------------------------------------------------------ watchers
    async def watch_health(self, stop: asyncio.Event) -> None:
        """``/api/health`` every second on a new connection each time (no keep-alive: a connection the server
        closed as idle just as the pool reused it is the client's race, not the service failing)."""
        async with httpx.AsyncClient(base_url=self.url, timeout=10.0,
                                     limits=httpx.Limits(max_keepalive_connections=0)) as client:
            await self._health_loop(client, stop)

    async def _health_loop(self, client: httpx.AsyncClient, stop: asyncio.Event) -> None:
        while not stop.is_set():
            t0 = time.monotonic()
            try:
                r = await client.get("/api/health", timeout=10.0)
                took = time.monotonic() - t0
                self.tally.health_s.append(took)
                self.tally.health["ok" if r.status_code == 200 else f"status {r.status_code}"] += 1
                if took > 2.0:
                    self.tally.health["slow (> 2 s)"] += 1
            except httpx.HTTPError as exc:
                self.tally.health["failed"] += 1
                if len(self.tally.health_failures) < 20:
                    self.tally.health_failures.append(f"{time.strftime('%H:%M:%S')} {type(exc).__name__}: {exc}")
            if self.proc is not None and self.proc.poll() is not None and not self.died:
                self.died.append(f"the service (pid {self.pid}) exited with {self.proc.returncode}")
                stop.set()
            await asyncio.sleep(max(0.0, 1.0 - (time.monotonic() - t0)))

    async def watch_load(self, stop: asyncio.Event) -> None:
        while not stop.is_set():
            self.tally.load.append(os.getloadavg())
            self.tally.service_cpu_s = _cpu_s(self.pid)
            try:
                await asyncio.wait_for(stop.wait(), 15.0)
            except TimeoutError:
                pass

    # ------------------------------------------------------------------ the operator loops
    async def operate(self, client: httpx.AsyncClient, vid: str, plan_id: int, deadline: float) -> None:
        k = 0
        while time.monotonic() < deadline and not self.died:
            command = LOOP[k % len(LOOP)]
            k += 1
            body: dict[str, Any] = {"command": command}
            if command == "upload":
                body.update(plan_id=plan_id, replace=True)
            t0 = time.monotonic()
            try:
                r = await client.post(f"/api/vehicles/{vid}/commands", json=body, timeout=COMMAND_BOUND_S)
                outcome = f"{r.status_code} {_code(r)}"
            except httpx.TimeoutException:
                outcome, r = f"HUNG (> {COMMAND_BOUND_S:.0f} s)", None
            except httpx.HTTPError as exc:
                outcome, r = f"no answer ({type(exc).__name__})", None
            took = time.monotonic() - t0
            self.tally.outcomes[f"{command} {outcome}"] += 1
            self.tally.by_vehicle[vid][f"{command} {outcome}"] += 1
            self.tally.durations[command].append(took)
            if r is not None:
                await self.judge(client, vid, command, r)
            await asyncio.sleep(PAUSE_S)

    async def judge(self, client: httpx.AsyncClient, vid: str, command: str, r: httpx.Response) -> None:
        mock = self.mocks[vid]
        stored = await self._stored_count(client, vid) if command == "upload" else None
        if r.status_code == 504 and claim_true(command, mock, stored) and command != "upload":
            self.tally.truth["504 while the mock shows it in effect"] += 1
            self.tally.note("timeout_but_in_effect", {"vehicle": vid, "command": command, "answer": _text(r),
                                                      "mock": mock_view(mock)})
        t0 = time.monotonic()
        claim_ok = r.status_code >= 300
        agreed = status_ok = False
        status: str | None = None
        last: dict[str, Any] = {}
        while time.monotonic() - t0 < SETTLE_S:
            try:
                vehicle = (await client.get(f"/api/vehicles/{vid}", timeout=10.0)).json()
            except (httpx.HTTPError, ValueError):
                await asyncio.sleep(0.5)
                continue
            if not claim_ok:
                stored = await self._stored_count(client, vid) if command == "upload" else stored
                claim_ok = claim_true(command, mock, stored)
            if not status_ok:
                status = await self._stored_status(client, vehicle)
                status_ok = status_true(status, mock)
            mine, theirs = service_view(vehicle), mock_view(mock)
            last = {"service": mine, "mock": theirs, "service_mode": vehicle.get("mode"), "stored_status": status,
                    "mock_mode": str(getattr(mock.mode, "name", mock.mode))}
            if mine == theirs:
                agreed = True
            if agreed and claim_ok and status_ok:
                break
            await asyncio.sleep(0.25)
        self.tally.truth["stored status true" if status_ok else "stored status false"] += 1
        if not status_ok:
            self.tally.note("stored_status_false", {"vehicle": vid, "command": command, "status": r.status_code,
                                                    **last})
        self.tally.truth["state agreed" if agreed else "state disagreed"] += 1
        if agreed:
            self.tally.settle_s.append(time.monotonic() - t0)
        else:
            self.tally.note("state_disagreed", {"vehicle": vid, "command": command, "status": r.status_code, **last})
        if r.status_code < 300:
            self.tally.truth["2xx claim true" if claim_ok else "2xx claim false"] += 1
            if not claim_ok:
                self.tally.note("claim_false", {"vehicle": vid, "command": command, "answer": _text(r), **last})

    async def _stored_status(self, client: httpx.AsyncClient, vehicle: dict[str, Any]) -> str | None:
        if vehicle.get("mission_id") is None:
            return None
        try:
            return str((await client.get(f"/api/missions/{vehicle['mission_id']}", timeout=10.0)).json()["status"])
        except (httpx.HTTPError, ValueError, KeyError):
            return "unknown"

    async def _stored_count(self, client: httpx.AsyncClient, vid: str) -> int | None:
        try:
            vehicle = (await client.get(f"/api/vehicles/{vid}", timeout=10.0)).json()
            if vehicle.get("mission_id") is None:
                return None
            row = (await client.get(f"/api/missions/{vehicle['mission_id']}", timeout=10.0)).json()
            return int(row["count"])
        except (httpx.HTTPError, ValueError, KeyError):
            return None

    # ------------------------------------------------------------------ the run
    async def run(self) -> dict[str, Any]:
        vehicles = await self.start_mocks()
        self.start_service(vehicles)
        headers = {"Authorization": f"Bearer {TOKEN}"}
        stop = asyncio.Event()
        started = time.monotonic()
        try:
            async with httpx.AsyncClient(base_url=self.url, headers=headers, timeout=30.0) as client:
                await self.until_connected(client)
                plan_id = await self.approved_plan(client)
                self.seeded = await self.seed(client, plan_id)
                for mock in self.mocks.values():
                    mock.endpoint.faults.loss_in_pct = mock.endpoint.faults.loss_out_pct = self.loss_pct
                watchers = [asyncio.create_task(self.watch_health(stop)),
                            asyncio.create_task(self.watch_load(stop))]
                t0 = time.monotonic()
                deadline = t0 + self.minutes * 60.0
                await asyncio.gather(*(self.operate(client, vid, plan_id, deadline) for vid in self.mocks))
                soaked_s = time.monotonic() - t0
                stop.set()
                await asyncio.gather(*watchers)
                final = (await client.get("/api/vehicles")).json()
        finally:
            stop.set()
            alive = self.proc is not None and self.proc.poll() is None
            if self.proc is not None and alive:
                self.proc.terminate()
                try:
                    self.proc.wait(20)
                except subprocess.TimeoutExpired:
                    self.proc.kill()
            for mock in self.mocks.values():
                await mock.stop()
        return self.result(soaked_s, time.monotonic() - started, alive, final)

    def result(self, soaked_s: float, wall_s: float, alive: bool, final: list[dict[str, Any]]) -> dict[str, Any]:
        t = self.tally
        log_text = self.log_path.read_text(errors="replace") if self.log_path.exists() else ""
        starts = re.findall(r"link process (\d+) started", log_text)
        crashes = re.findall(r": (the link process \d+ [^;]+); restarting it", log_text)
        silent = re.findall(r"link process \d+ silent for", log_text)
        load = t.load or [os.getloadavg()]
        commands = sum(t.outcomes.values())
        answered = sum(n for k, n in t.outcomes.items() if k.split(" ", 2)[1].isdigit())
        return {
            "minutes_asked": self.minutes, "soaked_s": round(soaked_s, 1), "wall_s": round(wall_s, 1),
            "loss_pct_each_way": self.loss_pct, "links": {"uav1": "mock PX4 via MAVSDK, isolated child process",
                                                          "asv1": "mock ArduPilot Rover via pymavlink, in the service"},
            "sim_speed": SPEED, "command_bound_s": COMMAND_BOUND_S, "settle_s": SETTLE_S,
            "plan": {"slick": "80 m x 65 m box", "swath_width_m": self.swath_m,
                     "mission_items_uploaded_before_the_loss": self.seeded},
            "service": {"pid": self.pid, "alive_at_end": alive, "deaths": self.died,
                        "cpu_s_main_process": round(t.service_cpu_s, 1)},
            "health": {**dict(t.health), "longest_s": round(max(t.health_s, default=0.0), 2),
                       "p95_s": round(percentile(t.health_s, 0.95), 3), "failures": t.health_failures},
            "commands": commands, "answered": answered, "not_answered": commands - answered,
            "outcomes": dict(sorted(t.outcomes.items())),
            "by_vehicle": {v: dict(sorted(c.items())) for v, c in t.by_vehicle.items()},
            "duration_s": {c: {"n": len(d), "median": round(statistics.median(d), 2),
                               "p95": round(percentile(d, 0.95), 2), "max": round(max(d), 2)}
                           for c, d in t.durations.items() if d},
            "truth": dict(t.truth), "state_settle_s": {"median": round(statistics.median(t.settle_s), 2)
                                                       if t.settle_s else None,
                                                       "max": round(max(t.settle_s, default=0.0), 2)},
            "truth_samples": t.disagreements,
            "uav_link_child": {"started": len(starts), "restarts": max(len(starts) - 1, 0),
                               "crashes": collections.Counter(re.sub(r"process \d+", "process N", c)
                                                              for c in crashes),
                               "killed_silent": len(silent)},
            "mock_links": {vid: {"lost_in": m.endpoint.counters.lost_in, "lost_out": m.endpoint.counters.lost_out,
                                 "received": m.endpoint.counters.received, "sent": m.endpoint.counters.sent}
                           for vid, m in self.mocks.items()},
            "load_average_1m": {"min": round(min(x[0] for x in load), 2), "max": round(max(x[0] for x in load), 2),
                                "mean": round(statistics.mean(x[0] for x in load), 2)},
            "final_vehicles": [{k: v.get(k) for k in ("vehicle_id", "link", "mode", "armed", "mission_id")}
                               for v in final],
        }


def _code(r: httpx.Response) -> str:
    if r.status_code < 300:
        return "ok"
    try:
        return str(r.json().get("error"))
    except (ValueError, AttributeError):
        return "?"


def _text(r: httpx.Response) -> str:
    return r.text[:300]


def _cpu_s(pid: int) -> float:
    """User + system CPU seconds of the process and its waited-for children (the UAV link's)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        return sum(int(x) for x in fields[11:15]) / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return 0.0


def summary(result: dict[str, Any]) -> str:
    s = result["service"]
    lines = [f"soak: {result['soaked_s'] / 60:.1f} min at {result['loss_pct_each_way']:g} % loss each way, both links",
             f"service pid {s['pid']}: {'alive' if s['alive_at_end'] and not s['deaths'] else 'DIED'} "
             f"{s['deaths'] or ''}; health {result['health']}",
             f"commands {result['commands']}: answered {result['answered']}, not answered {result['not_answered']}",
             *(f"  {k}: {n}" for k, n in result["outcomes"].items()),
             f"truth: {result['truth']}",
             f"UAV link child: {result['uav_link_child']}",
             f"load average (1 min): {result['load_average_1m']} on {os.cpu_count()} cores"]
    return "\n".join(lines)


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=20.0)
    parser.add_argument("--loss-pct", type=float, default=50.0)
    parser.add_argument("--swath-m", type=float, default=40.0,
                        help="the plan's swath (40 m: a 9-item UAV mission, 12 m: 25 items)")
    parser.add_argument("--name", default="soak_links", help="result file name (bench/results/NAME.json)")
    parser.add_argument("--commit", default="", help="the commit the service runs (recorded in the result)")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="gs-soak-") as tmp:
        soak = Soak(args.minutes, args.loss_pct, Path(tmp), args.swath_m)
        try:
            result = asyncio.run(soak.run())
        finally:
            tail = soak.log_path.read_text(errors="replace").splitlines()[-15:] if soak.log_path.exists() else []
            print("\n".join(["service log (last lines):", *tail]), file=sys.stderr)
    result["service_log_tail"] = tail
    result["commit"] = args.commit
    print(summary(result))
    write_result(args.name, result)
    return 0 if not result["service"]["deaths"] and result["not_answered"] == 0 else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
