"""Work split across vehicles (pure): the top of the planning core, composing the stages below it.

* :func:`plan_uav_team` splits a slick between several UAVs into contiguous groups of
  swaths of balanced work (no two UAVs spray the same band), each planned by the
  coverage stages (:mod:`groundstation.planning.coverage`).
* :func:`plan_operation` plans every UAV and every ASV (:mod:`groundstation.planning.border`)
  of one spill, optionally on an outline :func:`simplified` far below the swath.

Sorties (:func:`split_sorties`, :func:`sortie_pieces`, :func:`plan_from_legs`) live in the
coverage stages :mod:`~groundstation.planning.coverage.sorties` and
:mod:`~groundstation.planning.coverage.plan`; they are re-exported here. No stage imports this module.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, replace
from typing import Any

import numpy as np
import shapely
from shapely.geometry import LineString, MultiPolygon, Polygon

from groundstation.errors import InputError, UnreachableError
from groundstation.geo import LocalFrame
from groundstation.model import BorderParams, CoveragePlan, CoverageParams, Plan, Spill, VehicleProfile
from groundstation.planning import progress
from groundstation.planning.border import plan_asv_team
from groundstation.planning.coverage.boustrophedon import boustrophedon_legs
from groundstation.planning.coverage.plan import plan_coverage, plan_from_legs
from groundstation.planning.coverage.sorties import (ENDURANCE_RESERVE_FRACTION, check_work_size, flight_budget_s,
                                                     product_kg_per_m, sortie_pieces, split_sorties, vertical_time_s)
from groundstation.planning.coverage.swaths import band_edges, band_legs, sweep_rotation
from groundstation.planning.metrics import as_multipolygon


#: The UAVs' flight times may differ by this factor before their shares are corrected once.
BALANCE_TOLERANCE = 1.05


def _band_work(spill: Spill, params: CoverageParams, angle_deg: float) -> tuple[np.ndarray, np.ndarray]:
    """Band edges (sweep frame y) and the work (spray length + one hop) per band at ``angle_deg``.

    Boustrophedon bands are centred on the slick; the layers' grid starts at its lowest point.
    """
    y = (shapely.get_coordinates(spill.geometry) @ sweep_rotation(angle_deg))[:, 1]
    origin = float(y.min()) if params.method == "layers" else None
    edges = band_edges(float(y.min()), float(y.max()), params.swath_m, origin)
    band, s, e = band_legs(spill.geometry, angle_deg, params.swath_m, 0.0, band_origin_m=float(edges[0]))
    work = np.zeros(len(edges) - 1)
    np.add.at(work, band, np.hypot(*(e - s).T) + params.swath_m)
    return edges, work


def _cut_bands(work: np.ndarray, shares: np.ndarray) -> np.ndarray:
    """Band indices where consecutive groups start, so group i gets about shares[i] of the work."""
    cum = np.concatenate([[0.0], np.cumsum(work)])
    targets = np.cumsum(shares)[:-1] / shares.sum() * cum[-1]
    return np.concatenate([[0], np.searchsorted(cum, targets), [len(work)]])


def _part(spill: Spill, angle_deg: float, y_lo: float, y_hi: float, index: int) -> Spill:
    """The spill between sweep-frame heights y_lo and y_hi."""
    xy = shapely.get_coordinates(spill.geometry) @ sweep_rotation(angle_deg)
    x0, x1 = xy[:, 0].min() - 1.0, xy[:, 0].max() + 1.0
    box = np.array([[x0, y_lo], [x1, y_lo], [x1, y_hi], [x0, y_hi]]) @ sweep_rotation(angle_deg).T
    part = as_multipolygon(shapely.intersection(spill.geometry, Polygon(box)))
    return replace(spill, geometry=part, name=f"{spill.name} part {index + 1}".strip())


def _idle_plan(uav: VehicleProfile, params: CoverageParams, angle_deg: float) -> CoveragePlan:
    """A plan with nothing to fly (more UAVs than swaths)."""
    return CoveragePlan(vehicle_id=uav.vehicle_id, method=params.method, swath_width_m=params.swath_m,
                        sweep_angle_deg=angle_deg, sorties=(), spray_legs=(), swaths=MultiPolygon(),
                        path=LineString(), metrics={"sorties": 0, "note": "idle: no swath left for this UAV"})


def plan_uav_team(spill: Spill, uavs: Sequence[VehicleProfile], params: CoverageParams,
                  launches_enu: Sequence[tuple[float, float]]) -> tuple[CoveragePlan, ...]:
    """One CoveragePlan per UAV (same order as ``uavs``); the work is split into contiguous groups of swaths.

    The sweep angle is chosen for the whole spill; groups of consecutive bands get a
    share of the spray work proportional to each UAV's cruise speed, assigned in the
    order of the launch points across the sweep so that the UAVs do not cross. When the
    planned flight times then differ by more than :data:`BALANCE_TOLERANCE`, the shares are
    set once more from the work each UAV did per second of flight (transits and sortie
    breaks included) and kept if the longest flight got shorter.
    """
    if len(launches_enu) != len(uavs):
        raise InputError(f"{len(uavs)} UAVs but {len(launches_enu)} launch points; give one launch point per UAV")
    if not uavs:
        return ()
    if len(uavs) == 1:
        return (plan_coverage(spill, uavs[0], params, launches_enu[0]),)
    angle = 0.0 if params.method == "layers" else (
        params.sweep_angle_deg if params.sweep_angle_deg is not None
        else boustrophedon_legs(spill.geometry, params.swath_m, launches_enu[0], uavs[0], params.lead_m).sweep_angle_deg)
    edges, work = _band_work(spill, params, angle)
    across = (np.asarray(launches_enu, float) @ sweep_rotation(angle))[:, 1]
    order = np.argsort(across, kind="stable")
    fixed = replace(params, sweep_angle_deg=angle)
    shares = np.array([uavs[i].cruise_speed_mps for i in order], float)
    cuts = _cut_bands(work, shares)
    plans = _plan_parts(spill, uavs, params, fixed, launches_enu, angle, edges, cuts, order)
    # one correction for balanced flight time: each UAV's share by the work it did per second of flight
    times = np.array([sum(s.duration_s for s in plans[int(i)].sorties) for i in order])
    done = np.array([work[cuts[r]:cuts[r + 1]].sum() for r in range(len(order))])
    if (times > 0).all() and times.max() > BALANCE_TOLERANCE * times.min():
        better = _cut_bands(work, done / times)
        if not np.array_equal(better, cuts):
            replanned = _plan_parts(spill, uavs, params, fixed, launches_enu, angle, edges, better, order)
            new_times = np.array([sum(s.duration_s for s in replanned[int(i)].sorties) for i in order])
            if new_times.max() < times.max():
                plans = replanned
            progress.report("UAV team balanced", len(order), len(order))
    return tuple(plans[i] for i in range(len(uavs)))


def _plan_parts(spill: Spill, uavs: Sequence[VehicleProfile], params: CoverageParams, fixed: CoverageParams,
                launches_enu: Sequence[tuple[float, float]], angle: float, edges: np.ndarray, cuts: np.ndarray,
                order: np.ndarray) -> dict[int, CoveragePlan]:
    """Each UAV's plan of its group of bands (``cuts``, in the order of the launch points across the sweep)."""
    plans: dict[int, CoveragePlan] = {}
    for rank, i in enumerate(order):
        lo, hi = cuts[rank], cuts[rank + 1]
        progress.report("UAV team parts", rank, len(order))
        part = _part(spill, angle, edges[lo], edges[hi], rank) if hi > lo else None
        if part is None or part.geometry.area <= 0:
            plans[int(i)] = _idle_plan(uavs[i], params, angle)
        elif params.method == "layers":  # the part's layers start on its cut, a layer edge of the whole
            plans[int(i)] = plan_coverage(part, uavs[i], fixed, launches_enu[i])
        else:
            legs = boustrophedon_legs(part.geometry, params.swath_m, launches_enu[i], uavs[i], params.lead_m,
                                      angle, band_origin_m=float(edges[0]))
            plans[int(i)] = plan_from_legs(part.geometry, legs, uavs[i], fixed, launches_enu[i])
    return plans


