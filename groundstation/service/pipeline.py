"""The operation, as an explicit state machine stepped by one asyncio task.

::

    IDLE --survey(lat, lon)--> SURVEYING   UAV climbs over the reported position
    SURVEYING --whole slick in view--> MAPPING   UAV holds; frames taken at rest are fused
    MAPPING --enough frames--> PLANNING    the fused slick is stored as a spill and planned
    PLANNING --> AWAITING_APPROVAL         the plan is a draft (auto mode approves it at once)
    AWAITING_APPROVAL --approved--> RUNNING       both missions uploaded and started
    RUNNING --every mission completed--> COMPLETED    the mission report is an event
    any --error--> FAILED ;  replan() from RUNNING / COMPLETED --> PLANNING

Every transition is an event (stored, then published) and a ``progress`` message. The
perception and planning run in the executor through :class:`CameraWatcher` and
:class:`~groundstation.service.plans.PlanService`; this module only sequences them.
"""

from __future__ import annotations

import asyncio
import logging
import math
import time
from dataclasses import dataclass, field, replace
from enum import Enum
from typing import Any

from groundstation.errors import GroundStationError, StateError
from groundstation.geo import LocalFrame
from groundstation.model import GeoPoint, Mission, Spill
from groundstation.planning.drift import Drift, estimate_drift
from groundstation.planning.missions import waypoint_item
from groundstation.service.camera_frames import READER_JOIN_S, frames_from_url  # noqa: F401 (re-exported)
from groundstation.service.plans import PlanRequest
from groundstation.service.watcher import CameraWatcher, FrameSource

log = logging.getLogger(__name__)
WHO = "pipeline"


class OperationState(str, Enum):
    IDLE = "idle"
    SURVEYING = "surveying"
    MAPPING = "mapping"
    PLANNING = "planning"
    AWAITING_APPROVAL = "awaiting_approval"
    RUNNING = "running"
    COMPLETED = "completed"
    FAILED = "failed"


_S = OperationState
_MOVES: dict[OperationState, frozenset[OperationState]] = {
    _S.IDLE: frozenset({_S.SURVEYING, _S.PLANNING}),
    _S.SURVEYING: frozenset({_S.MAPPING, _S.FAILED, _S.SURVEYING}),
    _S.MAPPING: frozenset({_S.PLANNING, _S.FAILED}),
    _S.PLANNING: frozenset({_S.AWAITING_APPROVAL, _S.FAILED}),
    _S.AWAITING_APPROVAL: frozenset({_S.RUNNING, _S.FAILED, _S.PLANNING}),
    _S.RUNNING: frozenset({_S.COMPLETED, _S.FAILED, _S.PLANNING}),
    _S.COMPLETED: frozenset({_S.PLANNING, _S.SURVEYING}),
    _S.FAILED: frozenset({_S.SURVEYING, _S.PLANNING, _S.IDLE}),
}


@dataclass(frozen=True)
class OperationSettings:
    auto: bool = False
    uav_id: str = "uav1"
    survey_alt_start_m: float = 20.0
    survey_alt_step_m: float = 10.0
    survey_alt_max_m: float = 120.0
    in_view_frames: int = 3
    survey_timeout_s: float = 180.0
    map_frames: int = 3
    settle_s: float = 2.0
    rest_tolerance_m: float = 0.5
    detection_margin_m: float = 3.0
    plan: PlanRequest = field(default_factory=lambda: PlanRequest(spill_id=0))


def _moved_m(a: tuple[float, float, float], b: tuple[float, float, float]) -> float:
    north = (b[0] - a[0]) * 111_320.0
    east = (b[1] - a[1]) * 111_320.0 * math.cos(math.radians(a[0]))
    return math.sqrt(north * north + east * east + (b[2] - a[2]) ** 2)


