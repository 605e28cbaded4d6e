"""Leg ends (pure): lead-in and lead-out, and turns at the slick's tips flown with the sprayer on."""

from __future__ import annotations

import numpy as np
import shapely
from shapely.geometry.base import BaseGeometry

from groundstation.planning.coverage.legs import SprayLegs
from groundstation.planning.coverage.swaths import swath_union, sweep_rotation
from groundstation.planning.metrics import covered_area_m2


def with_leads(legs: SprayLegs, lead_m: float, turns: np.ndarray | None = None) -> SprayLegs:
    """The legs lengthened by ``lead_m`` at both ends (the lead-in and lead-out), except at the
    ends joined by a sprayed transit (``turns``, one flag per transit): the sprayer stays on there."""
    if lead_m == 0.0 or len(legs) == 0:
        return legs
    d = legs.ends - legs.starts
    unit = d / np.maximum(np.hypot(*d.T), 1e-12)[:, None]
    lead_in = np.full(len(legs), float(lead_m))
    lead_out = lead_in.copy()
    if turns is not None:
        lead_out[:-1][turns] = 0.0
        lead_in[1:][turns] = 0.0
    return SprayLegs(legs.starts - lead_in[:, None] * unit, legs.ends + lead_out[:, None] * unit,
                     legs.sweep_angle_deg)


def sprayable_turns(geometry: BaseGeometry, legs: SprayLegs, swath_width_m: float) -> np.ndarray:
    """Transits (one flag each, flight order) the sprayer may stay on along: between legs of
    adjacent bands, the transit nowhere farther than L/2 from oil (a turn at a tip of the
    slick, not a hop across a hole, a bay or open water)."""
    if len(legs) < 2:
        return np.zeros(0, bool)
    rot = sweep_rotation(legs.sweep_angle_deg)
    y = (legs.starts @ rot)[:, 1]
    dy = np.abs(np.diff(y))
    adjacent = (dy > 0.5 * swath_width_m) & (dy < (1.0 + 1e-6) * swath_width_m)
    near = shapely.buffer(geometry, swath_width_m / 2.0 + 1e-6)
    shapely.prepare(near)
    hops = shapely.linestrings(np.stack([legs.ends[:-1], legs.starts[1:]], axis=1))
    return adjacent & shapely.covers(near, hops)


def with_turns(legs: SprayLegs, turns: np.ndarray) -> SprayLegs:
    """The legs with every flagged transit made a spray leg of its own (the sprayer stays on from
    one leg through the transit into the next; the mission then switches it only at the ends)."""
    turns = np.asarray(turns, bool)
    if not turns.any():
        return legs
    starts, ends = [legs.starts[:1]], [legs.ends[:1]]
    for i in range(1, len(legs)):
        if turns[i - 1]:
            starts.append(legs.ends[i - 1 : i])
            ends.append(legs.starts[i : i + 1])
        starts.append(legs.starts[i : i + 1])
        ends.append(legs.ends[i : i + 1])
    return SprayLegs(np.concatenate(starts), np.concatenate(ends), legs.sweep_angle_deg)


def covered_fraction(geometry: BaseGeometry, legs: SprayLegs, swath_width_m: float) -> float:
    """Fraction of the oil under the legs' footprints (strips and turn wedges, :func:`swath_union`)."""
    return covered_area_m2(geometry, swath_union(legs, swath_width_m)) / float(geometry.area)