def simplified(spill: Spill, tolerance_m: float | None) -> Spill:
    """The spill with its outline simplified by ``tolerance_m`` (Douglas-Peucker, topology kept); as is for None/0.

    A tolerance far below the swath and the border offset (e.g. 0.2 m) changes neither plan
    noticeably but makes a 100,000-vertex outline as cheap as a few hundred vertices.
    """
    if not tolerance_m:
        return spill
    geom = as_multipolygon(shapely.simplify(spill.geometry, tolerance_m))
    if geom.is_empty or not geom.is_valid:
        return spill
    return replace(spill, geometry=geom)


def plan_operation(spill: Spill, uavs: Sequence[VehicleProfile], asvs: Sequence[VehicleProfile],
                   coverage: CoverageParams, border: BorderParams,
                   uav_launches_enu: Sequence[tuple[float, float]],
                   asv_starts_enu: Sequence[tuple[float, float]], simplify_m: float | None = None) -> Plan:
    """Every vehicle's plan for one spill: UAV spray coverage and ASV border loops (any number of each).

    ``simplify_m`` plans on the outline simplified by that tolerance (see :func:`simplified`);
    the plan keeps the spill as given, the vehicles' metrics are then against the simplified one.
    """
    check_work_size(float(spill.geometry.area), list(uavs), coverage)
    work = simplified(spill, simplify_m)
    try:
        uav_plans = plan_uav_team(work, uavs, coverage, uav_launches_enu)
    except UnreachableError as exc:
        raise in_degrees(exc, spill.frame) from exc
    asv_plans: tuple[Any, ...] = ()
    if asvs:
        asv_plans = tuple(plan_asv_team(work, asvs, border, asv_starts_enu))
    return Plan(spill=spill, uav=uav_plans, asv=asv_plans,
                params={"coverage": asdict(coverage), "border": asdict(border),
                        "uav_launches_enu": [list(map(float, p)) for p in uav_launches_enu],
                        "asv_starts_enu": [list(map(float, p)) for p in asv_starts_enu],
                        "simplify_m": simplify_m or 0.0})


