"""Operator and pipeline commands to one vehicle: upload, start, pause, resume, rtl, abort.

One truth per vehicle: every command holds the vehicle's lock from its state checks through the
vehicle action to the stored state change, so two uploads never interleave (upload + verify +
record are one step) and nothing is refused *after* the vehicle already acted: every check that
can refuse runs before the link is called. An upload over a running / paused mission needs
``replace`` (else 409); the mission it replaces is closed as ``superseded``. When the vehicle does
not answer in time, its own telemetry (mode, armed, mission item) or its mission read back says
whether the command took effect, and the answer is what is true.
"""

from __future__ import annotations

import asyncio
import math
import time
from collections.abc import Callable
from typing import Any, Protocol

from groundstation.errors import GroundStationError, InputError, LinkError, LinkTimeout, StateError
from groundstation.geo import LocalFrame
from groundstation.model import GeoPoint, Mission, MavCmd
from groundstation.planning.drift import Compensation, Drift, compensate_mission
from groundstation.service.codec import mission_from_json, mission_to_json
from groundstation.service.config import ServiceConfig
from groundstation.service.events import EventBus
from groundstation.service.handle import VehicleHandle, same_route
from groundstation.service.progress import MISSION_MODES, MissionRun, on_the_ground, unfit_to_go
from groundstation.service.safety import check_mission
from groundstation.service.states import MissionStatus, PlanStatus, mission_move, plan_move
from groundstation.service.store import Store


class FleetOps(Protocol):
    """What the commands need of :class:`~groundstation.service.fleet.Fleet` (which owns them): the seam keeps
    the arrow one way, fleet -> commands."""

    store: Store
    config: ServiceConfig
    bus: EventBus
    clock: Callable[[], float]

    def get(self, vehicle_id: str) -> VehicleHandle: ...

    def event(self, kind: str, message: str, vehicle_id: str | None = None, who: str | None = None,
              data: dict[str, Any] | None = None) -> dict[str, Any]: ...

    def mission_status(self, mission_id: int | None, status: MissionStatus, why: str = "") -> None: ...

    def moved_with_drift(self, handle: VehicleHandle, mission: Mission,
                         report: dict[str, Any]) -> tuple[Mission, Compensation | None]: ...

    def warn_paused_drift(self, handle: VehicleHandle) -> None: ...

    def check_not_stale(self, handle: VehicleHandle) -> None: ...

COMMANDS = ("upload", "start", "pause", "resume", "rtl", "abort")
#: Missions a vehicle is busy with: an upload over one of these needs ``replace``.
BUSY = (MissionStatus.RUNNING.value, MissionStatus.PAUSED.value)
#: The modes that show a command took effect, by the names the links report (PX4, ArduPilot).
_SHOWS = {"pause": {"HOLD", "LOITER"}, "resume": set(MISSION_MODES), "start": set(MISSION_MODES),
          "rtl": {"RETURN_TO_LAUNCH", "RTL", "SMART_RTL"}, "abort": {"RETURN_TO_LAUNCH", "RTL", "LAND", "HOLD"}}
#: The mode a command asks for: a switch to it is no failsafe.
_COMMANDED = {"pause": "HOLD", "rtl": "RETURN_TO_LAUNCH", "abort": "RETURN_TO_LAUNCH"}
#: How long (s) the telemetry is watched after a command timed out, for whether it took effect.
TRUTH_WAIT_S = 5.0
#: ... and at most this long while no telemetry at all arrives (the verdict needs a state heard after the command).
TRUTH_WAIT_MAX_S = 15.0


def shows_effect(command: str, state: Any, count: int | None = None) -> bool:
    """Whether the vehicle's state shows ``command`` in effect (``count``: start, the mission's item count)."""
    if state.mode not in _SHOWS.get(command, set()):
        return False
    if command in ("abort", "rtl"):
        return True
    return bool(state.armed) and (count is None or state.mission_count in (0, count))


def telemetry_summary(handle: VehicleHandle) -> str:
    s = handle.state
    if s is None:
        return "no telemetry yet"
    return (f"mode {s.mode}, {'armed' if s.armed else 'disarmed'}, mission item {s.mission_current} "
            f"of {s.mission_count}")