def survey_mission(vehicle_id: str, home: GeoPoint, lat_deg: float, lon_deg: float,
                   settings: OperationSettings) -> Mission:
    """Over the reported position, climbing step by step (the thesis: climb until the slick is in view)."""
    alts, alt = [], settings.survey_alt_start_m
    while alt <= settings.survey_alt_max_m + 1e-6:
        alts.append(alt)
        alt += settings.survey_alt_step_m
    items = tuple(waypoint_item(lat_deg, lon_deg, a, acceptance_radius_m=1.0) for a in alts)
    return Mission(vehicle_id=vehicle_id, kind="uav", home=home, items=items)


class Operation:
    """One operation at a time; ``services`` is :class:`~groundstation.service.app.Services`."""

    def __init__(self, services: Any, settings: OperationSettings, watcher: CameraWatcher | None) -> None:
        self.services = services
        self.settings = settings
        self.watcher = watcher
        self.state = OperationState.IDLE
        self.started = time.monotonic()
        self.times: dict[str, float] = {}
        self.spill_id: int | None = None
        self.plan_id: int | None = None
        self.error: str | None = None
        #: Why the operation waits for the operator (a sortie interrupted, a restart ...); None: it does not.
        self.held: str | None = None
        self._waiting_start: int | None = None   # a mission uploaded, not started, when the service stopped
        self.target: tuple[float, float] | None = None
        self._in_view = 0
        self._rest_at: tuple[float, float, float] | None = None
        self._rest_since = 0.0
        self._from_camera = False      # the spill being planned is the camera's fused map (not an upload)
        self._wake = asyncio.Event()

    # ---------------------------------------------------------------- queries
    def describe(self) -> dict[str, Any]:
        return {"state": self.state.value, "auto": self.settings.auto, "spill_id": self.spill_id,
                "plan_id": self.plan_id, "error": self.error, "held": self.held, "target": self.target,
                "times_s": dict(self.times),
                "camera": {"frames_seen": self.watcher.frames_seen, "frames_analysed": self.watcher.frames_analysed,
                           "frames_without_pose": self.watcher.frames_without_pose,
                           "pose_problem": self.watcher.pose_problem}
                if self.watcher else None}

    # ---------------------------------------------------------------- transitions
    def _move(self, new: OperationState, message: str) -> None:
        if new not in _MOVES[self.state]:
            raise StateError(f"the operation is {self.state.value}; it cannot go to {new.value} now")
        self.state = new
        self.times[new.value] = round(time.monotonic() - self.started, 3)
        self._save()
        self.services.fleet.event("operation", message, data={"state": new.value, "plan_id": self.plan_id})
        self.services.bus.publish("progress", {"task": "operation", "state": new.value, "message": message})
        self._wake.set()

    def _fail(self, exc: BaseException) -> None:
        self.error = str(exc)
        log.warning("operation failed: %s", exc)
        self.state = OperationState.FAILED
        self._save()
        self.services.fleet.event("alert", f"operation failed: {exc}", data={"state": "failed"})

    # ---------------------------------------------------------------- persistence (a restart continues)
    def _save(self) -> None:
        self.services.store.operations.save(self.state.value, {
            "spill_id": self.spill_id, "plan_id": self.plan_id, "error": self.error, "held": self.held,
            "target": list(self.target) if self.target else None, "times_s": self.times,
            "from_camera": self._from_camera})

    def restore(self) -> None:
        """After a restart (``kill -9`` included): take up the operation where it was stored.

        RUNNING goes on: the vehicles' re-sync catches up what their missions did meanwhile (from their
        own state), then the next sorties follow as before. A mission uploaded but not yet started holds the
        operation (saying so): the service does not start a vehicle it did not see take the mission.
        AWAITING_APPROVAL and PLANNING go on as they were. SURVEYING / MAPPING cannot: the camera's frames
        are gone, so the operation fails saying why (survey again)."""
        row = self.services.store.operations.load()
        if row is None:
            return
        data = row["data"]
        self.state = OperationState(row["state"])
        self.spill_id, self.plan_id, self.error = data.get("spill_id"), data.get("plan_id"), data.get("error")
        self.target = tuple(data["target"]) if data.get("target") else None
        self.times, self._from_camera = dict(data.get("times_s") or {}), bool(data.get("from_camera"))
        self.held = data.get("held")
        message = f"operation restored after a restart: {self.state.value}" + (
            f", plan {self.plan_id}" if self.plan_id else "")
        if self.state in (_S.SURVEYING, _S.MAPPING):
            self.error = (f"the service restarted while {self.state.value}: the camera's frames of the slick are "
                          "gone; survey again (the UAV holds the survey mission it was given)")
            self.state = OperationState.FAILED
            self._save()
            message += f"; cannot go on: {self.error}"
        elif self.state == _S.RUNNING:
            waiting = [m for m in self.services.store.missions.list(plan_id=self.plan_id) if m["status"] == "uploaded"]
            if waiting:
                self._waiting_start = waiting[0]["id"]
                self._hold(f"mission {waiting[0]['id']} ({waiting[0]['vehicle_id']}) was uploaded but not started "
                           "when the service stopped; start it to go on")
        self.services.fleet.event("operation", message, data={"state": self.state.value, "plan_id": self.plan_id,
                                                              "restored": True})

    # ---------------------------------------------------------------- operator actions
    async def survey(self, lat_deg: float, lon_deg: float, who: str = WHO) -> dict[str, Any]:
        """Send the UAV over a reported slick position, climbing until the slick is in view."""
        if self.state not in (_S.IDLE, _S.COMPLETED, _S.FAILED):
            raise StateError(f"the operation is {self.state.value}; wait for it to finish or fail")
        if self.watcher is None:
            raise StateError("no camera is configured, so the UAV cannot look for the slick; upload a spill instead")
        handle = self.services.fleet.get(self.settings.uav_id)
        if handle.state is None or not math.isfinite(handle.state.lat_deg):
            raise StateError(f"{self.settings.uav_id} has no position yet; wait until it is connected")
        home = GeoPoint(handle.state.lat_deg, handle.state.lon_deg, 0.0)
        mission = survey_mission(self.settings.uav_id, home, lat_deg, lon_deg, self.settings)
        self.started = time.monotonic()
        self.times, self.error, self.plan_id, self.spill_id = {}, None, None, None
        self.target = (lat_deg, lon_deg)
        self._in_view = 0
        self.watcher.reset()
        self.watcher.sightings.clear()
        await self.services.fleet.fly(self.settings.uav_id, mission, who, "survey")
        self._move(_S.SURVEYING, f"UAV climbing over the reported slick at {lat_deg:.5f}, {lon_deg:.5f}")
        return self.describe()

    async def replan(self, who: str = WHO) -> dict[str, Any]:
        """Plan again from the latest fused detection (or the last spill)."""
        if self.state not in (_S.RUNNING, _S.COMPLETED, _S.AWAITING_APPROVAL, _S.FAILED, _S.IDLE):
            raise StateError(f"the operation is {self.state.value}; replan once it is running or finished")
        spill = self.watcher.fused() if self.watcher else None
        spill_id, from_camera = self.spill_id, self._from_camera
        if spill is not None and not spill.geometry.is_empty:
            spill_id, from_camera = self._store_spill(spill), True
        if spill_id is None:
            raise StateError("nothing to replan from: no detection and no spill in this operation")
        self._check_budget(spill_id)
        self.spill_id, self._from_camera = spill_id, from_camera
        self._move(_S.PLANNING, f"replanning spill {self.spill_id} (asked by {who})")
        return self.describe()

    def plan_spill(self, spill_id: int) -> dict[str, Any]:
        """Start the operation from a stored spill (no survey)."""
        self.services.store.spills.get(spill_id)
        self._check_budget(spill_id)
        self.spill_id = spill_id
        self._from_camera = False
        self.started = time.monotonic()
        self._move(_S.PLANNING, f"planning spill {spill_id}")
        return self.describe()

    def _check_budget(self, spill_id: int) -> None:
        """The operation's plan settings on this spill, against the work budget: 422 before it plans."""
        self.services.plans.check_budget(replace(self.settings.plan, spill_id=spill_id))

    # ---------------------------------------------------------------- the loop
    async def run(self) -> None:
        self.restore()
        while True:
            try:
                await self._step()
            except asyncio.CancelledError:
                raise
            except GroundStationError as exc:
                self._fail(exc)
            except Exception as exc:  # a bug must not kill the service silently
                log.exception("operation step failed")
                self._fail(exc)
            self._wake.clear()
            try:
                await asyncio.wait_for(self._wake.wait(), 0.25)
            except asyncio.TimeoutError:
                pass

    async def _step(self) -> None:
        step = {_S.SURVEYING: self._surveying, _S.MAPPING: self._mapping, _S.PLANNING: self._planning,
                _S.AWAITING_APPROVAL: self._awaiting, _S.RUNNING: self._running}.get(self.state)
        if step is not None:
            await step()

    async def _surveying(self) -> None:
        last = self.watcher.last if self.watcher else None
        if time.monotonic() - self.started > self.settings.survey_timeout_s:
            await self._survey_timed_out(last)
            return
        if last is None or last.pose is None:
            return
        key = last.pose.time_s
        if last.whole_slick_in_view:
            if key != getattr(self, "_last_key", None):
                self._in_view += 1
        else:
            self._in_view = 0
        self._last_key = key
        if self._in_view >= self.settings.in_view_frames:
            await self.services.fleet.command(self.settings.uav_id, "pause", None, WHO)
            assert self.watcher is not None
            self.watcher.reset()
            self._rest_at = None
            self._move(_S.MAPPING, f"slick in view at {last.pose.alt_m:.0f} m; UAV holding to map it")

    async def _survey_timed_out(self, last: Any) -> None:
        """The climb ended without the whole slick in view: map what is seen, or give up."""
        if last is None or not last.detection.found:
            raise StateError(f"no slick seen within {self.settings.survey_timeout_s:.0f} s of climbing over the "
                             "reported position; check the position or upload the spill's outline")
        self.services.fleet.event("alert", "the slick never came fully into view; mapping the part that is seen "
                                  "(the plan may miss what lies outside the camera's view)")
        await self.services.fleet.command(self.settings.uav_id, "pause", None, WHO)
        assert self.watcher is not None
        self.watcher.reset()
        self._rest_at = None
        self._move(_S.MAPPING, f"mapping a partly seen slick at {last.pose.alt_m:.0f} m")

    def fuse_now(self, _pose: Any) -> bool:
        """The watcher fuses frames only while mapping and once the UAV has been at rest for
        ``settle_s``: a video frame arrives late, so only then does the latest pose show it."""
        if self.state != _S.MAPPING:
            return False
        state = self.services.fleet.get(self.settings.uav_id).state
        if state is None or not math.isfinite(state.alt_m):
            return False
        now = time.monotonic()
        here = (state.lat_deg, state.lon_deg, state.alt_m)
        if self._rest_at is None or _moved_m(self._rest_at, here) > self.settings.rest_tolerance_m:
            self._rest_at, self._rest_since = here, now
        return now - self._rest_since >= self.settings.settle_s

    async def _mapping(self) -> None:
        assert self.watcher is not None
        if self.watcher.frames_fused < self.settings.map_frames:
            return
        spill = self.watcher.fused()
        if spill is None or spill.geometry.is_empty:
            return
        self.spill_id = self._store_spill(spill)
        self._from_camera = True
        self._move(_S.PLANNING, f"slick mapped: spill {self.spill_id}, {spill.area_m2 / 1e4:.2f} ha")

    def _store_spill(self, spill: Spill) -> int:
        margin = self.settings.detection_margin_m
        if margin > 0:
            from shapely.geometry import MultiPolygon

            grown = spill.geometry.buffer(margin, join_style="mitre")
            geom = grown if isinstance(grown, MultiPolygon) else MultiPolygon([grown])
            spill = replace(spill, geometry=geom)
        row = self.services.spills.add(spill, name=f"detected slick (+{margin:g} m)", source="detection")
        return int(row["id"])

    async def _planning(self) -> None:
        assert self.spill_id is not None

        def progress(stage: str, fraction: float) -> None:
            self.services.bus.publish("progress", {"task": "plan", "stage": stage, "fraction": fraction})

        request = replace(self.settings.plan, spill_id=self.spill_id)
        if self.watcher is not None and self.watcher.fused_at and self._from_camera:
            request = replace(request, outline_age_s=self.watcher.fused_age_s())   # the map is that old
        plan = await self.services.plans.create(request, progress, self._measured_drift())
        self.plan_id = int(plan["id"])
        problems = [p for found in plan["report"].get("safety", {}).values() for p in found]
        self._move(_S.AWAITING_APPROVAL, f"plan {self.plan_id} ready" + (
            f" with {len(problems)} safety problems" if problems else "") + (
            "; approving (auto mode)" if self.settings.auto else "; waiting for the operator's approval"))
        if self.settings.auto and not problems:
            self.services.plans.approve(self.plan_id, WHO + " (auto)")

    def _measured_drift(self) -> Drift | None:
        """The drift measured from the camera's sightings of the whole slick, when asked for and good enough;
        otherwise None (the plan uses the configured forcing). Either way the operator is told why."""
        rules = self.services.config.drift
        if not rules.estimate or self.watcher is None:
            return None
        sightings = list(self.watcher.sightings)
        try:
            est = estimate_drift([s[0] for s in sightings], [s[1:] for s in sightings], min_span_s=rules.min_span_s)
        except GroundStationError as exc:
            self.services.fleet.event("drift", f"drift not measured ({exc}); planning with the forecast drift")
            return None
        good = est.sigma_mps <= rules.max_sigma_mps
        self.services.fleet.event(
            "drift", f"drift measured from {est.observations} sightings over {est.span_s:.0f} s"
                     + (f" ({est.outliers} set aside as outliers)" if est.outliers else "") + ": "
                     f"{est.drift.speed_mps:.3f} +- {est.sigma_mps:.3f} m/s toward {est.drift.bearing_deg:.0f} deg"
                     + ("" if good else f"; too uncertain (> {rules.max_sigma_mps} m/s), planning with the forecast"),
            data={"estimate": est.to_dict(), "used": good,
                  "sightings": [[round(v, 2) for v in s] for s in sightings[-200:]]})
        return est.drift if good else None

    async def _awaiting(self) -> None:
        assert self.plan_id is not None
        plan = self.services.store.plans.get(self.plan_id)
        if plan["status"] == "rejected":
            self._fail(StateError(f"plan {self.plan_id} was rejected"))
            return
        if plan["status"] != "approved":
            return
        fleet = self.services.fleet
        vehicles = sorted({m["vehicle_id"] for m in self.services.store.missions.list(plan_id=self.plan_id)})
        for vehicle_id in vehicles:          # a replan replaces what the vehicles fly (closed as superseded)
            await fleet.command(vehicle_id, "upload", self.plan_id, WHO, replace=True)
        for vehicle_id in vehicles:
            if fleet.stale(vehicle_id):      # moved for the drift, then waited for the other uploads too long
                await fleet.command(vehicle_id, "upload", self.plan_id, WHO, replace=True)
            await fleet.command(vehicle_id, "start", None, WHO)
        self._move(_S.RUNNING, f"plan {self.plan_id} running on {', '.join(vehicles)}")

    async def _running(self) -> None:
        missions = self.services.store.missions.list(plan_id=self.plan_id)
        await self._next_sorties(missions)
        if missions and all(m["status"] == "completed" for m in missions):
            self._move(_S.COMPLETED, f"plan {self.plan_id} completed")
            self.services.fleet.event("report", f"mission report of plan {self.plan_id}", data=self.report())

    async def _next_sorties(self, missions: list[dict[str, Any]]) -> None:
        """A vehicle that finished a sortie while the plan has more for it: upload and start the next."""
        waiting = [m for m in missions if m["id"] == self._waiting_start and m["status"] == "uploaded"]
        if waiting:
            return                                  # held since the restart until the operator starts it
        self._waiting_start = None
        if self.held and not any(m["status"] in ("interrupted", "aborted", "superseded") for m in missions):
            self.held = None
            self._save()
        for vehicle_id in sorted({m["vehicle_id"] for m in missions}):
            mine = [m for m in missions if m["vehicle_id"] == vehicle_id]
            busy = any(m["status"] in ("uploaded", "running", "paused") for m in mine)
            pending = [m for m in mine if m["status"] == "planned"]
            stopped = [m for m in mine if m["status"] in ("interrupted", "aborted", "superseded")]
            if stopped:
                self._hold(f"{vehicle_id}: mission {stopped[0]['id']} is {stopped[0]['status']}; no sortie follows "
                           "it automatically. Check the vehicle, then upload and start the sortie again (or replan)")
                continue
            if busy or not pending:
                continue
            self.services.fleet.event("alert", f"{vehicle_id} finished a sortie; reload it (powder, battery) - "
                                      f"sortie {len(mine) - len(pending) + 1} of {len(mine)} goes next",
                                      vehicle_id=vehicle_id)
            if not self.settings.auto:
                continue
            await self.services.fleet.command(vehicle_id, "upload", self.plan_id, WHO)
            await self.services.fleet.command(vehicle_id, "start", None, WHO)

    def _hold(self, reason: str) -> None:
        """The operation waits for the operator: said once (an alert), and in describe()."""
        if self.held == reason:
            return
        self.held = reason
        self._save()
        self.services.fleet.event("alert", f"operation held: {reason}", data={"state": self.state.value})

    def report(self) -> dict[str, Any]:
        """Durations and the plan's figures (the planner's view; truth comes from the vehicles' logs)."""
        plan = self.services.store.plans.get(self.plan_id) if self.plan_id else None
        return {"plan_id": self.plan_id, "spill_id": self.spill_id, "times_s": dict(self.times),
                "planned_product_kg": plan["report"].get("product_kg") if plan else None,
                "missions": self.services.history.missions(plan_id=self.plan_id) if self.plan_id else []}


