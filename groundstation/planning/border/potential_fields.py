"""The thesis' potential-field methods I, II, III (pure): goals and obstacles, the run, its waypoints and plan.

The control laws themselves are :mod:`groundstation.planning.fields`; this module sets them up round a slick.
"""

from __future__ import annotations

import math
import time

import numpy as np
import shapely
from shapely.geometry import LineString, Polygon
from shapely.geometry.base import BaseGeometry
from shapely.geometry.polygon import orient

from groundstation.model import BorderParams, BorderPlan, Spill, VehicleProfile
from groundstation.planning import fields
from groundstation.planning.border.aim import aim_angles_deg, border_waypoints
from groundstation.planning.border.oil import OilIndex, oil_outline
from groundstation.planning.metrics import border_metrics, clearance_m


#: Contour points (the obstacles) are the slick's outer rings sampled every this many metres at most.
CONTOUR_SPACING_M = 2.0
#: Control period of the potential-field methods: one step = the ASV's top speed times this.
FIELD_PERIOD_S = 1.0
#: Step of the potential-field methods when no vehicle is given: ROAZ II's 5 m/s for 1 s.
FIELD_STEP_M = 5.0


def contour_points(outline: BaseGeometry, spacing_m: float, clockwise: bool = True) -> list[np.ndarray]:
    """Each outer ring resampled every <= ``spacing_m`` (the thesis' contour points), in travel order."""
    sign = -1.0 if clockwise else 1.0
    rings = []
    for part in shapely.get_parts(outline):
        ring = orient(Polygon(part.exterior), sign).exterior
        rings.append(np.asarray(shapely.segmentize(ring, spacing_m).coords)[:-1])
    return rings


def extreme_goals(points_xy: np.ndarray, centre_xy: np.ndarray, n_goals: int = 8,
                  clockwise: bool = True) -> np.ndarray:
    """Method I: the contour point farthest along each of ``n_goals`` directions, in travel order.

    Directions start north and step clockwise (counter-clockwise when ``clockwise`` is False).

    >>> pts = np.array([[0.0, 2.0], [-2.0, 0.0], [0.0, -2.0], [2.0, 0.0], [1.0, 1.0]])
    >>> extreme_goals(pts, np.zeros(2), 4).tolist()
    [[0.0, 2.0], [2.0, 0.0], [0.0, -2.0], [-2.0, 0.0]]
    """
    step = -2 * math.pi / n_goals if clockwise else 2 * math.pi / n_goals
    angles = math.pi / 2 + step * np.arange(n_goals)
    directions = np.column_stack([np.cos(angles), np.sin(angles)])
    reach = (points_xy - centre_xy) @ directions.T
    return points_xy[np.argmax(reach, axis=0)]


def normal_offset_points(ring_xy: np.ndarray, border_offset_m: float) -> np.ndarray:
    """Method III (eq. 4.6-4.10): each contour point moved kappa along the normal of the chord N-1 -> N+1.

    x = x_N + kappa * Dy, y = y_N - kappa * Dx with D = (P[N-1] - P[N+1]) / |P[N-1] - P[N+1]|;
    for a clockwise ring (ENU) this normal points out of the slick.

    >>> ring = np.array([[0.0, 0.0], [0.0, 1.0], [1.0, 1.0], [1.0, 0.0]])  # clockwise square
    >>> np.round(normal_offset_points(ring, 1.0), 3).tolist()[0]
    [-0.707, -0.707]
    """
    prev_xy, next_xy = np.roll(ring_xy, 1, axis=0), np.roll(ring_xy, -1, axis=0)
    chord = prev_xy - next_xy
    d = np.maximum(np.hypot(*chord.T), 1e-12)
    dx, dy = chord[:, 0] / d, chord[:, 1] / d
    return np.column_stack([ring_xy[:, 0] + border_offset_m * dy, ring_xy[:, 1] - border_offset_m * dx])


