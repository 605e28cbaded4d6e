"""Plans: run the team planner for a stored spill (in a process of its own, ``service/plan_worker.py``:
cancelled, it is killed), turn the result into per-vehicle missions, store both, approve, export. The planning itself is
:func:`groundstation.planning.team.plan_operation`; nothing here decides a path.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable
from concurrent.futures import Executor
from dataclasses import dataclass, replace
from typing import Any

from shapely.geometry import mapping

from groundstation.errors import InputError
from groundstation.geo import LocalFrame
from groundstation.model import (
    BorderParams, BorderPlan, CoverageParams, GeoPoint, Mission, Plan, Spill, VehicleProfile,
)
from groundstation.io.qgc import plan_json
from groundstation.io.wpl import wpl_text
from groundstation.planning.capacity import OPERATING_HOURS_PER_DAY, asv_work, team_capacity, timed_loop, uav_work
from groundstation.planning.drift import Drift, drift_spacing_m, predicted_spill
from groundstation.service import budget
from groundstation.service.codec import mission_from_json, mission_to_json, spill_from_row
from groundstation.service.config import SafetyConfig
from groundstation.service.events import EventBus, _clean
from groundstation.service.fleet import Fleet, VehicleHandle
from groundstation.service.plan_worker import PlanJob, PlanProcesses
from groundstation.service.safety import violations
from groundstation.service.states import PlanStatus, plan_move
from groundstation.service.store import Store


@dataclass(frozen=True)
class PlanRequest:
    """What the operator asks for (the API's body, validated by the router's schema)."""

    spill_id: int
    uav_method: str = "boustrophedon"
    swath_width_m: float | None = None
    spray_height_m: float = 10.0
    nozzle_half_angle_deg: float = 30.0
    application_rate_kg_per_ha: float = 5.0
    sweep_angle_deg: float | None = None
    coverage_target: float = 1.0
    border_offset_m: float = 10.0
    asv_spacing_m: float = 30.0
    asv_method: str = "offset"
    outline_age_s: float = 0.0
    #: the team's working day, for the plan's capacity (days to treat, hectares a day)
    operating_hours_per_day: float = OPERATING_HOURS_PER_DAY

    def coverage(self) -> CoverageParams:
        return CoverageParams(spray_height_m=self.spray_height_m, nozzle_half_angle_deg=self.nozzle_half_angle_deg,
                              swath_width_m=self.swath_width_m, method=self.uav_method,  # type: ignore[arg-type]
                              application_rate_kg_per_ha=self.application_rate_kg_per_ha,
                              sweep_angle_deg=self.sweep_angle_deg, coverage_target=self.coverage_target)

    def border(self) -> BorderParams:
        return BorderParams(border_offset_m=self.border_offset_m, spacing_m=self.asv_spacing_m,
                            method=self.asv_method)  # type: ignore[arg-type]


#: Seconds a UAV is on deck between two sorties (refill, battery), for the plan's capacity.
REFILL_S = 600.0
#: A support vessel's speed (m/s), for the capacity (the service launches from fixed points: it does not move).
VESSEL_SPEED_MPS = 4.0

Exporter = Callable[[Mission], tuple[str, str, str]]


def launch_point(handle: VehicleHandle, frame: LocalFrame) -> tuple[GeoPoint, str]:
    """Where the vehicle starts, and what said so: the home position the connected vehicle reports (PX4's
    home, where its RTL lands), else its live position, else its configured home, else the frame origin."""
    home = getattr(handle.link, "home", None)
    if handle.status.value == "connected" and isinstance(home, GeoPoint) and \
            math.isfinite(home.lat_deg) and math.isfinite(home.lon_deg):
        return GeoPoint(home.lat_deg, home.lon_deg, 0.0), "vehicle home"
    state = handle.state
    if state is not None and math.isfinite(state.lat_deg) and math.isfinite(state.lon_deg):
        return GeoPoint(state.lat_deg, state.lon_deg, 0.0), "vehicle position"
    if handle.profile.home is not None:
        return handle.profile.home, "configured home"
    return GeoPoint(frame.lat0, frame.lon0, 0.0), "spill frame origin (no position known)"


def plan_report(plan: Plan, missions: list[Mission], rules: SafetyConfig, fleet: Fleet) -> dict[str, Any]:
    """What the operator reads before approving: per-vehicle metrics, product, time, safety findings."""
    uav = [{"vehicle_id": c.vehicle_id, "method": c.method, "swath_width_m": c.swath_width_m,
            "sweep_angle_deg": c.sweep_angle_deg, "sorties": len(c.sorties),
            "product_kg": sum(s.product_kg for s in c.sorties), "duration_s": sum(s.duration_s for s in c.sorties),
            "length_m": sum(s.length_m for s in c.sorties), "metrics": c.metrics} for c in plan.uav]
    asv = [{"vehicle_id": b.vehicle_id, "method": b.method, "waypoints": len(b.waypoints), "completed": b.completed,
            "entered_oil": b.entered_oil, "length_m": b.path.length, "note": b.note, "metrics": b.metrics}
           for b in plan.asv]
    safety = {m.vehicle_id: violations(m, rules, fleet.get(m.vehicle_id).profile) for m in missions}
    return _clean({"spill_area_m2": plan.spill.area_m2, "uav": uav, "asv": asv, "safety": safety,
                   "product_kg": sum(u["product_kg"] for u in uav)})


def plan_capacity(plan: Plan, fleet: Fleet, homes: dict[str, GeoPoint], drift: Drift,
                  operating_hours_per_day: float) -> dict[str, Any]:
    """The team's capacity (``planning/capacity.py``): hours of work to treat the slick, days, hectares a day,
    from the planned sorties (each UAV from its launch point, :data:`REFILL_S` between two) and ASV loops."""
    frame = plan.spill.frame
    uavs = [uav_work(c, fleet.get(c.vehicle_id).profile, REFILL_S, VESSEL_SPEED_MPS,
                     frame_enu(frame, homes[c.vehicle_id])) for c in plan.uav]
    asvs = [asv_work(timed_loop(b, fleet.get(b.vehicle_id).profile)) for b in plan.asv]
    capacity = team_capacity(plan.spill.area_m2, uavs, asvs, operating_hours_per_day, drift.speed_mps)
    return {**capacity.to_dict(), "refill_s": REFILL_S}


def frame_enu(frame: LocalFrame, point: GeoPoint) -> tuple[float, float]:
    e, n = frame.to_enu(point.lon_deg, point.lat_deg)
    return float(e), float(n)


class PlanService:
    def __init__(self, store: Store, bus: EventBus, executor: Executor, fleet: Fleet, rules: SafetyConfig) -> None:
        self.store = store
        self.bus = bus
        self.executor = executor
        #: the planner runs in a process per plan (service/plan_worker.py), so a cancelled plan really stops
        self.planner = PlanProcesses()
        self.fleet = fleet
        self.rules = rules

    def get(self, plan_id: int) -> dict[str, Any]:
        row = self.store.plans.get(plan_id, raw=True)
        return self._api(row)

    def list(self) -> list[dict[str, Any]]:
        return [self._api(r) for r in self.store.plans.list(raw=True)]

    def _api(self, row: dict[str, Any]) -> dict[str, Any]:
        missions = [{k: m[k] for k in ("id", "vehicle_id", "kind", "status", "count")}
                    for m in self.store.missions.list(plan_id=row["id"])]
        return {**{k: row[k] for k in ("id", "spill_id", "status", "created", "params", "geojson", "report")},
                "missions": missions}

    def check_budget(self, request: PlanRequest, spill: Spill | None = None) -> None:
        """The work budget (legs, clipping, sorties, ASV waypoints) before the planner runs: a
        :class:`~groundstation.errors.PlanningError` (422) naming what is too big and what to change."""
        swath = request.coverage().swath_m
        budget.check_swath(swath)
        spill = spill or spill_from_row(self.store.spills.get(request.spill_id))
        uavs, asvs = self.fleet.of_kind("uav"), self.fleet.of_kind("asv")
        product_kg = spill.area_m2 / 1e4 * request.application_rate_kg_per_ha
        budget.check_work(budget.estimate_work(spill.geometry, swath, product_kg, [h.profile.payload_kg for h in uavs],
                                               request.border_offset_m, request.asv_spacing_m, len(asvs)))

    async def create(self, request: PlanRequest, progress: Callable[[str, float], None] | None = None,
                     drift: Drift | None = None) -> dict[str, Any]:
        """Plan, store as a draft, publish. ``drift``: a measured drift to use instead of the configured forcing.
        The work budget is checked first, whoever asks (the plans API, the operation, a replan)."""
        spill = spill_from_row(self.store.spills.get(request.spill_id))
        self.check_budget(request, spill)
        uavs, asvs = self.fleet.of_kind("uav"), self.fleet.of_kind("asv")
        if not uavs and not asvs:
            raise InputError("no vehicle is configured; add a UAV or an ASV to the configuration first")
        launch = {h.vehicle_id: launch_point(h, spill.frame) for h in uavs + asvs}
        homes = {vid: point for vid, (point, _) in launch.items()}
        drift = drift or self.fleet.config.drift.drift()
        seen_s = self.fleet.clock() - request.outline_age_s
        if not drift.is_zero and asvs:
            # moved with the drift, an ASV's waypoints come closer: plan them far enough apart
            wider = max(drift_spacing_m(request.asv_spacing_m, drift, h.profile) for h in asvs)
            request = replace(request, asv_spacing_m=max(request.asv_spacing_m, wider))
        notify = progress or (lambda _stage, _f: None)
        notify("planning", 0.1)
        started = time.monotonic()
        job = PlanJob(spill, request.coverage(), request.border(), tuple(h.profile for h in uavs),
                      tuple(h.profile for h in asvs), {h.vehicle_id: homes[h.vehicle_id] for h in uavs + asvs},
                      {h.vehicle_id: (h.config.sprinkler_aim_channel, h.config.pump_channel) for h in asvs})
        plan, missions, geojson, kml = await self.planner.run(job)      # cancelled: its process is killed
        notify("planned", 0.9)
        plan = replace(plan, asv=tuple(timed_loop(b, self.fleet.get(b.vehicle_id).profile) for b in plan.asv))
        report = plan_report(plan, missions, self.rules, self.fleet)
        report["compute_time_s"] = time.monotonic() - started
        report["capacity"] = plan_capacity(plan, self.fleet, homes, drift, request.operating_hours_per_day)
        report["launch_points"] = {vid: {"lat_deg": p.lat_deg, "lon_deg": p.lon_deg, "source": source}
                                   for vid, (p, source) in launch.items()}   # WGS84, where each plan starts
        report["drift"] = {**drift.to_dict(), "seen_s": seen_s, "asv_spacing_m": request.asv_spacing_m}
        plan_id = self.store.plans.add(
            request.spill_id, PlanStatus.DRAFT.value, _clean(vars(request)), geojson, report,
            [(m.vehicle_id, m.kind, len(m), mission_to_json(m)) for m in missions], kml=kml)
        self.store.events.add("plan", f"plan {plan_id} for spill {request.spill_id} created")
        result = self.get(plan_id)
        self.bus.publish("plan", {k: result[k] for k in ("id", "spill_id", "status", "report")})
        notify("stored", 1.0)
        return result

    def approve(self, plan_id: int, who: str) -> dict[str, Any]:
        return self._move(plan_id, PlanStatus.APPROVED, who)

    def reject(self, plan_id: int, who: str) -> dict[str, Any]:
        return self._move(plan_id, PlanStatus.REJECTED, who)

    def _move(self, plan_id: int, status: PlanStatus, who: str) -> dict[str, Any]:
        row = self.store.plans.get(plan_id)
        self.store.plans.set_status(plan_id, plan_move(row["status"], status).value)
        self.store.events.add("plan", f"plan {plan_id} {status.value} by {who}", who=who)
        result = self.get(plan_id)
        self.bus.publish("plan", {k: result[k] for k in ("id", "spill_id", "status")})
        return result

    def predicted(self, plan_id: int) -> dict[str, Any]:
        """The plan's slick where the drift has taken it by now (GeoJSON, layer ``predicted_slick``); the
        slick as seen when the plan has no drift."""
        row = self.store.plans.get(plan_id)
        spill = spill_from_row(self.store.spills.get(row["spill_id"]))
        info = row["report"].get("drift") or {}
        drift = Drift.from_dict(info)
        now = self.fleet.clock()
        age = max(now - float(info.get("seen_s", now)), 0.0)
        moved = predicted_spill(spill, drift, age)
        feature = {"type": "Feature", "geometry": mapping(spill.frame.geom_to_wgs84(moved.geometry)),
                   "properties": {"layer": "predicted_slick", "plan_id": plan_id, "age_s": round(age, 1),
                                  "drift": drift.to_dict(), "moved_m": round(drift.speed_mps * age, 2)}}
        return {"type": "FeatureCollection", "features": [feature]}

    def mission(self, plan_id: int, vehicle_id: str | None) -> Mission:
        rows = self.store.missions.list(plan_id=self.store.plans.get(plan_id)["id"])
        if vehicle_id is not None:
            rows = [r for r in rows if r["vehicle_id"] == vehicle_id]
        if not rows:
            raise InputError(f"plan {plan_id} has no mission" + (f" for {vehicle_id!r}" if vehicle_id else ""))
        return mission_from_json(rows[0]["mission"])

    def export(self, plan_id: int, fmt: str, vehicle_id: str | None = None) -> tuple[str, str, str]:
        """(body, media type, file name) of a plan export: ``plan`` / ``waypoints`` (one vehicle), ``geojson`` / ``kml``."""
        row = self.store.plans.get(plan_id)
        if fmt == "geojson":
            return json.dumps(row["geojson"]), "application/geo+json", f"plan-{plan_id}.geojson"
        if fmt == "kml":
            return row["kml"], "application/vnd.google-earth.kml+xml", f"plan-{plan_id}.kml"
        mission = self.mission(plan_id, vehicle_id)
        if fmt == "plan":
            return plan_json(mission), "application/json", f"plan-{plan_id}-{mission.vehicle_id}.plan"
        if fmt == "waypoints":
            return wpl_text(mission), "text/plain", f"plan-{plan_id}-{mission.vehicle_id}.waypoints"
        raise InputError(f"unknown export format {fmt!r}; use plan, waypoints, geojson or kml")
