"""The coverage-target mode (pure): band grids shifted and thinned, ordered, trimmed down to the target.

The candidates of :func:`target_candidates` join the full-coverage ones of :mod:`.boustrophedon`.
"""

from __future__ import annotations

import numpy as np
from shapely.geometry import MultiPolygon

from groundstation.model import VehicleProfile
from groundstation.planning.coverage.angle import (EXTRA_CANDIDATE_MAX_LEGS, REFINE_STEP_DEG, best_sweep_angle_deg,
                                                   distinct_angles, min_width_angle_deg)
from groundstation.planning.coverage.legs import SprayLegs
from groundstation.planning.coverage.objectives import Objective, tour_cost
from groundstation.planning.coverage.routing import order_legs
from groundstation.planning.coverage.swaths import band_legs
from groundstation.planning.coverage.trim import trim_legs
from groundstation.planning.coverage.turns import covered_fraction, sprayable_turns, with_leads, with_turns


#: Coverage-target mode: angles taken from each of its two rankings, and the band-grid
#: positions tried (0: first band edge on the extent's lower side, 0.5 centred, 1 upper side).
TARGET_ANGLES = 2
TARGET_PHASES = (0.0, 0.5, 1.0)
#: Sprayed turns: the grids trimmed again with the sprayer on through the turns at the tips.
TURN_CANDIDATES = 3


def _with_sprayed_turns(geom: MultiPolygon, legs: SprayLegs, swath_width_m: float, lead: float,
                        coverage_target: float) -> SprayLegs | None:
    """Trim ordered (untrimmed) legs keeping the sprayer on through the turns at the slick's tips.

    The trimming counts the turn disks (:func:`trim_legs` with ``turns``) and each result is
    measured exactly (strips of the legs and of the sprayed transits, turn wedges). Returns the
    legs with their sprayed transits, or None when no grid reaches the target this way.
    """
    turns = sprayable_turns(geom, legs, swath_width_m)
    if not turns.any():
        return None

    def flown(trimmed: SprayLegs) -> SprayLegs:
        return with_turns(with_leads(trimmed, lead, turns), turns)

    trimmed, fraction = trim_legs(geom, legs, swath_width_m, coverage_target, turns=turns,
                                  measure=lambda t: covered_fraction(geom, flown(t), swath_width_m))
    return flown(trimmed) if fraction >= coverage_target else None


def target_candidates(geom: MultiPolygon, swath_width_m: float, lead: float, launch: np.ndarray,
                      profile: VehicleProfile, sweep_angle_deg: float | None, objective: Objective,
                      coverage_target: float, spray_turns: bool = True) -> list[tuple[float, SprayLegs]]:
    """(cost, ordered legs) of the coverage-target mode: legs trimmed down to ``coverage_target``.

    Angles: along the long side of the minimum rotated rectangle (the fewest bands), the
    best of the usual ranking and the :data:`TARGET_ANGLES` best of a ranking on legs
    measured over the central quarter of each band (closer to trimmed legs). For each, the band grid is
    placed in :data:`TARGET_PHASES` positions, with the fewest bands covering the
    extent and with one band less (its uncovered slivers count against the target);
    each grid's legs are ordered, then trimmed (:func:`trim_legs`) on the exact outline,
    then given their lead. With ``spray_turns`` the :data:`TURN_CANDIDATES` best grids are
    trimmed again with the sprayer kept on through the turns at the slick's tips
    (:func:`_with_sprayed_turns`). Grids that cannot reach the target are dropped; if none
    can, the full-coverage grid is kept.
    """
    if sweep_angle_deg is not None:
        angles = [float(sweep_angle_deg)]
    else:
        trimmed = best_sweep_angle_deg(geom, swath_width_m, 0.0, launch, profile, objective,
                                       keep=TARGET_ANGLES, tip_fraction=0.25)
        full = best_sweep_angle_deg(geom, swath_width_m, 0.0, launch, profile, objective, keep=1)
        angles = distinct_angles(np.array([min_width_angle_deg(geom), *trimmed, *full]), TARGET_ANGLES + 2,
                                 REFINE_STEP_DEG / 2)
    out: list[tuple[float, SprayLegs]] = []
    fallback: list[tuple[float, SprayLegs]] = []
    untrimmed: list[tuple[float, SprayLegs]] = []
    for i, angle in enumerate(angles):
        for fewer in (0, 1):
            for phase in TARGET_PHASES:
                band, s, e = band_legs(geom, angle, swath_width_m, 0.0, fewer=fewer, phase=phase)
                if len(band) > EXTRA_CANDIDATE_MAX_LEGS and (i > 0 or phase != 0.5):
                    continue  # a big slick: one angle, centred grids only
                a, b, _ = order_legs(band, s, e, angle, launch, profile, objective)
                ordered = SprayLegs(a, b, angle % 180.0)
                legs, covered = trim_legs(geom, ordered, swath_width_m, coverage_target)
                legs = with_leads(legs, lead)
                cost = tour_cost(legs.starts, legs.ends, launch, profile, objective)
                if covered >= coverage_target:
                    out.append((cost, legs))
                    untrimmed.append((cost, ordered))
                elif fewer == 0 and phase == 0.5:
                    fallback.append((cost, legs))
    if spray_turns:  # the best few grids again, the sprayer on through the turns at the tips
        for _, ordered in sorted(untrimmed, key=lambda c: c[0])[:TURN_CANDIDATES]:
            legs = _with_sprayed_turns(geom, ordered, swath_width_m, lead, coverage_target)
            if legs is not None:
                out.append((tour_cost(legs.starts, legs.ends, launch, profile, objective), legs))
    return out or fallback
