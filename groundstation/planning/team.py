"""Work split across vehicles and across sorties (pure).

* :func:`split_sorties` cuts one UAV's ordered spray legs into flights from the
  launch point and back, each within the payload (application rate x sprayed area)
  and the endurance minus a reserve; a leg is split mid-way when needed.
* :func:`sortie_pieces` does that and times the sorties (to compare candidate routes);
  :func:`plan_from_legs` turns ordered legs into a :class:`~groundstation.model.CoveragePlan`.
* :func:`plan_uav_team` splits a slick between several UAVs into contiguous groups of
  swaths of balanced work (no two UAVs spray the same band).
* :func:`plan_operation` plans every UAV and every ASV of one spill, optionally on an
  outline :func:`simplified` far below the swath.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, replace
from typing import TYPE_CHECKING, Any

import numpy as np
import shapely
from shapely.geometry import LineString, MultiPolygon, Polygon
from shapely.geometry.base import BaseGeometry

from groundstation.errors import InputError, PlanningError
from groundstation.model import (BorderParams, CoveragePlan, CoverageParams, Plan, Sortie, Spill,
                                 VehicleProfile, Waypoint)
from groundstation.planning.metrics import (as_multipolygon, coverage_metrics, leg_lengths_m, leg_times_s,
                                            spray_footprints, sprayed_union)

if TYPE_CHECKING:
    from groundstation.planning.coverage import SprayLegs

#: Fraction of the endurance kept in reserve on every sortie.
ENDURANCE_RESERVE_FRACTION = 0.2
#: Pieces of a split leg shorter than this are not flown on their own (m).
MIN_PIECE_M = 0.5
#: Resolution of the split point along a leg when the endurance binds.
SPLIT_SAMPLES = 257

Point = tuple[float, float]
Legs = list[tuple[Point, Point]]


def product_kg_per_m(params: CoverageParams) -> float:
    """Product sprayed per metre of spray leg: rate (kg/ha) x swath (m) / 10,000 m2/ha."""
    return params.application_rate_kg_per_ha * params.swath_m / 10_000.0


def vertical_time_s(uav: VehicleProfile, altitude_m: float) -> float:
    """Climb to spray height after launch and descent before landing, per sortie."""
    return 2.0 * altitude_m / uav.climb_rate_mps if uav.climb_rate_mps > 0 else 0.0


def flight_budget_s(uav: VehicleProfile, altitude_m: float, reserve_fraction: float) -> float:
    """Horizontal flight time allowed per sortie: endurance less reserve, climb and descent."""
    return uav.endurance_s * (1.0 - reserve_fraction) - vertical_time_s(uav, altitude_m)


def _along(a: Point, b: Point, f: float) -> Point:
    """The point a fraction f of the way from a to b."""
    return (a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1]))


class _SortieBuilder:
    """Accumulates spray pieces of one sortie with a conservative (stop at every corner) time bound.

    Works on plain float pairs: this loop runs once per leg and per sortie (hundreds on a big slick).
    """

    def __init__(self, launch: Point, uav: VehicleProfile, budget_s: float, payload_kg: float,
                 kg_per_m: float) -> None:
        self.launch, self.uav, self.budget_s = launch, uav, budget_s
        self.payload_kg, self.kg_per_m = payload_kg, kg_per_m
        self.sorties: list[Legs] = []
        self._new()

    def _new(self) -> None:
        self.pieces: Legs = []
        self.pos, self.used_s, self.used_kg = self.launch, 0.0, 0.0

    def _t(self, d_m: float) -> float:
        """Rest-to-rest time over d_m (see :func:`~groundstation.planning.metrics.rest_to_rest_time_s`)."""
        v, acc = self.uav.cruise_speed_mps, self.uav.accel_mps2
        return 2.0 * math.sqrt(d_m / acc) if d_m < v * v / acc else d_m / v + v / acc

    def _time_home_s(self, a: Point, stop: Point) -> float:
        """Time bound of this sortie if it flies to a, sprays a -> stop, then flies home."""
        return (self.used_s + self._t(math.dist(a, self.pos)) + self._t(math.dist(a, stop))
                + self._t(math.dist(stop, self.launch)))

    def largest_fraction(self, a: Point, b: Point) -> float:
        """Largest fraction f of leg a->b this sortie can still spray and get home from a + f (b - a)."""
        length = math.dist(a, b)
        spray_kg = self.kg_per_m * length
        f_kg = min(1.0, (self.payload_kg - self.used_kg) / spray_kg) if spray_kg > 0 else 1.0
        if self._time_home_s(a, _along(a, b, f_kg)) <= self.budget_s:
            return f_kg
        ok = [f for f in np.linspace(0.0, f_kg, SPLIT_SAMPLES) if self._time_home_s(a, _along(a, b, f)) <= self.budget_s]
        return float(ok[-1]) if ok else -1.0

    def fits(self, a: Point, b: Point) -> bool:
        """Whether the whole leg a->b still fits in this sortie (payload and time home)."""
        return (self.used_kg + self.kg_per_m * math.dist(a, b) <= self.payload_kg + 1e-9
                and self._time_home_s(a, b) <= self.budget_s)

    def add(self, a: Point, b: Point) -> None:
        """Add leg a->b, closing sorties and splitting the leg as often as needed."""
        while not self.fits(a, b):
            f = self.largest_fraction(a, b)
            if f * math.dist(a, b) >= MIN_PIECE_M:
                cut = _along(a, b, f)
                self._take(a, cut)
                a = cut
            elif not self.pieces:
                raise PlanningError(
                    f"the UAV cannot reach the slick at ({a[0]:.0f}, {a[1]:.0f}) m ENU and come back within its "
                    f"endurance ({self.uav.endurance_s / 60:.0f} min, reserve included): launch closer to the "
                    "slick or use a vehicle with more endurance")
            self.close()
        self._take(a, b)

    def _take(self, a: Point, b: Point) -> None:
        length = math.dist(a, b)
        self.used_s += self._t(math.dist(a, self.pos)) + self._t(length)
        self.used_kg += self.kg_per_m * length
        self.pieces.append((a, b))
        self.pos = b

    def close(self) -> None:
        if self.pieces:
            self.sorties.append(self.pieces)
        self._new()


def split_sorties(starts: np.ndarray, ends: np.ndarray, launch_enu: tuple[float, float], uav: VehicleProfile,
                  params: CoverageParams, reserve_fraction: float = ENDURANCE_RESERVE_FRACTION) -> list[Legs]:
    """Cut ordered spray legs into sorties from ``launch_enu`` and back (list of (start, end) pieces each).

    Each sortie carries at most ``uav.payload_kg`` of product (``params.application_rate_kg_per_ha``
    over the sprayed strips) and flies within ``uav.endurance_s`` less ``reserve_fraction``
    and the climb/descent, bounded as if it stopped at every corner (so the real time is lower).
    """
    rate = params.application_rate_kg_per_ha
    if not (math.isfinite(rate) and rate >= 0):
        raise InputError(f"application rate {rate!r} kg/ha is not a number >= 0; give the product dose per hectare")
    if not (uav.cruise_speed_mps > 0 and uav.accel_mps2 > 0 and uav.payload_kg > 0):
        raise InputError(f"{uav.vehicle_id}: cruise speed {uav.cruise_speed_mps} m/s, acceleration "
                         f"{uav.accel_mps2} m/s2 and payload {uav.payload_kg} kg must all be > 0; fix the UAV profile")
    budget_s = flight_budget_s(uav, params.spray_height_m, reserve_fraction)
    if budget_s <= 0:
        raise PlanningError(f"{uav.vehicle_id}: endurance {uav.endurance_s:.0f} s leaves no flight time after "
                            "the reserve and the climb; lower the spray height or the reserve")
    launch = (float(launch_enu[0]), float(launch_enu[1]))
    builder = _SortieBuilder(launch, uav, budget_s, uav.payload_kg, product_kg_per_m(params))
    for a, b in zip(np.asarray(starts, float).tolist(), np.asarray(ends, float).tolist()):
        builder.add(tuple(a), tuple(b))
    builder.close()
    return builder.sorties


def _sortie_waypoints(pieces: Legs, altitude_m: float) -> list[Waypoint]:
    """Start (sprayer on) and end (sprayer off) of every piece; a piece starting where the last ended continues it."""
    wps: list[Waypoint] = []
    for a, b in pieces:
        if wps and math.isclose(wps[-1].east_m, a[0]) and math.isclose(wps[-1].north_m, a[1]):
            wps[-1] = replace(wps[-1], spray_on=True)
        else:
            wps.append(Waypoint(float(a[0]), float(a[1]), altitude_m, spray_on=True))
        wps.append(Waypoint(float(b[0]), float(b[1]), altitude_m, spray_on=False))
    return wps


def _sortie(pieces: Legs, waypoints: list[Waypoint], uav: VehicleProfile, params: CoverageParams,
            duration_s: float, length_m: float) -> Sortie:
    sprayed_m = sum(math.dist(a, b) for a, b in pieces)
    return Sortie(waypoints=tuple(waypoints), product_kg=product_kg_per_m(params) * sprayed_m,
                  duration_s=duration_s + vertical_time_s(uav, params.spray_height_m), length_m=length_m)


def _per_sortie(values: np.ndarray, wp_counts: np.ndarray) -> np.ndarray:
    """Sum per sortie of per-leg values of the whole flight launch -> sortie -> launch -> ..."""
    return np.add.reduceat(values, np.concatenate([[0], np.cumsum(wp_counts + 1)[:-1]]))


def _flight_path(waypoints: Sequence[Sequence[Waypoint]], launch: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Whole flight launch -> sortie 1 -> launch -> ... and the sprayer state per leg."""
    home = (float(launch[0]), float(launch[1]))
    xy: list[tuple[float, float]] = [home]
    spray: list[bool] = []
    for wps in waypoints:
        xy.extend((w.east_m, w.north_m) for w in wps)
        xy.append(home)
        spray.extend([False] + [w.spray_on for w in wps])
    return np.array(xy), np.asarray(spray, bool)