def attach_pipeline(services: Any, settings: OperationSettings | None = None,
                    frames: Any = None) -> Operation:
    """Build the camera watcher (when a camera is configured) and the operation; start both with the app."""
    config = services.config
    settings = settings or OperationSettings(auto=config.auto)
    watcher = None
    url = config.camera.url
    if frames is not None or url:
        watcher = CameraWatcher(frames=frames or (lambda: frames_from_url(url)),
                                pose=lambda: services.fleet.get(settings.uav_id).state
                                if settings.uav_id in services.fleet.handles else None,
                                enu=LocalFrame(config.origin_lat_deg, config.origin_lon_deg),
                                executor=services.executor, feed=services.camera, detections=services.detections,
                                history=lambda: tuple(services.fleet.get(settings.uav_id).recent)
                                if settings.uav_id in services.fleet.handles else (),
                                latency_s=config.camera.latency_s, clock=services.fleet.clock)
    operation = Operation(services, settings, watcher)
    if watcher is not None:
        watcher.fuse_enabled = operation.fuse_now
    services.pipeline = operation

    def start(_: Any) -> Any:
        tasks = [asyncio.create_task(operation.run(), name="operation")]
        if watcher is not None:
            tasks.append(asyncio.create_task(watcher.run(), name="camera"))
        return _Tasks(tasks)

    services.background.append(start)
    return operation


@dataclass
class _Tasks:
    tasks: list[asyncio.Task[None]]

    def cancel(self) -> None:
        for task in self.tasks:
            task.cancel()