def in_degrees(exc: UnreachableError, frame: LocalFrame) -> UnreachableError:
    """The same refusal worded in WGS84 degrees (lat,lon, 5 decimals) instead of the plan's ENU metres."""
    def latlon(xy: tuple[float, float]) -> str:
        lon, lat = frame.to_wgs84(*xy)
        return f"{float(lat):.5f},{float(lon):.5f}"

    minutes = math.ceil(exc.needed_endurance_s / 60.0 - 1e-9)
    where = (f", or launch closer: within {math.floor(exc.centre_within_m / 10) / 100:.2f} km of "
             f"{latlon(exc.centre_enu)} (the middle of its spray legs) to reach all of it" if exc.centre_within_m >= 10
             else "; no launch closer to the slick reaches all of it at this endurance")
    where += "; or launch each sortie from a support vessel near its work (launch 'vessel')"
    message = (f"the UAV cannot reach the slick at {latlon(exc.point_enu)} (lat,lon), {exc.distance_m / 1000:.2f} km "
               f"from its launch point {latlon(exc.launch_enu)}, and come back within its endurance "
               f"({exc.endurance_s / 60:.0f} min, reserve included): a UAV with {minutes} min endurance (same reserve "
               f"and climb) reaches the whole slick from there{where}")
    return UnreachableError(message, exc.point_enu, exc.launch_enu, exc.distance_m, exc.endurance_s,
                            exc.needed_endurance_s, exc.reach_m, exc.centre_enu, exc.centre_within_m)


__all__ = ["plan_uav_team", "plan_operation", "simplified", "in_degrees",
           # re-exported from the coverage stages (sorties.py, plan.py)
           "split_sorties", "plan_from_legs", "sortie_pieces", "product_kg_per_m", "flight_budget_s",
           "vertical_time_s", "ENDURANCE_RESERVE_FRACTION"]
