"""One UAV's coverage plan (pure): ordered legs -> sorties, waypoints, footprint and metrics.

:func:`plan_coverage` picks the method and, of the boustrophedon's candidates, the one whose sorties fly fastest.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import replace

import numpy as np
import shapely
from shapely.geometry import LineString, MultiPolygon
from shapely.geometry.base import BaseGeometry

from groundstation.errors import InputError
from groundstation.model import CoveragePlan, CoverageParams, Sortie, Spill, VehicleProfile, Waypoint
from groundstation.planning.coverage.boustrophedon import boustrophedon_candidates
from groundstation.planning.coverage.layers import layers_legs
from groundstation.planning.coverage.legs import SprayLegs
from groundstation.planning.coverage.sorties import (ENDURANCE_RESERVE_FRACTION, Legs, product_kg_per_m,
                                                     sortie_pieces, vertical_time_s)
from groundstation.planning.coverage.swaths import swath_union
from groundstation.planning.flight_times import flight_times_s
from groundstation.planning.metrics import (as_multipolygon, coverage_metrics, leg_lengths_m,
                                            spray_footprints, sprayed_union)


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
            duration_s: float, length_m: float, launch: tuple[float, float] | None) -> Sortie:
    sprayed_m = sum(math.dist(a, b) for a, b in pieces)
    return Sortie(waypoints=tuple(waypoints), product_kg=product_kg_per_m(params) * sprayed_m,
                  duration_s=duration_s + vertical_time_s(uav, params.spray_height_m), length_m=length_m,
                  launch_enu=launch)


def _flight_path(waypoints: Sequence[Sequence[Waypoint]], launches: Sequence[tuple[float, float]],
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Whole flight launch -> sortie 1 -> launch -> ... and the sprayer state per leg.

    Where the launch moves between sorties (a vessel), the move is one more leg, not sprayed.
    """
    xy: list[tuple[float, float]] = []
    spray: list[bool] = []
    for wps, home in zip(waypoints, launches):
        if xy and xy[-1] != home:
            xy.append(home)
            spray.append(False)
        elif not xy:
            xy.append(home)
        xy.extend((w.east_m, w.north_m) for w in wps)
        xy.append(home)
        spray.extend([False] + [w.spray_on for w in wps])
    return np.array(xy, float).reshape(-1, 2), np.asarray(spray, bool)


def _sortie_figures(wps: Sequence[Sequence[Waypoint]], launches: Sequence[tuple[float, float]],
                    uav: VehicleProfile) -> tuple[list[float], list[float]]:
    """Each sortie's flight time (no climb) and length, launch -> waypoints -> launch."""
    flights = [np.array([home, *((p.east_m, p.north_m) for p in w), home], float) for w, home in zip(wps, launches)]
    times = flight_times_s(flights, uav.cruise_speed_mps, uav.accel_mps2).tolist()
    return times, [float(leg_lengths_m(xy).sum()) for xy in flights]


def _launch_metrics(launch: tuple[float, float], launches: Sequence[tuple[float, float]], oil: BaseGeometry,
                    ) -> dict[str, object]:
    """How the sorties launch: ``fixed``, or from a vessel (its stations, its straight-line moves, those in the oil)."""
    moved = [p for p in launches if p != launch]
    if not moved:
        return {"launch": "fixed"}
    stations = [launch, *launches]
    hops = [math.dist(a, b) for a, b in zip(stations, stations[1:])]
    distinct = {tuple(round(c, 3) for c in p) for p in launches}
    in_oil = int(sum(shapely.contains_xy(oil, *p) for p in distinct))
    return {"launch": "vessel", "vessel_stations": len(distinct), "vessel_moves": int(sum(h > 0 for h in hops)),
            "vessel_transit_m": float(sum(hops)), "vessel_stations_in_oil": in_oil}


def _legs_3d(pieces: Legs, altitude_m: float) -> tuple[LineString, ...]:
    """Every sprayed piece as a 3-D LineString at the spray height."""
    if not pieces:
        return ()
    xy = np.array([[a, b] for a, b in pieces])
    return tuple(shapely.linestrings(np.concatenate([xy, np.full((len(xy), 2, 1), altitude_m)], axis=2)))


def plan_from_legs(oil: BaseGeometry, legs: SprayLegs, uav: VehicleProfile, params: CoverageParams,
                   launch_enu: tuple[float, float], reserve_fraction: float = ENDURANCE_RESERVE_FRACTION,
                   pieces: list[Legs] | None = None,
                   launches: Sequence[tuple[float, float]] | None = None) -> CoveragePlan:
    """A CoveragePlan from ordered :class:`~groundstation.planning.coverage.SprayLegs`: sorties, swaths, metrics.

    ``pieces`` (and their ``launches``) may pass the sorties already cut by :func:`sortie_pieces`.
    """
    launch = (float(launch_enu[0]), float(launch_enu[1]))
    if pieces is None:
        pieces, launches, _ = sortie_pieces(legs, uav, params, launch, reserve_fraction, oil)
    elif launches is None:
        launches = [launch] * len(pieces)
    wps = [_sortie_waypoints(p, params.spray_height_m) for p in pieces]
    path_xy, spray_on = _flight_path(wps, launches)
    durations, lengths = _sortie_figures(wps, launches, uav)
    sorties = tuple(_sortie(p, w, uav, params, t, d, None if home == launch else home)
                    for p, w, t, d, home in zip(pieces, wps, durations, lengths, launches))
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
                   endurance_reserve_fraction=reserve_fraction, **_launch_metrics(launch, launches, oil))
    if sorties:  # each sortie from rest to rest at its launch (the UAV lands between); a vessel's moves not flown
        metrics.update(mission_time_s=float(sum(s.duration_s for s in sorties)),
                       path_length_m=float(sum(s.length_m for s in sorties)))
    alt = params.spray_height_m
    return CoveragePlan(
        vehicle_id=uav.vehicle_id, method=params.method, swath_width_m=params.swath_m,
        sweep_angle_deg=float(legs.sweep_angle_deg), sorties=sorties,
        spray_legs=_legs_3d(flat, alt),
        swaths=as_multipolygon(sprayed) if flat else MultiPolygon(),
        path=LineString(path_xy) if len(path_xy) > 1 else LineString(),
        metrics=metrics)


def plan_coverage(spill: Spill, uav: VehicleProfile, params: CoverageParams,
                  launch_enu: tuple[float, float]) -> CoveragePlan:
    """Plan one UAV's spray coverage of the whole spill, split into sorties (:mod:`.sorties`).

    Boustrophedon: of the candidate angles, the one whose sorties fly in the least time.
    """
    swath = params.swath_m
    if params.method == "layers":
        return plan_from_legs(spill.geometry, layers_legs(spill.geometry, swath), uav, params, launch_enu)
    if params.method != "boustrophedon":
        raise InputError(f"unknown UAV coverage method {params.method!r}; use 'layers' or 'boustrophedon'")
    candidates = boustrophedon_candidates(spill.geometry, swath, launch_enu, uav, params.lead_m,
                                          params.sweep_angle_deg,
                                          coverage_target=params.coverage_target)
    timed = [(sortie_pieces(legs, uav, params, launch_enu, oil=spill.geometry), legs) for _, legs in candidates]
    (pieces, launches, _), legs = min(timed, key=lambda c: c[0][2])
    return plan_from_legs(spill.geometry, legs, uav, params, launch_enu, pieces=pieces, launches=launches)
