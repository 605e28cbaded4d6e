"""Team capacity (pure): how long a planned UAV + ASV team needs to treat a slick, and how much a day.

The response manager's question, answered from the planned sorties the way NOAA's Dispersant Mission
Planner 2 answers it for spray aircraft (Effective Daily Application Capacity: payload, transit,
refill, encounter rate), but for a team of small vehicles:

* each UAV flies its sorties one after the other; between two it is on deck for the refill, or for
  the support vessel's move to the next sortie's launch point when that takes longer (the move
  overlaps the refill);
* each ASV sails its loop once; the vehicles of the team work in parallel, so the team needs what
  its slowest vehicle needs;
* work is done in ``operating_hours_per_day`` (daylight), so a job of more hours spans days, and the
  slick drifts around the clock meanwhile.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, replace
from typing import Any

import numpy as np

from groundstation.errors import InputError
from groundstation.model import BorderPlan, CoveragePlan, VehicleProfile
from groundstation.planning.metrics import mission_time_s

#: Default working day of a response team (daylight operations).
OPERATING_HOURS_PER_DAY = 10.0


@dataclass(frozen=True)
class VehicleWork:
    """One vehicle's share of the job, in seconds."""

    vehicle_id: str
    kind: str
    busy_s: float
    spraying_s: float
    transit_s: float
    refill_s: float
    vessel_wait_s: float
    sorties: int
    product_kg: float


@dataclass(frozen=True)
class Capacity:
    """The team's figures; times in hours, areas in hectares."""

    time_to_treat_h: float
    days: float
    hectares_per_day: float
    area_ha: float
    sorties: int
    product_kg: float
    spraying_h: float
    transit_h: float
    refill_h: float
    vessel_wait_h: float
    operating_hours_per_day: float
    vehicles: tuple[VehicleWork, ...]
    drift: dict[str, Any] | None = None

    def to_dict(self) -> dict[str, Any]:
        out = asdict(self)
        out["vehicles"] = [asdict(v) for v in self.vehicles]
        return out


def uav_work(plan: CoveragePlan, uav: VehicleProfile, refill_s: float, vessel_speed_mps: float,
             launch_enu: tuple[float, float]) -> VehicleWork:
    """A UAV's sorties back to back: flights, plus between two the refill or the vessel's move if longer."""
    speed = uav.cruise_speed_mps
    flights_s = sum(s.duration_s for s in plan.sorties)
    spraying_s = sum(leg.length for leg in plan.spray_legs) / speed if speed > 0 else 0.0
    vertical_s = sum(2.0 * s.waypoints[0].alt_m / uav.climb_rate_mps for s in plan.sorties
                     if s.waypoints and uav.climb_rate_mps > 0)
    refill_total = wait_total = 0.0
    where = launch_enu
    for k, sortie in enumerate(plan.sorties):
        nxt = sortie.launch_enu or launch_enu
        move_s = math.dist(where, nxt) / vessel_speed_mps if vessel_speed_mps > 0 else 0.0
        if k > 0:
            refill_total += refill_s
            wait_total += max(0.0, move_s - refill_s)
        where = nxt
    return VehicleWork(plan.vehicle_id, "uav", flights_s + refill_total + wait_total, spraying_s,
                       max(0.0, flights_s - spraying_s - vertical_s), refill_total, wait_total, len(plan.sorties),
                       float(sum(s.product_kg for s in plan.sorties)))


def timed_loop(border: BorderPlan, asv: VehicleProfile) -> BorderPlan:
    """The ASV's plan with ``mission_time_s`` in its metrics where the planner left it out: its waypoints as
    sailed (back to the first when the path is a closed loop; a team's arc ends at its hand-over point) at
    its speed and acceleration."""
    if "mission_time_s" in border.metrics or not border.waypoints:
        return border
    xy = np.array([(w.east_m, w.north_m) for w in border.waypoints], dtype=float).reshape(-1, 2)
    if border.path.is_closed and len(xy) > 2:
        xy = np.vstack([xy, xy[:1]])
    return replace(border, metrics={**border.metrics,
                                    "mission_time_s": mission_time_s(xy, asv.cruise_speed_mps, asv.accel_mps2)})