class Commander:
    """The commands of :class:`~groundstation.service.fleet.Fleet` (``fleet.command`` / ``fleet.fly``)."""

    def __init__(self, fleet: FleetOps) -> None:
        self.fleet = fleet
        self.store = fleet.store

    async def command(self, vehicle_id: str, command: str, plan_id: int | None, who: str,
                      replace: bool = False) -> str:
        handle = self.fleet.get(vehicle_id)
        if command not in COMMANDS:
            raise InputError(f"unknown command {command!r}; use one of {', '.join(COMMANDS)}")
        self.fleet.event("command", f"{who} sent {command} to {vehicle_id}", vehicle_id=vehicle_id, who=who,
                         data={"command": command, "plan_id": plan_id, "replace": replace})
        async with handle.lock:
            try:
                result = await self._run(handle, command, plan_id, who, replace)
            except (LinkTimeout, asyncio.TimeoutError) as exc:
                result = await self._after_timeout(handle, command, exc)
            except GroundStationError as exc:
                self.fleet.event("alert", f"{vehicle_id}: {command} failed: {exc}", vehicle_id=vehicle_id, who=who)
                raise
        self.fleet.event("command", f"{vehicle_id}: {command} done: {result}", vehicle_id=vehicle_id, who=who)
        return result

    # ------------------------------------------------------------------ the truth after a timeout
    async def _after_timeout(self, handle: VehicleHandle, command: str, exc: BaseException) -> str:
        """The vehicle did not answer in time: did the command take effect? Its telemetry (or, for an upload,
        the mission read back) says; answer with that, or raise LinkTimeout saying what it shows."""
        pending = handle.pending
        handle.pending = None
        took = await self._took_effect(handle, command, pending)
        shows = telemetry_summary(handle)
        if took is not None:
            self.fleet.event("alert", f"{handle.vehicle_id}: {command} got no answer in time, but the vehicle shows "
                                      f"it took effect ({shows})", vehicle_id=handle.vehicle_id)
            return took
        handle.run = handle.run if command != "start" else None
        heard_at = handle.mode_heard_at()
        if heard_at and time.monotonic() - heard_at > TRUTH_WAIT_S:
            verdict = "no telemetry came since, so whether it took effect is unknown; the last state heard was"
        else:
            verdict = "its telemetry since shows it did not take effect:"
        message = (f"{handle.vehicle_id} did not answer {command} in time ({exc or 'timeout'}); {verdict} {shows}. "
                   "Check the link, then retry (the mission's stored status follows what the vehicle shows)")
        self.fleet.event("alert", message, vehicle_id=handle.vehicle_id)
        raise LinkTimeout(message, result="TIMEOUT") from exc

    async def _took_effect(self, handle: VehicleHandle, command: str, pending: Any) -> str | None:
        if command == "upload":
            return await self._upload_took_effect(handle, pending)
        count = self.store.missions.get(pending)["count"] if command == "start" and pending is not None else None
        asked = time.monotonic()
        deadline = asked + TRUTH_WAIT_S
        while True:
            s = handle.state
            if s is not None and shows_effect(command, s, count):
                break
            # "did not take effect" only from a mode and arming heard since the command (a HEARTBEAT where the link
            # says: at 50 % loss positions kept coming while no heartbeat did for 5 s); none: wait longer for one
            heard = handle.mode_heard_at() >= asked
            if time.monotonic() >= (deadline if heard else asked + TRUTH_WAIT_MAX_S):
                return None
            await asyncio.sleep(0.2)
        if command == "start" and pending is not None:
            self._set_status(pending, MissionStatus.RUNNING)
            return f"mission {pending} started (confirmed from its telemetry: {telemetry_summary(handle)})"
        self._after(handle, command)
        return f"{command} in effect (confirmed from its telemetry: {telemetry_summary(handle)})"

    async def _upload_took_effect(self, handle: VehicleHandle, pending: Any) -> str | None:
        if pending is None:
            return None
        row, mission, who, note, busy = pending
        try:
            held = await asyncio.wait_for(handle.link.download_mission(), self.fleet.config.link_timeout_s)
        except (LinkError, asyncio.TimeoutError, OSError):
            self.store.missions.record_upload(row["id"], handle.vehicle_id, who, False, "no answer; not read back")
            return None
        if not (len(held) == len(mission) and same_route(mission, held)):
            self.store.missions.record_upload(row["id"], handle.vehicle_id, who, False,
                                              f"no answer; the vehicle holds {len(held)} other items")
            return None
        return self._uploaded(handle, row, mission, who, note + "; confirmed by reading it back after a timeout",
                              busy)

    # ------------------------------------------------------------------ commands
    async def _run(self, handle: VehicleHandle, command: str, plan_id: int | None, who: str, replace: bool) -> str:
        if command == "upload":
            return await self._upload(handle, plan_id, who, replace)
        if command == "start":
            return await self._start(handle)
        if command in ("pause", "resume"):
            self._check_can_hold(handle, command)
        link = handle.link
        if command == "pause":
            await link.pause()
        elif command == "resume":
            handle.resumed_at = self.fleet.clock()     # the pause ends when the vehicle is told to go on
            await link.resume()
        elif command == "rtl":
            await link.return_to_launch()
        else:
            await link.abort()
        return self._after(handle, command)

    def _after(self, handle: VehicleHandle, command: str) -> str:
        """The stored state once ``command`` took effect on the vehicle."""
        if handle.run is not None:
            handle.run.commanded_mode = _COMMANDED.get(command)
        if command == "pause":
            self._set_status(handle.mission_id, MissionStatus.PAUSED)
            handle.paused_at = self.fleet.clock()
            return "paused"
        if command == "resume":
            self._set_status(handle.mission_id, MissionStatus.RUNNING)
            self.fleet.warn_paused_drift(handle)
            return "resumed"
        if command == "rtl":
            self._set_status(handle.mission_id, MissionStatus.INTERRUPTED, only_if_allowed=True)
            return "returning to launch"
        self._set_status(handle.mission_id, MissionStatus.ABORTED, only_if_allowed=True)
        handle.run = None
        return "aborted"

    def _check_can_hold(self, handle: VehicleHandle, command: str) -> None:
        """pause / resume steer a mission in flight: refused (with why) for a UAV on the ground, or for a
        mission that cannot take the command in its state (checked before the vehicle is asked)."""
        just_started = handle.run is not None and not handle.run.armed_seen   # its telemetry lags the arming
        row = self.store.missions.get(handle.mission_id) if handle.mission_id is not None else None
        what = f"mission {row['id']} is {row['status']}" if row else "it has no mission from us"
        if on_the_ground(handle.state) and not just_started:
            if handle.config.kind == "uav":
                raise StateError(f"{handle.vehicle_id} is disarmed on the ground ({what}); {command} cannot fly it. "
                                 "Upload the mission again and start it, or abort it")
            if command == "resume":
                raise StateError(f"{handle.vehicle_id} is disarmed ({what}); resume would not drive it. Start the "
                                 "mission again (start arms it), or abort it")
        if command == "resume" and handle.run is not None and handle.run.fence_breached:
            raise StateError(f"{handle.vehicle_id}: resume refused ({what}): it breached its geofence and took its "
                             "fence action; the mission would take it out again. Plan inside the fence, or abort")
        unfit = unfit_to_go(handle.state, resuming=True) if command == "resume" else None
        if unfit is not None:
            raise StateError(f"{handle.vehicle_id}: resume refused ({what}): {unfit}")
        if handle.mission_id is not None:
            status = self.store.missions.get(handle.mission_id)["status"]
            mission_move(status, MissionStatus.PAUSED if command == "pause" else MissionStatus.RUNNING)

    async def _start(self, handle: VehicleHandle) -> str:
        if handle.mission_id is None:
            raise InputError(f"{handle.vehicle_id} has no mission from us; upload a plan first")
        mission_id = handle.mission_id
        row = self.store.missions.get(mission_id)
        mission_move(row["status"], MissionStatus.RUNNING)          # refuse before the vehicle acts
        self.fleet.check_not_stale(handle)
        unfit = unfit_to_go(handle.state, resuming=False)
        if unfit is not None:
            raise StateError(f"{handle.vehicle_id}: start refused (mission {mission_id} is {row['status']}): {unfit}")
        handle.run = MissionRun(mission_id, int(row["count"]), handle.config.kind)
        handle.pending = mission_id
        await handle.link.arm()
        await handle.link.start_mission()
        handle.pending = None
        self._set_status(mission_id, MissionStatus.RUNNING)
        return f"mission {mission_id} started"

    async def _upload(self, handle: VehicleHandle, plan_id: int | None, who: str, replace: bool) -> str:
        if plan_id is None:
            raise InputError("upload needs a plan_id: which plan's mission should go to the vehicle?")
        plan = self.store.plans.get(plan_id)
        if plan["status"] not in (PlanStatus.APPROVED.value, PlanStatus.UPLOADED.value):
            raise InputError(f"plan {plan_id} is {plan['status']}; approve it before uploading")
        row = self.store.missions.for_plan_vehicle(plan_id, handle.vehicle_id)
        busy = self._busy_row(handle)
        if busy is not None and not replace:
            raise StateError(f"{handle.vehicle_id} is flying mission {busy['id']} ({busy['status']}); an upload "
                             "would replace it. Send the upload with replace: true (the running mission is closed "
                             "as superseded), or abort it first")
        if row["status"] in BUSY and busy is None:
            busy = row                           # ours, but the vehicle holds another: close it all the same
        if row["status"] not in BUSY:
            mission_move(row["status"], MissionStatus.UPLOADED)
        mission, moved = self.fleet.moved_with_drift(handle, mission_from_json(row["mission"]), plan["report"])
        check_mission(mission, self.fleet.config.safety, handle.profile)
        _one_sortie(handle, mission)
        handle.moved_at = None
        note = f"{len(mission)} items" + (f"; {moved.summary()}" if moved else "")
        handle.pending = (row, mission, who, note, busy)
        try:
            await handle.link.upload_mission(mission)
        except LinkTimeout:
            raise
        except GroundStationError as exc:
            handle.pending = None
            self.store.missions.record_upload(row["id"], handle.vehicle_id, who, False, str(exc))
            raise
        handle.pending = None
        result = self._uploaded(handle, row, mission, who, note, busy)
        if moved is not None:
            self._moved_event(handle, row["id"], moved)
        return result

    def _uploaded(self, handle: VehicleHandle, row: dict[str, Any], mission: Mission, who: str, note: str,
                  busy: dict[str, Any] | None) -> str:
        """The vehicle holds ``mission`` (verified): the mission it replaces is closed, this one is uploaded."""
        self.store.missions.record_upload(row["id"], handle.vehicle_id, who, True, note)
        if busy is not None:
            self.close_superseded(handle, busy, f"replaced by an upload of mission {row['id']} (asked by {who})")
        status = self.store.missions.get(row["id"])["status"]
        flown = mission_to_json(mission) if mission_to_json(mission) != row["mission"] else None
        self.store.missions.update(row["id"], status=mission_move(status, MissionStatus.UPLOADED).value,
                                   current=-1, count=len(mission), flown=flown)
        plan = self.store.plans.get(row["plan_id"])
        if plan["status"] != PlanStatus.UPLOADED.value:
            self.store.plans.set_status(row["plan_id"], plan_move(plan["status"], PlanStatus.UPLOADED).value)
        handle.mission_id, handle.run = row["id"], None
        self.fleet.bus.publish("mission", {"mission_id": row["id"], "status": MissionStatus.UPLOADED.value})
        return f"mission {row['id']} ({len(mission)} items) uploaded and verified"

    def _moved_event(self, handle: VehicleHandle, mission_id: int, moved: Compensation) -> None:
        handle.moved_at, handle.moved_speed_mps = self.fleet.clock(), moved.drift.speed_mps
        self.fleet.event("drift", f"{handle.vehicle_id}: mission {mission_id} {moved.summary()}",
                         vehicle_id=handle.vehicle_id,
                         data={"mission_id": mission_id, "drift": moved.drift.to_dict(), "elapsed_s": moved.elapsed_s,
                               "shift_first_m": moved.shift_m[0], "shift_last_m": moved.shift_m[-1]})

    def _busy_row(self, handle: VehicleHandle) -> dict[str, Any] | None:
        if handle.mission_id is None:
            return None
        row = self.store.missions.get(handle.mission_id)
        return row if row["status"] in BUSY else None

    def close_superseded(self, handle: VehicleHandle, row: dict[str, Any], why: str) -> None:
        self._set_status(row["id"], MissionStatus.SUPERSEDED)
        handle.run = None
        self.fleet.event("mission", f"{handle.vehicle_id}: mission {row['id']} superseded: {why}",
                         vehicle_id=handle.vehicle_id, data={"mission_id": row["id"], "status": "superseded"})

    def _set_status(self, mission_id: int | None, status: MissionStatus, only_if_allowed: bool = False) -> None:
        """(``only_if_allowed``: rtl / abort act on the vehicle whatever its mission's state; a mission that
        cannot take the status, e.g. one already completed, keeps its own.)"""
        if only_if_allowed and mission_id is not None:
            try:
                mission_move(self.store.missions.get(mission_id)["status"], status)
            except StateError:
                return
        self.fleet.mission_status(mission_id, status)

    async def fly(self, vehicle_id: str, mission: Mission, who: str, purpose: str) -> None:
        """Upload a mission that belongs to no plan (e.g. the climb over a reported slick) and start it."""
        handle = self.fleet.get(vehicle_id)
        check_mission(mission, self.fleet.config.safety, handle.profile)
        async with handle.lock:
            self.fleet.event("command", f"{who} sends {vehicle_id} a {purpose} mission ({len(mission)} items)",
                             vehicle_id=vehicle_id, who=who, data={"purpose": purpose})
            busy = self._busy_row(handle)
            if busy is not None:
                self.close_superseded(handle, busy, f"replaced by a {purpose} mission (asked by {who})")
            await handle.link.upload_mission(mission)
            handle.mission_id, handle.run = None, None
            await handle.link.arm()
            await handle.link.start_mission()
        self.fleet.event("command", f"{vehicle_id}: {purpose} mission started", vehicle_id=vehicle_id, who=who)


