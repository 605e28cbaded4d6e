"""Sweep-angle search (pure): a coarse fan and the hull edges ranked by snake cost, then refined.

In the boustrophedon, it picks the directions worth planning in full (ranked on :mod:`.swaths` bands
flown as :mod:`.routing`'s band snake).
"""

from __future__ import annotations

import math

import numpy as np
import shapely
from shapely.geometry.base import BaseGeometry

from groundstation.model import VehicleProfile
from groundstation.planning.coverage.objectives import (Objective, mission_time_objective, route_length_objective,
                                                        tour_cost)
from groundstation.planning.coverage.routing import within_band_reversal
from groundstation.planning.coverage.swaths import BandIntervals, batched_bands, boundary_edges, sweep_rotation
from groundstation.planning.metrics import leg_lengths_m, leg_times_s


#: Coarse sweep-angle step of the search, degrees; the best few are refined to REFINE_STEP_DEG.
COARSE_STEP_DEG = 10.0
REFINE_STEP_DEG = 1.0
#: Number of longest convex-hull edges whose directions join the search.
HULL_EDGES = 8
#: Best-ranked angles planned in full; beyond the first SNAKE_CANDIDATES only those where
#: more than CELL_SPLIT_FRACTION of the bands split into cells (the search's snake estimate is poor there).
SNAKE_CANDIDATES = 2
CELL_CANDIDATES = 6
CELL_SPLIT_FRACTION = 0.1
#: ... and only on slicks of at most this many legs (on bigger ones the sorties dominate the time).
EXTRA_CANDIDATE_MAX_LEGS = 300
#: The angle search uses at most about this many bands per angle (a wider swath on huge slicks).
SEARCH_MAX_BANDS = 200
#: Simplification tolerance of the search geometry, as a fraction of the swath.
SEARCH_SIMPLIFY_FRACTION = 0.1


def _candidate_angles_deg(geometry: BaseGeometry) -> np.ndarray:
    """A coarse fan of directions in [0, 180) plus the directions of the longest convex-hull edges."""
    hull = shapely.get_coordinates(shapely.convex_hull(geometry))
    d = np.diff(hull, axis=0)
    d = d[np.argsort(-np.hypot(*d.T))[:HULL_EDGES]]
    hull_deg = np.degrees(np.arctan2(d[:, 1], d[:, 0])) % 180.0
    return np.unique(np.round(np.concatenate([np.arange(0.0, 180.0, COARSE_STEP_DEG), hull_deg]), 3))


def _snake_costs(bands: BandIntervals, n_angles: int, angles_deg: np.ndarray, launch_xy: np.ndarray,
                 profile: VehicleProfile, objective: Objective) -> np.ndarray:
    """Cost of the plain band snake of every angle (launch transits left out): the search's estimate.

    Mission time and route length are evaluated for all angles in one vectorised pass
    (the vehicle rests between two angles' routes); another objective is called per angle.
    """
    key = bands.angle * (bands.band.max() + 2) + bands.band
    rank = np.cumsum(np.concatenate([[True], key[1:] != key[:-1]])) - 1
    visit = rank - rank[np.searchsorted(bands.angle, bands.angle, "left")]
    forward = visit % 2 == 0
    idx = within_band_reversal(key, forward)
    a = np.column_stack([np.where(forward, bands.lo[idx], bands.hi[idx]), bands.y[idx]])
    b = np.column_stack([np.where(forward, bands.hi[idx], bands.lo[idx]), bands.y[idx]])
    path = np.stack([a, b], 1).reshape(-1, 2)
    last = np.concatenate([bands.angle[1:] != bands.angle[:-1], [True]])  # last leg of its angle
    leg_angle = np.repeat(bands.angle, 2)[:-1]
    jump = np.zeros(len(path) - 1, bool)
    jump[2 * np.flatnonzero(last[:-1]) + 1] = True
    if objective is route_length_objective:
        per_leg = leg_lengths_m(path)
    elif objective is mission_time_objective:
        stops = np.zeros(len(path), bool)
        stops[2 * np.flatnonzero(last) + 1] = True
        stops[np.minimum(2 * np.flatnonzero(last) + 2, len(path) - 1)] = True
        per_leg = leg_times_s(path, profile.cruise_speed_mps, profile.accel_mps2, stops)
    else:
        return _costs_per_angle(a, b, bands.angle, n_angles, angles_deg, launch_xy, profile, objective)
    return np.bincount(leg_angle[~jump], weights=per_leg[~jump], minlength=n_angles)