def _sequence_goals(rings: list[np.ndarray], border_offset_m: float, start_xy: tuple[float, float]) -> np.ndarray:
    """Method III's goals: each ring's offset points once round, rings nearest first.

    A ring is entered at its point nearest the vehicle; before leaving for the next ring the
    vehicle carries on round to the point nearest that ring (so the transit skirts the slick).
    """
    todo = [normal_offset_points(r, border_offset_m) for r in rings]
    here = np.asarray(start_xy, float)
    ring = _pop_nearest(todo, here)
    goals: list[np.ndarray] = []
    while ring is not None:
        ordered = np.roll(ring, -int(np.argmin(np.hypot(*(ring - here).T))), axis=0)
        goals.append(np.vstack([ordered, ordered[:1]]))
        nxt = _pop_nearest(todo, ordered)
        if nxt is not None:
            gap = np.hypot(*(ordered[:, None, :] - nxt[None, :, :]).T).T.min(axis=1)
            exit_i = int(np.argmin(gap))
            goals.append(ordered[1:exit_i + 1])
            here = ordered[exit_i]
        ring = nxt
    return np.vstack(goals)


def _pop_nearest(rings: list[np.ndarray], here_xy: np.ndarray) -> np.ndarray | None:
    """Remove and return the ring with the point nearest any of ``here_xy`` (None when none are left)."""
    if not rings:
        return None
    here = np.asarray(here_xy, float).reshape(-1, 2)
    gaps = [float(np.hypot(*(r[:, None, :] - here[None, :, :]).T).min()) for r in rings]
    return rings.pop(int(np.argmin(gaps)))


def field_schedule(method: str, outline: BaseGeometry, params: BorderParams, start_xy: tuple[float, float],
                   n_goals: int | None = None) -> tuple[fields.GoalSchedule, np.ndarray, float]:
    """The goal schedule of method I, II or III, the obstacle points and the attraction reach in metres."""
    rings = contour_points(outline, CONTOUR_SPACING_M, params.clockwise)
    obstacles = np.vstack(rings)
    centre = np.asarray(outline.centroid.coords[0])
    radius_m = float(np.hypot(*(obstacles - centre).T).mean())
    enclose = shapely.get_coordinates(shapely.point_on_surface(shapely.get_parts(outline)))
    if method == "I":
        goals = extreme_goals(obstacles, centre, params.n_goals if n_goals is None else n_goals, params.clockwise)
        return (fields.GoalSchedule("sector", goals, centre, clockwise=params.clockwise, enclose_xy=enclose),
                obstacles, radius_m)
    if method == "II":
        return (fields.GoalSchedule("fixed", centre[None, :], centre, clockwise=params.clockwise,
                                    tangential_force=params.tangential_force, enclose_xy=enclose),
                obstacles, radius_m)
    goals = _sequence_goals(rings, params.border_offset_m, start_xy)
    accept_m = 0.5 * params.border_offset_m
    return (fields.GoalSchedule("sequence", goals, centre, accept_m=accept_m, clockwise=params.clockwise),
            obstacles, 0.25 * accept_m)


def run_field_method(method: str, oil: BaseGeometry, params: BorderParams, start_xy: tuple[float, float],
                     step_m: float = FIELD_STEP_M, n_goals: int | None = None) -> fields.FieldRun:
    """Integrate method I, II or III from ``start_xy`` around the oil, ``step_m`` per control period.

    ``n_goals`` (method I) defaults to ``params.n_goals``.
    """
    outline = oil_outline(oil)
    schedule, obstacles, reach_m = field_schedule(method, outline, params, start_xy, n_goals)
    loop_m = sum(p.convex_hull.buffer(params.border_offset_m).length for p in rings_of(outline))
    approach_m = float(outline.distance(shapely.Point(start_xy)))
    max_steps = int(4 * (loop_m + approach_m) / step_m) + 1000
    reach_m = reach_m + (params.border_offset_m if method != "III" else 0.0)
    gains = fields.scaled_gains(CONTOUR_SPACING_M, params.border_offset_m, reach_m, step_m, max_steps)
    return fields.integrate(start_xy, obstacles, outline, schedule, gains)


