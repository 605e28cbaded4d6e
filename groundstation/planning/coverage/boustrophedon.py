"""The exact boustrophedon (pure): check, angle search, bands, ordering, optionally the coverage target.

Composes the stages :mod:`.angle`, :mod:`.swaths`, :mod:`.routing` and :mod:`.target`.
"""

from __future__ import annotations

import numpy as np
from shapely.geometry import LineString
from shapely.geometry.base import BaseGeometry

from groundstation.errors import InputError
from groundstation.model import STORK_I, VehicleProfile
from groundstation.planning.coverage.angle import (CELL_CANDIDATES, CELL_SPLIT_FRACTION, EXTRA_CANDIDATE_MAX_LEGS,
                                                   SNAKE_CANDIDATES, best_sweep_angle_deg)
from groundstation.planning.coverage.inputs import check_coverage_inputs
from groundstation.planning.coverage.legs import SprayLegs
from groundstation.planning.coverage.objectives import Objective, mission_time_objective
from groundstation.planning.coverage.routing import order_legs
from groundstation.planning.coverage.swaths import band_legs_many
from groundstation.planning.coverage.target import target_candidates


#: Default lead-in/lead-out at each leg end, as a fraction of the swath.
LEAD_FRACTION = 0.25


def boustrophedon_coverage(spill_geometry: BaseGeometry, swath_width_m: float, altitude_m: float,
                           launch_enu: tuple[float, float] = (0.0, 0.0), profile: VehicleProfile = STORK_I,
                           lead_m: float | None = None, sweep_angle_deg: float | None = None,
                           objective: Objective = mission_time_objective) -> list[LineString]:
    """Exact boustrophedon spray legs (3-D at ``altitude_m``) in flight order; see the module docstring."""
    return boustrophedon_legs(spill_geometry, swath_width_m, launch_enu, profile, lead_m,
                              sweep_angle_deg, objective).lines(altitude_m)


def boustrophedon_legs(spill_geometry: BaseGeometry, swath_width_m: float,
                       launch_enu: tuple[float, float] = (0.0, 0.0), profile: VehicleProfile = STORK_I,
                       lead_m: float | None = None, sweep_angle_deg: float | None = None,
                       objective: Objective = mission_time_objective,
                       band_origin_m: float | None = None, coverage_target: float = 1.0,
                       spray_turns: bool = True) -> SprayLegs:
    """:func:`boustrophedon_coverage` as :class:`SprayLegs`: the cheapest of the best angles, exact geometry.

    ``objective`` is the cost minimised (default mission time; :func:`route_length_objective`
    for route length as Fields2Cover reports it). ``band_origin_m`` aligns the bands to
    a band edge at that sweep-frame height (used to split a slick between UAVs).
    ``coverage_target`` < 1 lets the legs stop short of the extent down to that covered
    fraction of the oil (:func:`trim_legs`; not with ``band_origin_m``), the sprayer kept on
    through the turns at the tips unless ``spray_turns`` is False.
    """
    candidates = boustrophedon_candidates(spill_geometry, swath_width_m, launch_enu, profile, lead_m,
                                          sweep_angle_deg, objective, band_origin_m, coverage_target, spray_turns)
    return min(candidates, key=lambda c: c[0])[1]


def boustrophedon_candidates(spill_geometry: BaseGeometry, swath_width_m: float,
                             launch_enu: tuple[float, float] = (0.0, 0.0), profile: VehicleProfile = STORK_I,
                             lead_m: float | None = None, sweep_angle_deg: float | None = None,
                             objective: Objective = mission_time_objective,
                             band_origin_m: float | None = None,
                             coverage_target: float = 1.0, spray_turns: bool = True) -> list[tuple[float, SprayLegs]]:
    """(cost, ordered legs) at each of the best-ranked sweep angles (one when the angle is given).

    With ``coverage_target`` < 1, those of the coverage-target mode (:func:`target_candidates`) come
    first; the full-coverage ones follow (they meet any target), so the mode is never worse.
    """
    geom = check_coverage_inputs(spill_geometry, swath_width_m)
    lead = LEAD_FRACTION * swath_width_m if lead_m is None else float(lead_m)
    launch = np.asarray(launch_enu, dtype=float)
    if not (isinstance(coverage_target, (int, float)) and 0.0 < coverage_target <= 1.0):
        raise InputError(f"coverage target {coverage_target!r} is not a fraction in (0, 1]; give e.g. 0.995")
    target = (target_candidates(geom, swath_width_m, lead, launch, profile, sweep_angle_deg, objective,
                                float(coverage_target), spray_turns)
              if coverage_target < 1.0 and band_origin_m is None else [])
    angles = ([float(sweep_angle_deg)] if sweep_angle_deg is not None
              else best_sweep_angle_deg(geom, swath_width_m, lead, launch, profile, objective, keep=CELL_CANDIDATES))
    out: list[tuple[float, SprayLegs]] = []
    for i, (angle, (band, s, e)) in enumerate(zip(angles, band_legs_many(geom, list(angles), swath_width_m, lead,
                                                                         band_origin_m))):
        if i >= SNAKE_CANDIDATES and (len(band) > EXTRA_CANDIDATE_MAX_LEGS
                                      or len(band) < (1.0 + CELL_SPLIT_FRACTION) * len(np.unique(band))):
            continue  # a big slick, or (nearly) one leg per band: the snake ranking of the search holds
        a, b, cost = order_legs(band, s, e, angle, launch, profile, objective)
        out.append((cost, SprayLegs(a, b, angle % 180.0)))
    return target + out  # the full-coverage plans also meet any target
