"""The vehicles: one :class:`~groundstation.service.handle.VehicleHandle` per configured vehicle, its link
supervised by a task.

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
from collections.abc import Callable
from typing import Any

from groundstation.errors import LinkError, NotFoundError, StateError
from groundstation.links.base import VehicleLink
from groundstation.model import Mission, VehicleState
from groundstation.planning.drift import Compensation
from groundstation.service.codec import flown_mission
from groundstation.service.commands import COMMANDS, Commander, moved_mission
from groundstation.service.config import ServiceConfig, VehicleConfig
from groundstation.service.events import EventBus
from groundstation.service.handle import VehicleHandle, default_profile, same_route
from groundstation.service.progress import MISSION_MODES, Failsafe, MissionRun
from groundstation.service.states import LinkStatus, MissionStatus, mission_move
from groundstation.service.stopping import cancel_and_wait
from groundstation.service.store import Store

log = logging.getLogger(__name__)

LinkFactory = Callable[[VehicleConfig], VehicleLink]
__all__ = ["COMMANDS", "Fleet", "VehicleHandle", "same_route"]   # the last two live in service/handle.py
#: A vehicle's STATUSTEXT is read this recent (s) with each telemetry state.
TEXT_WITHIN_S = 5.0


class Fleet:
    """``clock`` is the time the slick's drift is measured in (seconds; the wall clock, or a simulator's)."""

    def __init__(self, config: ServiceConfig, store: Store, bus: EventBus, link_factory: LinkFactory,
                 clock: Callable[[], float] = time.time) -> None:
        self.config = config
        self.clock = clock
        self.store = store
        self.bus = bus
        self.handles = {v.vehicle_id: VehicleHandle(v, default_profile(v), link_factory(v)) for v in config.vehicles}
        self.commands = Commander(self)
        self.stopping = False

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
        self.stopping = False
        for handle in self.handles.values():
            handle.task = asyncio.create_task(self._supervise(handle), name=f"link-{handle.vehicle_id}")

    async def stop(self, timeout_s: float = 5.0) -> None:
        """Cancel the supervisors and await them (a swallowed cancel is repeated: service/stopping.py), then
        close the links; a supervisor that does not let go in time is left behind, said once, and writes
        nothing more."""
        self.stopping = True          # a link task that does not let go in time must not write to a closed store
        await cancel_and_wait([h.task for h in self.handles.values() if h.task is not None], timeout_s)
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
        while not self.stopping:
            try:
                await handle.link.connect(timeout_s=self.config.link_timeout_s)
            except (LinkError, OSError) as exc:
                self._set_status(handle, LinkStatus.LOST, f"{handle.vehicle_id}: cannot connect ({exc}); retrying")
                await asyncio.sleep(1.0)
                continue
            if self.stopping:
                return
            await self._resync(handle)
            try:
                await self._follow(handle)
            except (LinkError, OSError) as exc:
                log.warning("%s telemetry ended: %s", handle.vehicle_id, exc)
            self._set_status(handle, LinkStatus.LOST, f"{handle.vehicle_id}: telemetry ended; reconnecting")
            await asyncio.sleep(0.5)

    async def _follow(self, handle: VehicleHandle) -> None:
        stream = aiter(handle.link.states())
        # the first state waits for the link's subscriptions (seconds on a fresh start): not a lost link
        wait_s = max(self.config.link_lost_after_s, self.config.link_timeout_s)
        while not self.stopping:
            try:
                # asyncio.timeout, not wait_for: on 3.11 wait_for swallows a cancel landing as a state arrives,
                # and the supervisor would outlive the fleet (and write to the closed store)
                async with asyncio.timeout(wait_s):
                    state = await anext(stream)
                wait_s = self.config.link_lost_after_s
            except TimeoutError:
                self._set_status(handle, LinkStatus.LOST,
                                 f"{handle.vehicle_id}: no telemetry for {self.config.link_lost_after_s:.0f} s")
                continue
            except StopAsyncIteration:
                return
            self._on_state(handle, state)

    def _set_status(self, handle: VehicleHandle, status: LinkStatus, message: str) -> None:
        if handle.status == status or self.stopping:    # a link going down because we stop is no news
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
        if self.stopping:
            return
        now = time.monotonic()
        if handle.state is not None and handle.state.sprayer_on != state.sprayer_on:
            self.bus.publish("spray", {"vehicle_id": handle.vehicle_id, "on": state.sprayer_on,
                                       "lat_deg": state.lat_deg, "lon_deg": state.lon_deg})
        handle.state = state
        handle.last_seen = now
        self._texts(handle)
        handle.recent.append((now, state))
        self._set_status(handle, LinkStatus.CONNECTED if state.link_ok else LinkStatus.LOST,
                         f"{handle.vehicle_id}: the vehicle reports its link as down")
        self.bus.publish("vehicle", handle.to_api(now))
        if now - handle.last_track >= self.config.track_interval_s and math.isfinite(state.lat_deg):
            handle.last_track = now
            self.store.tracks.add(handle.vehicle_id, time.time(), state.lat_deg, state.lon_deg,
                                  state.alt_m if math.isfinite(state.alt_m) else 0.0, state.sprayer_on)
        self._progress(handle, state)

    def _texts(self, handle: VehicleHandle) -> None:
        """The vehicle's STATUSTEXTs as the link last heard them: a geofence breach while our mission runs is
        an alert (the action the vehicle takes for it is then a mode failsafe)."""
        says = getattr(handle.link, "vehicle_says", None)
        text = says(TEXT_WITHIN_S) if callable(says) else ""
        if not text or text == handle.last_text:
            return
        handle.last_text = text
        run = handle.run
        if run is None or run.mission_id != handle.mission_id or handle.mission_id is None:
            return
        row = self.store.missions.brief(handle.mission_id)
        if row["status"] in (MissionStatus.RUNNING.value, MissionStatus.PAUSED.value):
            for failsafe in run.vehicle_text(text):
                self._failsafe(handle, row, failsafe)

    def _progress(self, handle: VehicleHandle, state: VehicleState) -> None:
        """The mission's progress, end and failsafes, judged only from what was seen since we started it."""
        run = handle.run
        if handle.mission_id is None:
            return
        if run is None or run.mission_id != handle.mission_id:
            self._running_unasked(handle, state)
            return
        row = self.store.missions.brief(handle.mission_id)
        if row["status"] not in (MissionStatus.RUNNING.value, MissionStatus.PAUSED.value):
            return
        if run.recovering:
            self._catch_up(handle, run, row, state)
            return
        finished = run.observe(state) and row["status"] == MissionStatus.RUNNING.value
        failsafes = run.failsafes(state)
        for failsafe in failsafes:
            self._failsafe(handle, row, failsafe)
        if failsafes:
            row = self.store.missions.brief(handle.mission_id)
        changes: dict[str, Any] = {}
        if run.current != row["current"] and run.current >= 0:
            changes["current"] = run.current
        if finished and row["status"] == MissionStatus.RUNNING.value:
            changes["status"] = MissionStatus.COMPLETED.value
        if not changes:
            return
        self.store.missions.update(handle.mission_id, **changes)
        if finished:
            handle.run = None
            self.event("mission", f"{handle.vehicle_id}: mission {handle.mission_id} completed",
                       vehicle_id=handle.vehicle_id, data={"mission_id": handle.mission_id})
        self.bus.publish("progress", {"mission_id": handle.mission_id, "vehicle_id": handle.vehicle_id,
                                      "current": changes.get("current", row["current"]), "count": row["count"],
                                      "progress": 1.0 if finished else run.progress,
                                      "status": changes.get("status", row["status"])})

    def _running_unasked(self, handle: VehicleHandle, state: VehicleState) -> None:
        """The vehicle drives the mission we uploaded, but no start was answered (a start that timed out took
        effect late, or an upload replaced a mission it was driving): the stored status follows the vehicle."""
        if handle.mission_id is None or handle.lock.locked() or not (state.armed and state.mode in MISSION_MODES):
            handle.unasked_since = None
            return
        row = self.store.missions.brief(handle.mission_id)
        run = MissionRun(row["id"], int(row["count"]), handle.config.kind)
        if row["status"] != MissionStatus.UPLOADED.value or not run.about_this_mission(state):
            return
        if handle.unasked_since is None:
            handle.unasked_since = state.time_s
        if state.time_s - handle.unasked_since < run.settle_s:
            return
        handle.unasked_since, handle.run = None, run
        run.observe(state)
        self.mission_status(row["id"], MissionStatus.RUNNING, why="seen driving it")
        self.event("alert", f"{handle.vehicle_id}: mission {row['id']} is running on the vehicle ({state.mode}, "
                            f"armed, item {state.mission_current} of {run.count}) without a start answered: "
                            "recorded as running", vehicle_id=handle.vehicle_id,
                   data={"mission_id": row["id"], "status": "running"})

    def _catch_up(self, handle: VehicleHandle, run: MissionRun, row: dict[str, Any], state: VehicleState) -> None:
        verdict = run.catch_up(state, int(row["current"]))
        if verdict is not None and verdict[0] == "wait":
            return
        if verdict is None:
            self.event("resync", f"{handle.vehicle_id}: mission {row['id']} goes on (item {run.current} of "
                                 f"{run.count}, {'armed' if state.armed else 'disarmed'}); following it",
                       vehicle_id=handle.vehicle_id, data={"mission_id": row["id"], "current": run.current})
            return
        status, why = verdict
        if status == "completed":
            self.store.missions.update(row["id"], current=run.current)
        self.mission_status(row["id"], MissionStatus(status), why=why)
        handle.run = None
        self.event("mission" if status == "completed" else "alert",
                   f"{handle.vehicle_id}: mission {row['id']} {status}: {why}", vehicle_id=handle.vehicle_id,
                   data={"mission_id": row["id"], "status": status, "caught_up": True})

    def _failsafe(self, handle: VehicleHandle, row: dict[str, Any], failsafe: Failsafe) -> None:
        """The vehicle did something by itself: alert (WebSocket and events); an interrupting one closes the
        mission as interrupted, so nothing follows it automatically and resume is checked against it."""
        says = getattr(handle.link, "vehicle_says", None)
        text = says() if callable(says) else ""
        run = handle.run
        why = failsafe.message + ("; its geofence action" if failsafe.kind == "mode" and run is not None
                                  and run.fence_breached else "")
        message = f"{handle.vehicle_id}: failsafe: {why}" + (
            f"; vehicle says: {text!r}" if text and text not in why else "")
        if failsafe.interrupts:
            message += f". Mission {row['id']} interrupted; nothing more is sent automatically"
            self.mission_status(row["id"], MissionStatus.INTERRUPTED, why=failsafe.message)
        self.event("alert", message, vehicle_id=handle.vehicle_id,
                   data={"failsafe": failsafe.kind, "mission_id": row["id"], "interrupted": failsafe.interrupts})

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
            if row["status"] in (MissionStatus.RUNNING.value, MissionStatus.PAUSED.value) and (
                    handle.run is None or handle.run.mission_id != row["id"]):
                handle.run = MissionRun(row["id"], int(row["count"]), handle.config.kind, recovering=True)
            self.event("resync", f"{handle.vehicle_id}: holds mission {row['id']} as uploaded "
                                 f"({len(held)} items); following its progress",
                       vehicle_id=handle.vehicle_id, data={"mission_id": row["id"], "count": len(held)})
        else:
            handle.mission_id, handle.run = None, None
            if row["status"] in (MissionStatus.RUNNING.value, MissionStatus.PAUSED.value):
                self.mission_status(row["id"], MissionStatus.INTERRUPTED, why="the vehicle holds another mission")
            self.event("alert", f"{handle.vehicle_id}: holds a different mission ({len(held)} items) from "
                                f"mission {row['id']} that we uploaded; upload again before starting",
                       vehicle_id=handle.vehicle_id, data={"mission_id": row["id"], "count": len(held)})

    # -------------------------------------------------------------- commands (service/commands.py)
    async def command(self, vehicle_id: str, command: str, plan_id: int | None, who: str,
                      replace: bool = False) -> str:
        return await self.commands.command(vehicle_id, command, plan_id, who, replace)

    async def fly(self, vehicle_id: str, mission: Mission, who: str, purpose: str) -> None:
        await self.commands.fly(vehicle_id, mission, who, purpose)

    def moved_with_drift(self, handle: VehicleHandle, mission: Mission,
                         report: dict[str, Any]) -> tuple[Mission, Compensation | None]:
        return moved_mission(handle, mission, report, self.clock())

    def warn_paused_drift(self, handle: VehicleHandle) -> None:
        """A mission moved for the drift that was paused is late by the pause: the slick did not wait."""
        paused, handle.paused_at = handle.paused_at, None
        resumed, handle.resumed_at = handle.resumed_at, None
        if handle.moved_at is None or paused is None:
            return
        pause_s = (resumed if resumed is not None else self.clock()) - paused
        behind_m = handle.moved_speed_mps * pause_s
        if behind_m >= 1.0:
            self.event("alert", f"{handle.vehicle_id}: resumed after a {pause_s:.0f} s pause; the slick has drifted "
                                f"about {behind_m:.0f} m past the rest of its mission: replan, or upload again",
                       vehicle_id=handle.vehicle_id, data={"pause_s": pause_s, "behind_m": behind_m})

    def stale(self, vehicle_id: str) -> bool:
        """Whether the vehicle's mission, moved for the drift, waited too long to be started as it is."""
        handle = self.get(vehicle_id)
        return handle.moved_at is not None and self.clock() - handle.moved_at > self.config.drift.max_start_delay_s

    def check_not_stale(self, handle: VehicleHandle) -> None:
        """A mission moved for the drift is right only if it starts soon after its upload."""
        if handle.moved_at is None:
            return
        late = self.clock() - handle.moved_at
        if late > self.config.drift.max_start_delay_s:
            raise StateError(f"{handle.vehicle_id}: its mission was moved for the slick's drift {late:.0f} s ago "
                             f"(more than {self.config.drift.max_start_delay_s:.0f} s); the slick has moved on since: "
                             "upload it again, then start")

    def mission_status(self, mission_id: int | None, status: MissionStatus, why: str = "") -> None:
        """Store (checked) and publish a mission's new status."""
        if mission_id is None:
            return
        row = self.store.missions.get(mission_id)
        if row["status"] == status.value:
            return
        mission_move(row["status"], status)
        self.store.missions.update(mission_id, status=status.value)
        self.bus.publish("mission", {"mission_id": mission_id, "status": status.value,
                                     **({"why": why} if why else {})})