def _legs_3d(pieces: Legs, altitude_m: float) -> tuple[LineString, ...]:
    """Every sprayed piece as a 3-D LineString at the spray height."""
    if not pieces:
        return ()
    xy = np.array([[a, b] for a, b in pieces])
    return tuple(shapely.linestrings(np.concatenate([xy, np.full((len(xy), 2, 1), altitude_m)], axis=2)))


def sortie_pieces(legs: SprayLegs, uav: VehicleProfile, params: CoverageParams, launch_enu: tuple[float, float],
                  reserve_fraction: float = ENDURANCE_RESERVE_FRACTION) -> tuple[list[Legs], float]:
    """Legs cut into sorties (:func:`split_sorties`) and the total flight time of those sorties.

    The time includes every climb and descent, not the refills on deck.
    """
    pieces = split_sorties(legs.starts, legs.ends, launch_enu, uav, params, reserve_fraction)
    launch = (float(launch_enu[0]), float(launch_enu[1]))
    path = np.array([launch] + [pt for p in pieces for pt in [*(q for piece in p for q in piece), launch]])
    time_s = float(leg_times_s(path, uav.cruise_speed_mps, uav.accel_mps2).sum())
    return pieces, time_s + len(pieces) * vertical_time_s(uav, params.spray_height_m)