def _costs_per_angle(a: np.ndarray, b: np.ndarray, angle: np.ndarray, n_angles: int, angles_deg: np.ndarray,
                     launch_xy: np.ndarray, profile: VehicleProfile, objective: Objective) -> np.ndarray:
    """A caller's objective on each angle's snake, back in ENU."""
    out = np.full(n_angles, np.inf)
    for k in range(n_angles):
        sel = angle == k
        rot = sweep_rotation(float(angles_deg[k]))
        out[k] = tour_cost(a[sel] @ rot.T, b[sel] @ rot.T, launch_xy, profile, objective)
    return out


def _search_geometry(geometry: BaseGeometry, tolerance_m: float) -> BaseGeometry:
    """The outline simplified for the angle search (fast Douglas-Peucker; topology-preserving if that breaks it)."""
    simple = shapely.simplify(geometry, tolerance_m, preserve_topology=False)
    if simple.is_empty or not simple.is_valid or simple.area < 0.9 * geometry.area:
        simple = shapely.simplify(geometry, tolerance_m)
    return geometry if simple.is_empty or not simple.is_valid else simple


def best_sweep_angle_deg(geometry: BaseGeometry, swath_width_m: float, lead_m: float, launch_xy: np.ndarray,
                         profile: VehicleProfile, objective: Objective = mission_time_objective,
                         keep: int = 2, tip_fraction: float = 1.0) -> list[float]:
    """The ``keep`` best sweep angles (at least half a coarse step apart) by snake cost: coarse fan +
    hull edges, then refined around the best two.

    Evaluated on the slick simplified by a tenth of the swath (the final legs use the exact
    outline); on slicks wider than :data:`SEARCH_MAX_BANDS` swaths, with a swath widened to
    that many bands (the ranking of angles, not the legs, comes from it). A ``tip_fraction``
    below 1 ranks the angles by legs measured over the central part of each band only
    (:func:`band_legs`): the estimate of the coverage-target mode, whose legs stop short.
    """
    minx, miny, maxx, maxy = geometry.bounds
    search_swath_m = max(swath_width_m, math.hypot(maxx - minx, maxy - miny) / SEARCH_MAX_BANDS)
    search = _search_geometry(geometry, SEARCH_SIMPLIFY_FRACTION * search_swath_m)
    p, q = boundary_edges(search)

    def costs(angles: np.ndarray) -> np.ndarray:
        bands = batched_bands(p, q, angles, search_swath_m, lead_m, tip_fraction)
        return _snake_costs(bands, len(angles), angles, launch_xy, profile, objective)

    coarse = _candidate_angles_deg(search)
    coarse_cost = costs(coarse)
    seeds = coarse[np.argsort(coarse_cost)[:2]]
    fine = np.unique(np.concatenate([s + np.arange(-COARSE_STEP_DEG / 2, COARSE_STEP_DEG / 2 + 1e-9,
                                                   REFINE_STEP_DEG) for s in seeds]) % 180.0)
    angles = np.concatenate([coarse, fine])
    ranked = angles[np.argsort(np.concatenate([coarse_cost, costs(fine)]))]
    return distinct_angles(ranked, keep, COARSE_STEP_DEG / 2)


def distinct_angles(ranked_deg: np.ndarray, keep: int, min_gap_deg: float) -> list[float]:
    """The first ``keep`` angles of a ranking that are at least ``min_gap_deg`` apart (mod 180)."""
    chosen: list[float] = []
    for a in ranked_deg:
        if all(abs((a - c + 90.0) % 180.0 - 90.0) >= min_gap_deg for c in chosen):
            chosen.append(float(a))
            if len(chosen) == keep:
                break
    return chosen


def min_width_angle_deg(geometry: BaseGeometry) -> float:
    """Direction of the long side of the minimum rotated rectangle: sweeping along it needs the fewest bands."""
    coords = shapely.get_coordinates(shapely.minimum_rotated_rectangle(geometry))
    d = np.diff(coords, axis=0)
    if len(d) == 0:
        return 0.0
    longest = d[int(np.argmax(np.hypot(*d.T)))]
    return float(np.degrees(np.arctan2(longest[1], longest[0])) % 180.0)
