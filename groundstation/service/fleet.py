"""The vehicles: one :class:`VehicleHandle` per configured vehicle, its link supervised by a task.

The supervisor connects, re-syncs with what the vehicle holds (its mission and progress),
streams telemetry into the bus, the store's downsampled track and the mission's progress,
reports a vehicle whose telemetry stops as ``lost`` and re-attaches it when it returns.
Commands that move a vehicle are logged with who and when. Only
:class:`~groundstation.links.base.VehicleLink` is ever called; no protocol code lives here.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import math
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

from groundstation.errors import GroundStationError, InputError, LinkError, LinkTimeout, NotFoundError, StateError
from groundstation.geo import LocalFrame
from groundstation.links.base import VehicleLink
from groundstation.model import ROAZ_II, STORK_I, GeoPoint, Mission, VehicleProfile, VehicleState
from groundstation.planning.drift import Compensation, Drift, compensate_mission
from groundstation.planning.missions import nav_positions
from groundstation.service.codec import flown_mission, mission_from_json, mission_to_json, state_to_json
from groundstation.service.config import ServiceConfig, VehicleConfig
from groundstation.service.events import EventBus
from groundstation.service.safety import check_mission
from groundstation.service.states import LinkStatus, MissionStatus, PlanStatus, mission_move, plan_move
from groundstation.service.store import Store

log = logging.getLogger(__name__)

LinkFactory = Callable[[VehicleConfig], VehicleLink]
COMMANDS = ("upload", "start", "pause", "resume", "rtl", "abort")
#: States kept per vehicle for the camera's pose interpolation (about 10 s of PX4 telemetry).
RECENT_STATES = 500


def default_profile(config: VehicleConfig) -> VehicleProfile:
    base = STORK_I if config.kind == "uav" else ROAZ_II
    home = None
    if config.home_lat_deg is not None and config.home_lon_deg is not None:
        home = GeoPoint(config.home_lat_deg, config.home_lon_deg, 0.0)
    return replace(base, vehicle_id=config.vehicle_id, home=home)


@dataclass(eq=False)
class VehicleHandle:
    config: VehicleConfig
    profile: VehicleProfile
    link: VehicleLink
    status: LinkStatus = LinkStatus.CONNECTING
    state: VehicleState | None = None
    last_seen: float = 0.0
    mission_id: int | None = None
    last_track: float = 0.0
    task: asyncio.Task[None] | None = field(default=None, repr=False)
    #: (time.monotonic(), state) of the last RECENT_STATES states: the camera's poses are interpolated in it.
    recent: deque[tuple[float, VehicleState]] = field(default_factory=lambda: deque(maxlen=RECENT_STATES),
                                                      repr=False)
    #: Fleet clock time of the last upload moved with the slick's drift (None: not moved).
    moved_at: float | None = None
    paused_at: float | None = None
    moved_speed_mps: float = 0.0

    @property
    def vehicle_id(self) -> str:
        return self.config.vehicle_id

    def to_api(self, now: float) -> dict[str, Any]:
        base = state_to_json(self.state) if self.state else {"vehicle_id": self.vehicle_id, "kind": self.config.kind}
        base.update(link=self.status.value, last_seen_s=(now - self.last_seen) if self.last_seen else None,
                    mission_id=self.mission_id)
        return base


def same_route(a: Mission, b: Mission, tol_deg: float = 1e-5) -> bool:
    """Whether two missions visit the same positions (a vehicle's copy may add / drop DO items)."""
    pa, pb = nav_positions(a.items), nav_positions(b.items)
    return len(pa) == len(pb) and all(abs(x[0] - y[0]) < tol_deg and abs(x[1] - y[1]) < tol_deg
                                      for x, y in zip(pa, pb))


class Fleet:
    """``clock`` is the time the slick's drift is measured in (seconds; the wall clock, or a simulator's)."""

    def __init__(self, config: ServiceConfig, store: Store, bus: EventBus, link_factory: LinkFactory,
                 clock: Callable[[], float] = time.time) -> None:
        self.config = config
        self.clock = clock
        self.store = store
        self.bus = bus
        self.handles = {v.vehicle_id: VehicleHandle(v, default_profile(v), link_factory(v)) for v in config.vehicles}

    # -------------------------------------------------------------- queries
    def get(self, vehicle_id: str) -> VehicleHandle:
        try:
            return self.handles[vehicle_id]
        except KeyError:
            raise NotFoundError(f"there is no vehicle {vehicle_id!r}; known vehicles: {sorted(self.handles)}") from None

    def list(self) -> list[dict[str, Any]]:
        now = time.monotonic()
        return [h.to_api(now) for h in self.handles.values()]

    def describe(self, vehicle_id: str) -> dict[str, Any]:
        return self.get(vehicle_id).to_api(time.monotonic())

    def link_summary(self) -> dict[str, str]:
        return {vid: h.status.value for vid, h in self.handles.items()}

    def of_kind(self, kind: str) -> list[VehicleHandle]:
        return [h for h in self.handles.values() if h.config.kind == kind]

    # -------------------------------------------------------------- lifecycle
    def start(self) -> None:
        for handle in self.handles.values():
            handle.task = asyncio.create_task(self._supervise(handle), name=f"link-{handle.vehicle_id}")

    async def stop(self, timeout_s: float = 5.0) -> None:
        """Cancel the supervisors and close the links; a link that does not let go in time is left behind."""
        tasks = [h.task for h in self.handles.values() if h.task is not None]
        for task in tasks:
            task.cancel()
        if tasks:
            _, stuck = await asyncio.wait(tasks, timeout=timeout_s)
            for task in stuck:
                log.warning("%s did not stop within %.0f s", task.get_name(), timeout_s)
        for handle in self.handles.values():
            with contextlib.suppress(Exception):
                await asyncio.wait_for(handle.link.close(), timeout_s)

    def event(self, kind: str, message: str, vehicle_id: str | None = None, who: str | None = None,
              data: dict[str, Any] | None = None) -> dict[str, Any]:
        """Store an event (committed before anyone hears of it), then publish it."""
        row = self.store.events.add(kind, message, vehicle_id=vehicle_id, who=who, data=data)
        self.bus.publish("alert" if kind in ("alert", "lost") else "event", row)
        return row

    async def _supervise(self, handle: VehicleHandle) -> None:
        while True:
            try:
                await handle.link.connect(timeout_s=self.config.link_timeout_s)
            except (LinkError, OSError) as exc:
                self._set_status(handle, LinkStatus.LOST, f"{handle.vehicle_id}: cannot connect ({exc}); retrying")
                await asyncio.sleep(1.0)
                continue
            await self._resync(handle)
            try:
                await self._follow(handle)
            except (LinkError, OSError) as exc:
                log.warning("%s telemetry ended: %s", handle.vehicle_id, exc)
            self._set_status(handle, LinkStatus.LOST, f"{handle.vehicle_id}: telemetry ended; reconnecting")
            await asyncio.sleep(0.5)

    async def _follow(self, handle: VehicleHandle) -> None:
        stream = aiter(handle.link.states())
        while True:
            try:
                state = await asyncio.wait_for(anext(stream), self.config.link_lost_after_s)
            except asyncio.TimeoutError:
                self._set_status(handle, LinkStatus.LOST,
                                 f"{handle.vehicle_id}: no telemetry for {self.config.link_lost_after_s:.0f} s")
                continue
            except StopAsyncIteration:
                return
            self._on_state(handle, state)

    def _set_status(self, handle: VehicleHandle, status: LinkStatus, message: str) -> None:
        if handle.status == status:
            return
        was = handle.status
        handle.status = status
        if status == LinkStatus.LOST:
            self.event("lost", message, vehicle_id=handle.vehicle_id)
        elif was == LinkStatus.LOST:
            self.event("link", f"{handle.vehicle_id}: link re-attached", vehicle_id=handle.vehicle_id)
        else:
            self.event("link", f"{handle.vehicle_id}: connected", vehicle_id=handle.vehicle_id)

    def _on_state(self, handle: VehicleHandle, state: VehicleState) -> None:
        now = time.monotonic()
        if handle.state is not None and handle.state.sprayer_on != state.sprayer_on:
            self.bus.publish("spray", {"vehicle_id": handle.vehicle_id, "on": state.sprayer_on,
                                       "lat_deg": state.lat_deg, "lon_deg": state.lon_deg})
        handle.state = state
        handle.last_seen = now
        handle.recent.append((now, state))
        self._set_status(handle, LinkStatus.CONNECTED if state.link_ok else LinkStatus.LOST,
                         f"{handle.vehicle_id}: the vehicle reports its link as down")
        self.bus.publish("vehicle", handle.to_api(now))
        if now - handle.last_track >= self.config.track_interval_s and math.isfinite(state.lat_deg):
            handle.last_track = now
            self.store.tracks.add(handle.vehicle_id, time.time(), state.lat_deg, state.lon_deg,
                                  state.alt_m if math.isfinite(state.alt_m) else 0.0, state.sprayer_on)
        self._progress(handle, state)

    def _progress(self, handle: VehicleHandle, state: VehicleState) -> None:
        if handle.mission_id is None:
            return
        row = self.store.missions.get(handle.mission_id)
        status = MissionStatus(row["status"])
        current = state.mission_current
        finished = status == MissionStatus.RUNNING and row["count"] > 0 and (
            current >= row["count"] or (current == row["count"] - 1 and not state.armed))
        changes: dict[str, Any] = {}
        if current != row["current"] and current >= 0:
            changes["current"] = current
        if finished:
            changes["status"] = MissionStatus.COMPLETED.value
        if not changes:
            return
        self.store.missions.update(handle.mission_id, **changes)
        progress = min(1.0, max(0, changes.get("current", row["current"])) / max(1, row["count"]))
        if finished:
            progress = 1.0
            self.event("mission", f"{handle.vehicle_id}: mission {handle.mission_id} completed",
                       vehicle_id=handle.vehicle_id, data={"mission_id": handle.mission_id})
        self.bus.publish("progress", {"mission_id": handle.mission_id, "vehicle_id": handle.vehicle_id,
                                      "current": changes.get("current", row["current"]), "count": row["count"],
                                      "progress": progress,
                                      "status": changes.get("status", row["status"])})

    async def _resync(self, handle: VehicleHandle) -> None:
        """After (re)connecting: compare what the vehicle holds with the last mission we gave it."""
        row = self.store.missions.active(handle.vehicle_id)
        try:
            held = await asyncio.wait_for(handle.link.download_mission(), self.config.link_timeout_s)
        except (LinkError, asyncio.TimeoutError, OSError) as exc:
            self.event("resync", f"{handle.vehicle_id}: could not download its mission ({exc})",
                       vehicle_id=handle.vehicle_id)
            return
        if row is None:
            handle.mission_id = None
            self.event("resync", f"{handle.vehicle_id}: holds {len(held)} mission items; none uploaded by us",
                       vehicle_id=handle.vehicle_id, data={"count": len(held)})
            return
        ours = flown_mission(row)
        if same_route(ours, held):
            handle.mission_id = row["id"]
            self.event("resync", f"{handle.vehicle_id}: holds mission {row['id']} as uploaded "
                                 f"({len(held)} items); following its progress",
                       vehicle_id=handle.vehicle_id, data={"mission_id": row["id"], "count": len(held)})
        else:
            handle.mission_id = None
            self.event("alert", f"{handle.vehicle_id}: holds a different mission ({len(held)} items) from "
                                f"mission {row['id']} that we uploaded; upload again before starting",
                       vehicle_id=handle.vehicle_id, data={"mission_id": row["id"], "count": len(held)})

    # -------------------------------------------------------------- commands
    async def command(self, vehicle_id: str, command: str, plan_id: int | None, who: str) -> str:
        handle = self.get(vehicle_id)
        if command not in COMMANDS:
            raise InputError(f"unknown command {command!r}; use one of {', '.join(COMMANDS)}")
        self.event("command", f"{who} sent {command} to {vehicle_id}", vehicle_id=vehicle_id, who=who,
                   data={"command": command, "plan_id": plan_id})
        try:
            result = await self._run(handle, command, plan_id, who)
        except GroundStationError as exc:
            self.event("alert", f"{vehicle_id}: {command} failed: {exc}", vehicle_id=vehicle_id, who=who)
            raise
        except asyncio.TimeoutError as exc:
            self.event("alert", f"{vehicle_id}: {command} timed out", vehicle_id=vehicle_id, who=who)
            raise LinkTimeout(f"{vehicle_id} did not answer {command} in time") from exc
        self.event("command", f"{vehicle_id}: {command} done: {result}", vehicle_id=vehicle_id, who=who)
        return result

    async def _run(self, handle: VehicleHandle, command: str, plan_id: int | None, who: str) -> str:
        if command == "upload":
            return await self._upload(handle, plan_id, who)
        link = handle.link
        if command == "start":
            mission_id = self._require_mission(handle)
            self._check_not_stale(handle)
            await link.arm()
            await link.start_mission()
            self._mission_status(mission_id, MissionStatus.RUNNING)
            return f"mission {mission_id} started"
        if command == "pause":
            await link.pause()
            self._mission_status(handle.mission_id, MissionStatus.PAUSED)
            handle.paused_at = self.clock()
            return "paused"
        if command == "resume":
            await link.resume()
            self._mission_status(handle.mission_id, MissionStatus.RUNNING)
            self._warn_paused_drift(handle)
            return "resumed"
        if command == "rtl":
            await link.return_to_launch()
            return "returning to launch"
        await link.abort()
        self._mission_status(handle.mission_id, MissionStatus.ABORTED)
        return "aborted"

    def _moved_with_drift(self, handle: VehicleHandle, mission: Mission,
                          report: dict[str, Any]) -> tuple[Mission, Compensation | None]:
        """The plan's mission moved onto the slick as it will be when the vehicle gets there (drift in the
        plan's report; none = as planned). ETAs count from where the vehicle is now."""
        drift = Drift.from_dict(report.get("drift"))
        if drift.is_zero:
            return mission, None
        elapsed = max(self.clock() - float(report["drift"]["seen_s"]), 0.0)
        frame = LocalFrame(mission.home.lat_deg, mission.home.lon_deg)
        state = handle.state
        start = None
        if state is not None and all(math.isfinite(v) for v in (state.lat_deg, state.lon_deg)):
            start = GeoPoint(state.lat_deg, state.lon_deg, state.alt_m if math.isfinite(state.alt_m) else 0.0)
        moved = compensate_mission(mission, frame, drift, elapsed, handle.profile,
                                   min_spacing_m=handle.profile.min_wp_spacing_m, start=start)
        return moved.mission, moved

    def _warn_paused_drift(self, handle: VehicleHandle) -> None:
        """A mission moved for the drift that was paused is late by the pause: the slick did not wait."""
        paused, handle.paused_at = handle.paused_at, None
        if handle.moved_at is None or paused is None:
            return
        pause_s = self.clock() - paused
        behind_m = handle.moved_speed_mps * pause_s
        if behind_m >= 1.0:
            self.event("alert", f"{handle.vehicle_id}: resumed after a {pause_s:.0f} s pause; the slick has drifted "
                                f"about {behind_m:.0f} m past the rest of its mission: replan, or upload again",
                       vehicle_id=handle.vehicle_id, data={"pause_s": pause_s, "behind_m": behind_m})

    def _check_not_stale(self, handle: VehicleHandle) -> None:
        """A mission moved for the drift is right only if it starts soon after its upload."""
        if handle.moved_at is None:
            return
        late = self.clock() - handle.moved_at
        if late > self.config.drift.max_start_delay_s:
            raise StateError(f"{handle.vehicle_id}: its mission was moved for the slick's drift {late:.0f} s ago "
                             f"(more than {self.config.drift.max_start_delay_s:.0f} s); the slick has moved on since: "
                             "upload it again, then start")

    async def fly(self, vehicle_id: str, mission: Mission, who: str, purpose: str) -> None:
        """Upload a mission that belongs to no plan (e.g. the climb over a reported slick) and start it."""
        handle = self.get(vehicle_id)
        check_mission(mission, self.config.safety, handle.profile)
        self.event("command", f"{who} sends {vehicle_id} a {purpose} mission ({len(mission)} items)",
                   vehicle_id=vehicle_id, who=who, data={"purpose": purpose})
        await handle.link.upload_mission(mission)
        handle.mission_id = None
        await handle.link.arm()
        await handle.link.start_mission()
        self.event("command", f"{vehicle_id}: {purpose} mission started", vehicle_id=vehicle_id, who=who)

    def _require_mission(self, handle: VehicleHandle) -> int:
        if handle.mission_id is None:
            raise InputError(f"{handle.vehicle_id} has no mission from us; upload a plan first")
        return handle.mission_id

    def _mission_status(self, mission_id: int | None, status: MissionStatus) -> None:
        if mission_id is None:
            return
        row = self.store.missions.get(mission_id)
        if row["status"] == status.value:
            return
        mission_move(row["status"], status)
        self.store.missions.update(mission_id, status=status.value)
        self.bus.publish("mission", {"mission_id": mission_id, "status": status.value})

    async def _upload(self, handle: VehicleHandle, plan_id: int | None, who: str) -> str:
        if plan_id is None:
            raise InputError("upload needs a plan_id: which plan's mission should go to the vehicle?")
        plan = self.store.plans.get(plan_id)
        if plan["status"] not in (PlanStatus.APPROVED.value, PlanStatus.UPLOADED.value):
            raise InputError(f"plan {plan_id} is {plan['status']}; approve it before uploading")
        row = self.store.missions.for_plan_vehicle(plan_id, handle.vehicle_id)
        mission, moved = self._moved_with_drift(handle, mission_from_json(row["mission"]), plan["report"])
        check_mission(mission, self.config.safety, handle.profile)
        handle.moved_at = None
        try:
            await handle.link.upload_mission(mission)
        except GroundStationError as exc:
            self.store.missions.record_upload(row["id"], handle.vehicle_id, who, False, str(exc))
            raise
        self.store.missions.record_upload(row["id"], handle.vehicle_id, who, True,
                                          f"{len(mission)} items" + (f"; {moved.summary()}" if moved else ""))
        self.store.missions.update(row["id"], status=mission_move(row["status"], MissionStatus.UPLOADED).value,
                                   current=-1, flown=mission_to_json(mission) if moved else None)
        if moved is not None:
            handle.moved_at, handle.moved_speed_mps = self.clock(), moved.drift.speed_mps
            self.event("drift", f"{handle.vehicle_id}: mission {row['id']} {moved.summary()}",
                       vehicle_id=handle.vehicle_id,
                       data={"mission_id": row["id"], "drift": moved.drift.to_dict(), "elapsed_s": moved.elapsed_s,
                             "shift_first_m": moved.shift_m[0], "shift_last_m": moved.shift_m[-1]})
        if plan["status"] != PlanStatus.UPLOADED.value:
            self.store.plans.set_status(plan_id, plan_move(plan["status"], PlanStatus.UPLOADED).value)
        handle.mission_id = row["id"]
        return f"mission {row['id']} ({len(mission)} items) uploaded and verified"