def asv_work(plan: BorderPlan) -> VehicleWork:
    """An ASV's loop, sailed (and sprinkled) once."""
    loop_s = float(plan.metrics.get("mission_time_s") or 0.0)
    return VehicleWork(plan.vehicle_id, "asv", loop_s, loop_s, 0.0, 0.0, 0.0, 0, 0.0)


def calendar_h(work_h: float, operating_hours_per_day: float) -> float:
    """Hours from the start to the end of ``work_h`` of work done ``operating_hours_per_day`` a day."""
    full_days = math.floor(work_h / operating_hours_per_day - 1e-12) if work_h > 0 else 0
    return full_days * 24.0 + (work_h - full_days * operating_hours_per_day)


def team_capacity(area_m2: float, uavs: Sequence[VehicleWork], asvs: Sequence[VehicleWork],
                  operating_hours_per_day: float = OPERATING_HOURS_PER_DAY, drift_speed_mps: float = 0.0,
                  drift_limit_m: float | None = None) -> Capacity:
    """The team needs what its slowest vehicle needs; ``hectares_per_day`` is the slick's area over the days.

    With a drift, ``drift`` says how far the slick moves by the time the team is done (working days
    span nights: the slick moves around the clock) and whether that is within ``drift_limit_m``.
    """
    if not (math.isfinite(operating_hours_per_day) and 0 < operating_hours_per_day <= 24):
        raise InputError(f"operating hours per day {operating_hours_per_day} must be in (0, 24]; give the hours the team works a day")
    everyone = [*uavs, *asvs]
    time_h = max((v.busy_s for v in everyone), default=0.0) / 3600.0
    days = time_h / operating_hours_per_day
    area_ha = area_m2 / 10_000.0
    drift = None
    if drift_speed_mps > 0:
        moved_m = drift_speed_mps * calendar_h(time_h, operating_hours_per_day) * 3600.0
        drift = {"speed_mps": drift_speed_mps, "calendar_h": calendar_h(time_h, operating_hours_per_day),
                 "moved_m": moved_m, "limit_m": drift_limit_m,
                 "finishes_within_limit": None if drift_limit_m is None else moved_m <= drift_limit_m}
    return Capacity(time_to_treat_h=time_h, days=days, hectares_per_day=area_ha / days if days > 0 else 0.0,
                    area_ha=area_ha, sorties=sum(v.sorties for v in uavs),
                    product_kg=float(sum(v.product_kg for v in uavs)),
                    spraying_h=sum(v.spraying_s for v in everyone) / 3600.0,
                    transit_h=sum(v.transit_s for v in everyone) / 3600.0,
                    refill_h=sum(v.refill_s for v in everyone) / 3600.0,
                    vessel_wait_h=sum(v.vessel_wait_s for v in everyone) / 3600.0,
                    operating_hours_per_day=operating_hours_per_day, vehicles=tuple(everyone), drift=drift)


def capacity_line(cap: Capacity, centroid_latlon: tuple[float, float]) -> str:
    """The capacity in one line, with the slick's centroid in degrees and its area."""
    lat, lon = centroid_latlon
    days = (f"{cap.days:,.1f} days at {cap.operating_hours_per_day:g} h a day" if cap.days >= 1 else
            f"within one {cap.operating_hours_per_day:g} h working day")
    line = (f"capacity: slick at {lat:.5f},{lon:.5f} (lat,lon), {cap.area_ha:,.1f} ha: the team treats it in "
            f"{cap.time_to_treat_h:,.1f} h of work ({days}), {cap.hectares_per_day:,.1f} ha a day, "
            f"{cap.sorties:,} sorties, {cap.product_kg:,.0f} kg of product")
    if cap.drift is not None:
        d = cap.drift
        line += f"; the slick drifts {d['moved_m'] / 1000:,.1f} km by then"
        if d["finishes_within_limit"] is not None:
            line += (f", within the {d['limit_m'] / 1000:g} km limit" if d["finishes_within_limit"] else
                     f", more than the {d['limit_m'] / 1000:g} km limit: replan as it moves")
    return line