def plan_from_legs(oil: BaseGeometry, legs: SprayLegs, uav: VehicleProfile, params: CoverageParams,
                   launch_enu: tuple[float, float], reserve_fraction: float = ENDURANCE_RESERVE_FRACTION,
                   pieces: list[Legs] | None = None) -> CoveragePlan:
    """A CoveragePlan from ordered :class:`~groundstation.planning.coverage.SprayLegs`: sorties, swaths, metrics.

    ``pieces`` may pass the sorties already cut by :func:`sortie_pieces`.
    """
    from groundstation.planning.coverage import swath_union

    launch = np.asarray(launch_enu, float)
    if pieces is None:
        pieces = split_sorties(legs.starts, legs.ends, launch_enu, uav, params, reserve_fraction)
    wps = [_sortie_waypoints(p, params.spray_height_m) for p in pieces]
    path_xy, spray_on = _flight_path(wps, launch)
    counts = np.array([len(w) for w in wps])
    durations = _per_sortie(leg_times_s(path_xy, uav.cruise_speed_mps, uav.accel_mps2), counts) if wps else []
    lengths = _per_sortie(leg_lengths_m(path_xy), counts) if wps else []
    sorties = tuple(_sortie(p, w, uav, params, float(t), float(d))
                    for p, w, t, d in zip(pieces, wps, durations, lengths))
    flat = [piece for p in pieces for piece in p]
    flat_xy = np.array([piece for p in pieces for piece in p], float).reshape(-1, 2, 2)
    sortie_of = np.repeat(np.arange(len(pieces)), [len(p) for p in pieces])
    strip_polys = spray_footprints(flat_xy[:, 0], flat_xy[:, 1], params.swath_m,
                                   linked=sortie_of[1:] == sortie_of[:-1])  # no turn across a trip home
    # the fast union of the legs' footprints, unless a sortie may end at a sprayed turn (then the turn is not sprayed)
    sprayed = (sprayed_union(strip_polys) if len(pieces) > 1 and legs.has_joints()
               else swath_union(legs, params.swath_m))
    metrics = coverage_metrics(oil, strip_polys, path_xy, spray_on, uav,
                               climb_m=2.0 * params.spray_height_m * len(sorties), sprayed=sprayed)
    metrics.update(sorties=len(sorties), product_kg=float(sum(s.product_kg for s in sorties)),
                   spray_legs=len(flat), sweep_angle_deg=float(legs.sweep_angle_deg),
                   endurance_reserve_fraction=reserve_fraction)
    alt = params.spray_height_m
    return CoveragePlan(
        vehicle_id=uav.vehicle_id, method=params.method, swath_width_m=params.swath_m,
        sweep_angle_deg=float(legs.sweep_angle_deg), sorties=sorties,
        spray_legs=_legs_3d(flat, alt),
        swaths=as_multipolygon(sprayed) if flat else MultiPolygon(),
        path=LineString(path_xy) if len(path_xy) > 1 else LineString(),
        metrics=metrics)


