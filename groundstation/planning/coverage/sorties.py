"""Sorties (pure): ordered spray legs cut into flights from the launch point and back, within payload and endurance.

A leg is split mid-way when the payload or the endurance (less a reserve) runs out on it; the next sortie
resumes at that point. With :attr:`~groundstation.model.CoverageParams.launch` ``vessel`` each sortie
launches from a support vessel's station near its work (:func:`vessel_stations`), so a slick of any
size is within reach.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import shapely
from shapely.geometry import Point as ShapelyPoint
from shapely.geometry.base import BaseGeometry

from groundstation.errors import InputError, PlanningError, UnreachableError
from groundstation.model import CoverageParams, VehicleProfile
from groundstation.planning import progress
from groundstation.planning.coverage.legs import SprayLegs
from groundstation.planning.flight_times import flight_times_s


#: Fraction of the endurance kept in reserve on every sortie.
ENDURANCE_RESERVE_FRACTION = 0.2
#: Pieces of a split leg shorter than this are not flown on their own (m).
MIN_PIECE_M = 0.5
#: The support vessel moves to launch a sortie when that brings the launch this much closer to its work (m).
VESSEL_MOVE_GAIN_M = 500.0
#: Most sorties one UAV's plan may hold: above it the plan is refused before any work (the sortie files, the
#: figure and the service's records grow with it; a slick that big is planned in parts or by more UAVs).
MAX_SORTIES_PER_UAV = 10_000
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
                 kg_per_m: float, station: Callable[[Point], Point] | None = None) -> None:
        self.launch, self.uav, self.budget_s = launch, uav, budget_s
        self.payload_kg, self.kg_per_m = payload_kg, kg_per_m
        #: where a sortie whose work starts at a point launches (a vessel's station); None = always ``launch``
        self.station = station
        #: every leg (starts, ends), the spray height and the reserve: what :func:`_way_out` needs for a refusal
        self.context: tuple[np.ndarray, np.ndarray, float, float] = (np.zeros((0, 2)), np.zeros((0, 2)), 0.0, 0.0)
        self.sorties: list[Legs] = []
        self.launches: list[Point] = []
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

    def _open(self, a: Point, b: Point) -> None:
        """Launch a fresh sortie whose work starts with a->b: from where the vessel is, unless its station for a
        is more than :data:`VESSEL_MOVE_GAIN_M` closer to a; from a itself (into the oil) where neither reaches.
        Nothing without a station or once the sortie has work."""
        if self.station is None or self.pieces:
            return
        here, there = self.launch, self.station(a)
        order = [here, there] if math.dist(here, a) <= math.dist(there, a) + VESSEL_MOVE_GAIN_M else [there, here]
        for spot in (*order, a):
            self.launch = self.pos = spot
            if self.fits(a, b) or self.largest_fraction(a, b) * math.dist(a, b) >= MIN_PIECE_M:
                return

    def add(self, a: Point, b: Point) -> None:
        """Add leg a->b, closing sorties and splitting the leg as often as needed."""
        self._open(a, b)
        while not self.fits(a, b):
            f = self.largest_fraction(a, b)
            if f * math.dist(a, b) >= MIN_PIECE_M:
                cut = _along(a, b, f)
                self._take(a, cut)
                a = cut
            elif not self.pieces:
                raise self._unreachable(a)
            self.close()
            self._open(a, b)
        self._take(a, b)

    def _unreachable(self, a: Point) -> UnreachableError:
        needed_s, reach_m, centre, within_m = _way_out(self, *self.context)
        distance_m = math.dist(a, self.launch)
        where = (f", or launch closer: within {math.floor(within_m / 10) / 100:.2f} km of ({centre[0]:.0f}, "
                 f"{centre[1]:.0f}) m ENU" if within_m >= 10
                 else "; no launch closer to the slick reaches all of it at this endurance")
        return UnreachableError(
            f"the UAV cannot reach the slick at ({a[0]:.0f}, {a[1]:.0f}) m ENU, {distance_m / 1000:.2f} km from its "
            f"launch point, and come back within its endurance ({self.uav.endurance_s / 60:.0f} min, reserve "
            f"included): an endurance of {math.ceil(needed_s / 60 - 1e-9):.0f} min (same reserve and climb) "
            f"reaches the whole slick{where}",
            point_enu=(float(a[0]), float(a[1])), launch_enu=self.launch, distance_m=distance_m,
            endurance_s=self.uav.endurance_s, needed_endurance_s=needed_s, reach_m=reach_m, centre_enu=centre,
            centre_within_m=within_m)

    def _take(self, a: Point, b: Point) -> None:
        length = math.dist(a, b)
        self.used_s += self._t(math.dist(a, self.pos)) + self._t(length)
        self.used_kg += self.kg_per_m * length
        self.pieces.append((a, b))
        self.pos = b

    def close(self) -> None:
        if self.pieces:
            self.sorties.append(self.pieces)
            self.launches.append(self.launch)
            if len(self.sorties) % 50 == 0:
                progress.report(f"{self.uav.vehicle_id} sorties", len(self.sorties))
        self._new()


def _way_out(builder: _SortieBuilder, starts: np.ndarray, ends: np.ndarray, altitude_m: float,
             reserve_fraction: float) -> tuple[float, float, Point, float]:
    """What would work when a leg is out of reach, for :class:`~groundstation.errors.UnreachableError`:
    (``needed_endurance_s``, ``reach_m``, ``centre_enu``, ``centre_within_m``).

    ``needed_endurance_s`` lets a fresh sortie fly to the farthest leg end, spray a full payload (or the
    longest leg) from there and fly back, bounded as :meth:`_SortieBuilder._time_home_s` bounds it (stop
    at every corner, the way home at most the farthest distance plus that piece), so every leg gets a
    piece; same reserve fraction and climb. ``reach_m`` is how far from the launch point such a sortie
    gets within today's budget; ``centre_within_m`` how far from the legs' centre ``centre_enu`` a launch
    point may be for every leg end to be within that reach (< 0: no launch point reaches them all).
    """
    t = builder._t
    ends_xy = np.vstack([starts, ends])
    far_m = float(np.hypot(*(ends_xy - builder.launch).T).max())
    longest_m = float(np.hypot(*(ends - starts).T).max())
    piece_m = min(builder.payload_kg / builder.kg_per_m, longest_m) if builder.kg_per_m > 0 else longest_m
    needed_s = ((t(far_m) + t(piece_m) + t(far_m + piece_m) + vertical_time_s(builder.uav, altitude_m))
                / (1.0 - reserve_fraction))
    lo, hi = 0.0, builder.uav.cruise_speed_mps * builder.budget_s
    for _ in range(60):  # bisection: the reach is where the round trip with that piece just fits
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if t(mid) + t(piece_m) + t(mid + piece_m) <= builder.budget_s else (lo, mid)
    centre = (ends_xy.min(axis=0) + ends_xy.max(axis=0)) / 2.0
    return needed_s, lo, (float(centre[0]), float(centre[1])), lo - float(np.hypot(*(ends_xy - centre).T).max())


def check_work_size(oil_m2: float, uavs: list[VehicleProfile], params: CoverageParams) -> None:
    """Refuse, before any geometry, a slick whose product alone needs more than :data:`MAX_SORTIES_PER_UAV`
    sorties per UAV (each UAV's payload over the dose on the whole area), saying what it needs."""
    if not uavs or params.application_rate_kg_per_ha <= 0:
        return
    product_kg = oil_m2 / 10_000.0 * params.application_rate_kg_per_ha
    load_kg = sum(max(u.payload_kg, 0.0) for u in uavs)
    if load_kg <= 0:
        return
    rounds = product_kg / load_kg
    if rounds > MAX_SORTIES_PER_UAV:
        team = f"{len(uavs)} UAVs carrying {load_kg:g} kg a round" if len(uavs) > 1 else \
            f"a UAV carrying {load_kg:g} kg"
        raise PlanningError(
            f"the slick ({oil_m2 / 1e6:,.1f} km2) needs {product_kg / 1000:,.1f} t of product at "
            f"{params.application_rate_kg_per_ha:g} kg/ha: at least {math.ceil(rounds):,} sorties each for {team}, "
            f"more than the {MAX_SORTIES_PER_UAV:,} one UAV's plan holds; plan it in parts (e.g. one polygon of "
            f"the outline at a time) or with at least {math.ceil(rounds * len(uavs) / MAX_SORTIES_PER_UAV)} UAVs")


def vessel_stations(oil: BaseGeometry, margin_m: float) -> Callable[[Point], Point]:
    """Where a support vessel waits to launch a sortie whose work starts at a point: the nearest point
    ``margin_m`` from the oil (the point itself when it is already that far from the oil)."""
    zone = shapely.buffer(shapely.simplify(oil, 1.0), max(margin_m, 0.0), quad_segs=4)
    edge = zone.boundary
    shapely.prepare(zone)

    def station(a: Point) -> Point:
        p = ShapelyPoint(a)
        if not zone.contains(p):
            return a
        q = shapely.get_coordinates(shapely.shortest_line(edge, p))[0]
        return (float(q[0]), float(q[1]))

    return station


def split_sorties(starts: np.ndarray, ends: np.ndarray, launch_enu: tuple[float, float], uav: VehicleProfile,
                  params: CoverageParams, reserve_fraction: float = ENDURANCE_RESERVE_FRACTION) -> list[Legs]:
    """Cut ordered spray legs into sorties from ``launch_enu`` and back (list of (start, end) pieces each).

    Each sortie carries at most ``uav.payload_kg`` of product (``params.application_rate_kg_per_ha``
    over the sprayed strips) and flies within ``uav.endurance_s`` less ``reserve_fraction``
    and the climb/descent, bounded as if it stopped at every corner (so the real time is lower).
    Every sortie launches from ``launch_enu`` (see :func:`split_sorties_from` for a moving launch).
    """
    return split_sorties_from(starts, ends, launch_enu, uav, params, reserve_fraction)[0]


def split_sorties_from(starts: np.ndarray, ends: np.ndarray, launch_enu: tuple[float, float], uav: VehicleProfile,
                       params: CoverageParams, reserve_fraction: float = ENDURANCE_RESERVE_FRACTION,
                       station: Callable[[Point], Point] | None = None) -> tuple[list[Legs], list[Point]]:
    """:func:`split_sorties` and each sortie's launch point: ``launch_enu``, or with ``station`` (see
    :func:`vessel_stations`) the station for the point where the sortie's work starts."""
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
    starts, ends = np.asarray(starts, float).reshape(-1, 2), np.asarray(ends, float).reshape(-1, 2)
    builder = _SortieBuilder(launch, uav, budget_s, uav.payload_kg, product_kg_per_m(params), station)
    builder.context = (starts, ends, params.spray_height_m, reserve_fraction)
    for a, b in zip(starts.tolist(), ends.tolist()):
        builder.add(tuple(a), tuple(b))
    builder.close()
    return builder.sorties, builder.launches


def sortie_pieces(legs: SprayLegs, uav: VehicleProfile, params: CoverageParams, launch_enu: tuple[float, float],
                  reserve_fraction: float = ENDURANCE_RESERVE_FRACTION, oil: BaseGeometry | None = None,
                  ) -> tuple[list[Legs], list[Point], float]:
    """Legs cut into sorties, each sortie's launch point and the total flight time of those sorties.

    The launch follows ``params.launch``: ``fixed`` (every sortie from ``launch_enu``), ``vessel`` (from
    :func:`vessel_stations` of ``oil``), ``auto`` (fixed unless part of the slick is out of its reach).
    The time includes every climb and descent, not the refills on deck nor the vessel's moves.
    """
    launch = (float(launch_enu[0]), float(launch_enu[1]))
    mode = params.launch
    if mode not in ("fixed", "vessel", "auto"):
        raise InputError(f"unknown launch {mode!r}; use 'fixed', 'vessel' or 'auto'")
    station = vessel_stations(oil, params.vessel_margin_m) if mode == "vessel" and oil is not None else None
    try:
        pieces, launches = split_sorties_from(legs.starts, legs.ends, launch, uav, params, reserve_fraction, station)
    except UnreachableError:
        if mode != "auto" or oil is None:
            raise
        pieces, launches = split_sorties_from(legs.starts, legs.ends, launch, uav, params, reserve_fraction,
                                              vessel_stations(oil, params.vessel_margin_m))
    flights = [np.array([home, *(q for piece in p for q in piece), home], float) for p, home in zip(pieces, launches)]
    time_s = float(flight_times_s(flights, uav.cruise_speed_mps, uav.accel_mps2).sum())
    return pieces, launches, time_s + len(pieces) * vertical_time_s(uav, params.spray_height_m)