def _one_sortie(handle: VehicleHandle, mission: Mission) -> None:
    """PX4 ends a mission at its first RTL: a UAV mission with several would fly only the first sortie."""
    rtls = sum(1 for item in mission.items if item.command == MavCmd.NAV_RETURN_TO_LAUNCH)
    if handle.config.kind == "uav" and rtls > 1:
        raise InputError(f"{handle.vehicle_id}: the mission holds {rtls} sorties (RTL items), but PX4 flies only "
                         "up to the first RTL; upload one sortie at a time (plan it again)")


def moved_mission(handle: VehicleHandle, mission: Mission, report: dict[str, Any], now: float
                  ) -> tuple[Mission, Compensation | None]:
    """The plan's mission moved onto the slick as it will be when the vehicle gets there (drift in the
    plan's report; none = as planned). ETAs count from where the vehicle is now."""
    drift = Drift.from_dict(report.get("drift"))
    if drift.is_zero:
        return mission, None
    elapsed = max(now - float(report["drift"]["seen_s"]), 0.0)
    frame = LocalFrame(mission.home.lat_deg, mission.home.lon_deg)
    state = handle.state
    start = None
    if state is not None and all(math.isfinite(v) for v in (state.lat_deg, state.lon_deg)):
        start = GeoPoint(state.lat_deg, state.lon_deg, state.alt_m if math.isfinite(state.alt_m) else 0.0)
    moved = compensate_mission(mission, frame, drift, elapsed, handle.profile,
                               min_spacing_m=handle.profile.min_wp_spacing_m, start=start)
    return moved.mission, moved
