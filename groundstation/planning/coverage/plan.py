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
                                                     sortie_pieces, split_sorties, vertical_time_s)
from groundstation.planning.coverage.swaths import swath_union
from groundstation.planning.metrics import (as_multipolygon, coverage_metrics, leg_lengths_m, leg_times_s,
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


def plan_from_legs(oil: BaseGeometry, legs: SprayLegs, uav: VehicleProfile, params: CoverageParams,
                   launch_enu: tuple[float, float], reserve_fraction: float = ENDURANCE_RESERVE_FRACTION,
                   pieces: list[Legs] | None = None) -> CoveragePlan:
    """A CoveragePlan from ordered :class:`~groundstation.planning.coverage.SprayLegs`: sorties, swaths, metrics.

    ``pieces`` may pass the sorties already cut by :func:`sortie_pieces`.
    """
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
    timed = [(sortie_pieces(legs, uav, params, launch_enu), legs) for _, legs in candidates]
    (pieces, _), legs = min(timed, key=lambda c: c[0][1])
    return plan_from_legs(spill.geometry, legs, uav, params, launch_enu, pieces=pieces)