def rings_of(outline: BaseGeometry) -> list[Polygon]:
    """The polygons of an outline."""
    return [p for p in shapely.get_parts(outline) if isinstance(p, Polygon)]


def thin_path(path_xy: np.ndarray, spacing_m: float) -> np.ndarray:
    """Points of a trajectory at least ``spacing_m`` apart: each the first point that far from the last kept.

    >>> thin_path(np.column_stack([np.arange(0.0, 100.0, 5.0), np.zeros(20)]), 30.0)[:, 0].tolist()
    [0.0, 30.0, 60.0, 90.0]
    """
    pts = np.asarray(path_xy, float)
    kept = [0]
    while True:
        dist = np.hypot(*(pts[kept[-1] + 1:] - pts[kept[-1]]).T)
        far = np.flatnonzero(dist >= spacing_m)
        if not len(far):
            return pts[kept]
        kept.append(kept[-1] + 1 + int(far[0]))


def _trajectory_metrics(oil: BaseGeometry, run: fields.FieldRun, border_offset_m: float) -> dict:
    """Distance travelled and clearance along a potential-field trajectory.

    Clearance is taken from the first point within 2 kappa of the oil on (the loop, not the
    approach); the exact minimum is over the whole trajectory.
    """
    clear = clearance_m(oil, run.path_xy)
    near = np.flatnonzero(clear <= 2.0 * border_offset_m)
    on_loop = clear[near[0]:] if len(near) else clear
    return {
        "distance_travelled_m": run.length_m,
        "path_clearance_min_m": float(shapely.distance(LineString(run.path_xy), oil)),
        "path_clearance_mean_m": float(on_loop.mean()),
        "steps": run.steps,
        "status": run.status.value,
    }


_STATUS_NOTE = {
    fields.FieldStatus.COMPLETED: "loop completed",
    fields.FieldStatus.STALLED: "stalled in a local minimum of the potential field",
    fields.FieldStatus.ENTERED_OIL: "entered the slick (the contour's repulsion did not hold it off)",
    fields.FieldStatus.STEP_LIMIT: "gave up after the step limit without closing the loop",
}


def plan_field(spill: Spill, asv: VehicleProfile, params: BorderParams,
               start_enu: tuple[float, float]) -> BorderPlan:
    """One ASV's plan by method I, II or III: the field run from ``start_enu``, thinned to waypoints."""
    t0 = time.perf_counter()
    run = run_field_method(params.method, spill.geometry, params, start_enu,
                           step_m=asv.max_speed_mps * FIELD_PERIOD_S)
    index = OilIndex.build(spill.geometry)
    completed = run.status is fields.FieldStatus.COMPLETED
    wps_xy = thin_path(run.path_xy, params.spacing_m)
    aims = aim_angles_deg(wps_xy, index, closed=completed) if len(wps_xy) else np.zeros(0)
    elapsed = time.perf_counter() - t0
    end_e, end_n = run.path_xy[-1]
    note = (f"method {params.method}: {_STATUS_NOTE[run.status]} after {run.length_m:.0f} m "
            f"({run.steps} steps), ending at E{end_e:.0f} N{end_n:.0f}")
    metrics = border_metrics(spill.geometry, wps_xy, params.border_offset_m, closed=False) \
        if len(wps_xy) >= 2 else {}
    path = LineString(run.path_xy)
    metrics.update(_trajectory_metrics(spill.geometry, run, params.border_offset_m))
    return BorderPlan(asv.vehicle_id, params.method, border_waypoints(wps_xy, aims), path, completed=completed,
                      stalled=run.status is fields.FieldStatus.STALLED,
                      entered_oil=run.status is fields.FieldStatus.ENTERED_OIL,
                      compute_time_s=elapsed, note=note, metrics=metrics)