# ------------------------------------------------------------------ several UAVs

def _band_work(spill: Spill, params: CoverageParams, angle_deg: float) -> tuple[np.ndarray, np.ndarray]:
    """Band edges (sweep frame y) and the work (spray length + one hop) per band at ``angle_deg``.

    Boustrophedon bands are centred on the slick; the layers' grid starts at its lowest point.
    """
    from groundstation.planning.coverage import _band_edges, _rotation, band_legs

    y = (shapely.get_coordinates(spill.geometry) @ _rotation(angle_deg))[:, 1]
    origin = float(y.min()) if params.method == "layers" else None
    edges = _band_edges(float(y.min()), float(y.max()), params.swath_m, origin)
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
    from groundstation.planning.coverage import _rotation

    xy = shapely.get_coordinates(spill.geometry) @ _rotation(angle_deg)
    x0, x1 = xy[:, 0].min() - 1.0, xy[:, 0].max() + 1.0
    box = np.array([[x0, y_lo], [x1, y_lo], [x1, y_hi], [x0, y_hi]]) @ _rotation(angle_deg).T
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
    order of the launch points across the sweep so that the UAVs do not cross.
    """
    from groundstation.planning.coverage import _rotation, boustrophedon_legs, plan_coverage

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
    across = (np.asarray(launches_enu, float) @ _rotation(angle))[:, 1]
    order = np.argsort(across, kind="stable")
    cuts = _cut_bands(work, np.array([uavs[i].cruise_speed_mps for i in order]))
    fixed = replace(params, sweep_angle_deg=angle)
    plans: dict[int, CoveragePlan] = {}
    for rank, i in enumerate(order):
        lo, hi = cuts[rank], cuts[rank + 1]
        part = _part(spill, angle, edges[lo], edges[hi], rank) if hi > lo else None
        if part is None or part.geometry.area <= 0:
            plans[int(i)] = _idle_plan(uavs[i], params, angle)
        elif params.method == "layers":  # the part's layers start on its cut, a layer edge of the whole
            plans[int(i)] = plan_coverage(part, uavs[i], fixed, launches_enu[i])
        else:
            legs = boustrophedon_legs(part.geometry, params.swath_m, launches_enu[i], uavs[i], params.lead_m,
                                      angle, band_origin_m=float(edges[0]))
            plans[int(i)] = plan_from_legs(part.geometry, legs, uavs[i], fixed, launches_enu[i])
    return tuple(plans[i] for i in range(len(uavs)))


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
    work = simplified(spill, simplify_m)
    uav_plans = plan_uav_team(work, uavs, coverage, uav_launches_enu)
    asv_plans: tuple[Any, ...] = ()
    if asvs:
        from groundstation.planning.contour import plan_asv_team

        asv_plans = tuple(plan_asv_team(work, asvs, border, asv_starts_enu))
    return Plan(spill=spill, uav=uav_plans, asv=asv_plans,
                params={"coverage": asdict(coverage), "border": asdict(border),
                        "uav_launches_enu": [list(map(float, p)) for p in uav_launches_enu],
                        "asv_starts_enu": [list(map(float, p)) for p in asv_starts_enu],
                        "simplify_m": simplify_m or 0.0})


__all__ = ["split_sorties", "plan_from_legs", "sortie_pieces", "plan_uav_team", "plan_operation", "simplified", "product_kg_per_m",
           "flight_budget_s", "ENDURANCE_RESERVE_FRACTION"]
