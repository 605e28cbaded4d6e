"""The slick's drift, and missions that follow it. Pure functions.

An oil slick moves with the surface current plus a share of the wind (the classic 3 % rule of
thumb of spill response; the wind-driven part may be deflected to the right in
the northern hemisphere). Over a sortie this adds up: 0.2 m/s for a 10-minute coverage is 120 m,
more than the whole of a 100 m slick. A plan is made on the slick as it was seen; this module
moves it onto the slick as it will be when the vehicle gets there.

Model: the whole slick translates at a constant velocity ``v`` (ENU m/s) from the time it was
seen. The plan is a path ``P_k`` in the slick's own frame; the vehicle must be at
``W_k = P_k + v (elapsed + T_k)`` where ``T_k`` is when it reaches waypoint ``k`` after the
mission starts, under the planner's own time model
(:func:`~groundstation.planning.metrics.leg_times_s`: cruise speed, acceleration, corners) on the
shifted path itself. That is a fixed point, found by iterating (the error shrinks by ``|v| / speed``
each round). Relative to the slick, a straight leg between two shifted waypoints is again the
planned leg, so spray lines stay where the plan put them.

Where the velocity comes from: :func:`forcing_drift` (current + windage x wind) or
:func:`estimate_drift` (least squares on the centroids of successive detections).

>>> d = forcing_drift((0.10, 0.0), (0.0, 5.0))   # 0.1 m/s east current, 5 m/s wind toward north
>>> round(d.east_mps, 3), round(d.north_mps, 3), round(d.bearing_deg, 1)
(0.1, 0.15, 33.7)
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from shapely.affinity import translate

from groundstation.errors import InputError, PlanningError, SpacingError
from groundstation.geo import LocalFrame
from groundstation.model import GeoPoint, MavCmd, Mission, MissionItem, Spill, VehicleProfile
from groundstation.planning.metrics import leg_times_s

#: Share of the wind speed an oil slick drifts with (the 3 % rule).
WINDAGE = 0.03
#: A vehicle must be at least this many times faster than the slick to chase it usefully.
MIN_SPEED_RATIO = 3.0
#: Rounds of the fixed-point iteration (each multiplies the error by |v| / speed <= 1/3).
ITERATIONS = 8


@dataclass(frozen=True)
class Drift:
    """A constant surface velocity of the slick, ENU m/s, and where the figure came from."""

    east_mps: float = 0.0
    north_mps: float = 0.0
    source: str = "none"

    def __post_init__(self) -> None:
        if not (math.isfinite(self.east_mps) and math.isfinite(self.north_mps)):
            raise InputError(f"drift velocity is not finite: east {self.east_mps}, north {self.north_mps} m/s")

    @property
    def speed_mps(self) -> float:
        return math.hypot(self.east_mps, self.north_mps)

    @property
    def bearing_deg(self) -> float:
        """Direction the slick moves toward, degrees clockwise from north."""
        return math.degrees(math.atan2(self.east_mps, self.north_mps)) % 360.0

    @property
    def is_zero(self) -> bool:
        return self.speed_mps == 0.0

    def offset_m(self, dt_s: float | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """How far the slick moves in ``dt_s`` seconds (east, north)."""
        dt = np.asarray(dt_s, dtype=float)
        return self.east_mps * dt, self.north_mps * dt

    def to_dict(self) -> dict[str, float | str]:
        return {"east_mps": self.east_mps, "north_mps": self.north_mps, "speed_mps": round(self.speed_mps, 4),
                "bearing_deg": round(self.bearing_deg, 1), "source": self.source}

    @classmethod
    def from_dict(cls, data: Mapping[str, object] | None) -> Drift:
        """The inverse of :meth:`to_dict` (extra keys ignored; missing or None = a still slick)."""
        data = data or {}
        return cls(float(data.get("east_mps", 0.0)), float(data.get("north_mps", 0.0)),  # type: ignore[arg-type]
                   str(data.get("source", "none")))


def forcing_drift(current_en_mps: Sequence[float], wind_en_mps: Sequence[float], windage: float = WINDAGE,
                  deflection_deg: float = 0.0) -> Drift:
    """Slick velocity from the surface current and the wind at 10 m (both ENU m/s, *toward*).

    ``deflection_deg`` turns the wind-driven part clockwise (to the right, northern hemisphere;
    GNOME and OpenDrift use 0 by default, field guides 0-15 deg).
    """
    ce, cn = (float(v) for v in current_en_mps)
    we, wn = (float(v) for v in wind_en_mps)
    if not 0.0 <= windage <= 0.1:
        raise InputError(f"windage {windage} is outside 0-0.1 (oil drifts with about 0.03 of the wind)")
    a = math.radians(deflection_deg)
    de = windage * (we * math.cos(a) + wn * math.sin(a))
    dn = windage * (-we * math.sin(a) + wn * math.cos(a))
    return Drift(ce + de, cn + dn, source="forcing")


def predicted_spill(spill: Spill, drift: Drift, dt_s: float) -> Spill:
    """The spill ``dt_s`` seconds after it was seen: translated by the drift."""
    if drift.is_zero or dt_s == 0.0:
        return spill
    de, dn = drift.offset_m(dt_s)
    return replace(spill, geometry=translate(spill.geometry, float(de), float(dn)))


@dataclass(frozen=True)
class DriftEstimate:
    """A drift measured from observations: the velocity, its 1-sigma error per axis, the fit's quality
    and how many observations were set aside as outliers."""

    drift: Drift
    sigma_mps: float
    observations: int
    span_s: float
    residual_m: float
    outliers: int = 0

    def to_dict(self) -> dict[str, object]:
        return {**self.drift.to_dict(), "sigma_mps": round(self.sigma_mps, 4), "observations": self.observations,
                "span_s": round(self.span_s, 2), "residual_m": round(self.residual_m, 3), "outliers": self.outliers}


#: An observation further than this many robust sigmas from the fitted line is an outlier ...
OUTLIER_SIGMAS = 3.5
#: ... unless it is within this distance of it (metres: georeferencing noise is never smaller).
OUTLIER_FLOOR_M = 0.5


def estimate_drift(times_s: Sequence[float], centroids_en: Sequence[Sequence[float]],
                   min_observations: int = 3, min_span_s: float = 5.0) -> DriftEstimate:
    """Least-squares velocity of the slick's centroid over time (ENU metres, seconds), robust to outliers.

    A sighting can be wrong (the first frame of a climb that shows most but not all of the slick,
    a decoy fused into it): the line is fitted, observations further from it than
    :data:`OUTLIER_SIGMAS` robust sigmas (1.4826 x the median distance, at least
    :data:`OUTLIER_FLOOR_M`) are set aside, and it is fitted again, until nothing changes. The
    1-sigma error is the usual slope error from the remaining residuals (the larger of the two axes).

    >>> t = [0.0, 10.0, 20.0, 30.0]
    >>> est = estimate_drift(t, [(0.2 * s, -0.1 * s) for s in t])
    >>> round(est.drift.east_mps, 3), round(est.drift.north_mps, 3), est.observations
    (0.2, -0.1, 4)
    >>> est = estimate_drift(t + [40.0], [(0.2 * s, -0.1 * s) for s in t] + [(30.0, 30.0)])
    >>> round(est.drift.east_mps, 3), est.outliers
    (0.2, 1)
    """
    t = np.asarray(times_s, dtype=float)
    xy = np.asarray(centroids_en, dtype=float).reshape(-1, 2)
    if len(t) != len(xy):
        raise InputError(f"{len(t)} times but {len(xy)} centroids; give one time per observation")
    ok = np.isfinite(t) & np.isfinite(xy).all(axis=1)
    order = np.argsort(t[ok], kind="stable")
    t, xy = t[ok][order], xy[ok][order]
    _enough(t, min_observations, min_span_s)
    keep = np.ones(len(t), dtype=bool)
    fit_at = _robust_line(t, xy)           # a first line that outliers cannot pull (their leverage)
    for _ in range(10):
        distance = np.hypot(*(xy - fit_at(t)).T)
        limit = max(OUTLIER_SIGMAS * 1.4826 * float(np.median(distance[keep])), OUTLIER_FLOOR_M)
        inliers = distance <= limit
        if np.array_equal(inliers, keep):
            break
        keep = inliers
        _enough(t[keep], min_observations, min_span_s)
        slope, fit_at = _line(t[keep], xy[keep])
    _enough(t[keep], min_observations, min_span_s)
    tk, xyk = t[keep], xy[keep]
    slope, fit_at = _line(tk, xyk)
    res = xyk - fit_at(tk)
    tc = tk - tk.mean()
    noise = np.sqrt((res ** 2).sum(axis=0) / max(len(tk) - 2, 1))
    sigma = float(np.max(noise) / math.sqrt(float(tc @ tc)))
    return DriftEstimate(Drift(float(slope[0]), float(slope[1]), source="estimated"), sigma, len(tk),
                         float(tk.max() - tk.min()), float(np.sqrt((res ** 2).sum(axis=1).mean())),
                         int(len(t) - len(tk)))


def _enough(t: np.ndarray, min_observations: int, min_span_s: float) -> None:
    if len(t) < min_observations:
        raise InputError(f"{len(t)} usable observations of the slick; at least {min_observations} are needed "
                         "to measure its drift")
    span = float(t.max() - t.min())
    if span < min_span_s:
        raise InputError(f"the observations span {span:.1f} s; at least {min_span_s:.0f} s are needed to "
                         "measure the drift (keep watching the slick, or give the current and wind)")


def _robust_line(t: np.ndarray, xy: np.ndarray) -> Any:
    """A line through time-sorted (t, xy) that tolerates a minority of wild points: the median of the
    slopes between each point and the one half the series later, and the median offset."""
    h = max(len(t) // 2, 1)
    dt = t[h:] - t[:-h]
    good = dt > 0
    if not good.any():
        return _line(t, xy)[1]
    slope = np.median((xy[h:] - xy[:-h])[good] / dt[good, None], axis=0)
    offset = np.median(xy - np.outer(t, slope), axis=0)
    return lambda at: offset + np.outer(np.asarray(at, dtype=float), slope)


def _line(t: np.ndarray, xy: np.ndarray) -> tuple[np.ndarray, Any]:
    """Least-squares line through (t, xy): its slope (per axis) and a function giving its points at times."""
    t_mean, xy_mean = t.mean(), xy.mean(axis=0)
    tc = t - t_mean
    slope = (tc @ (xy - xy_mean)) / float(tc @ tc)
    return slope, lambda at: xy_mean + np.outer(np.asarray(at, dtype=float) - t_mean, slope)


@dataclass(frozen=True)
class Compensation:
    """A mission moved onto the drifting slick: per NAV_WAYPOINT, its ETA and how far it moved."""

    mission: Mission
    drift: Drift
    elapsed_s: float
    eta_s: tuple[float, ...]
    shift_m: tuple[float, ...]

    def summary(self) -> str:
        if not self.shift_m:
            return "no waypoint to move"
        return (f"moved with the slick's drift ({self.drift.speed_mps:.2f} m/s toward "
                f"{self.drift.bearing_deg:.0f} deg, {self.elapsed_s:.0f} s since it was seen): "
                f"{self.shift_m[0]:.1f} m at the first waypoint, {self.shift_m[-1]:.1f} m at the last "
                f"(reached after {self.eta_s[-1]:.0f} s)")


def compensate_mission(mission: Mission, frame: LocalFrame, drift: Drift, elapsed_s: float,
                       profile: VehicleProfile, min_spacing_m: float = 0.0,
                       start: GeoPoint | None = None) -> Compensation:
    """``mission`` (planned on the slick as seen ``elapsed_s`` ago) moved to meet the drifting slick.

    Every NAV_WAYPOINT moves by ``drift x (elapsed_s + ETA)``; take-off, DO items and RTL are kept
    (they are at home or have no position). The ETAs count from ``start`` (where the vehicle is
    now, altitude above home; default: on the ground at home), climbing first at the profile's
    climb rate when it is a UAV. ``min_spacing_m`` > 0 checks consecutive waypoints
    afterwards (an ASV's 30 m rule: moving can bring them closer; :func:`drift_spacing_m` says by how much).
    Raises :class:`PlanningError` when the vehicle is too slow to chase the slick.
    """
    if not (math.isfinite(elapsed_s) and elapsed_s >= 0.0):
        raise InputError(f"time since the slick was seen is {elapsed_s} s; it must be >= 0")
    nav = [k for k, item in enumerate(mission.items) if item.command == MavCmd.NAV_WAYPOINT]
    if drift.is_zero or not nav:
        return Compensation(mission, drift, elapsed_s, tuple(0.0 for _ in nav), tuple(0.0 for _ in nav))
    speed = profile.cruise_speed_mps
    if speed < MIN_SPEED_RATIO * drift.speed_mps:
        raise PlanningError(f"{mission.vehicle_id} cruises at {speed:.1f} m/s, under {MIN_SPEED_RATIO:g} x the "
                            f"slick's drift of {drift.speed_mps:.2f} m/s; it cannot follow the slick")
    items = [mission.items[k] for k in nav]
    e0, n0 = frame.to_enu([i.lon_deg for i in items], [i.lat_deg for i in items])
    planned = np.column_stack([e0, n0])
    origin = start or mission.home
    he, hn = frame.to_enu(origin.lon_deg, origin.lat_deg)
    home = np.array([[float(he), float(hn)]])
    climb_s = _climb_s(items[0], profile, origin.alt_m)
    v = np.array([drift.east_mps, drift.north_mps])
    world = planned.copy()
    for _ in range(ITERATIONS):
        eta = climb_s + np.cumsum(leg_times_s(np.vstack([home, world]), speed, profile.accel_mps2))
        world = planned + np.outer(elapsed_s + eta, v)
    lon, lat = frame.to_wgs84(world[:, 0], world[:, 1])
    moved = list(mission.items)
    for k, la, lo in zip(nav, np.atleast_1d(lat), np.atleast_1d(lon)):
        moved[k] = replace(mission.items[k], param5=float(la), param6=float(lo))
    out = replace(mission, items=tuple(moved))
    if min_spacing_m > 0.0:
        gaps = np.hypot(*np.diff(world, axis=0).T)
        if len(gaps) and gaps.min() < min_spacing_m:
            k = int(gaps.argmin())
            raise SpacingError(f"{mission.vehicle_id}: moved with the drift, waypoints {k} and {k + 1} are "
                               f"{gaps[k]:.1f} m apart, less than {min_spacing_m:.0f} m; plan with a spacing of at "
                               f"least {drift_spacing_m(min_spacing_m, drift, profile):.0f} m")
    shift = np.hypot(*(world - planned).T)
    return Compensation(out, drift, elapsed_s, tuple(float(x) for x in eta), tuple(float(x) for x in shift))


def drift_spacing_m(min_spacing_m: float, drift: Drift, profile: VehicleProfile) -> float:
    """Waypoint spacing to plan so that, moved with the drift, waypoints stay ``min_spacing_m`` apart.

    A leg of length d sailed against the drift shortens by ``|v| T`` with T its time, at most the
    rest-to-rest time ``d / speed + speed / accel``; solve ``d - |v| T >= min_spacing_m`` for d.

    >>> from groundstation.model import VehicleProfile
    >>> boat = VehicleProfile("asv1", "asv", cruise_speed_mps=2.0, max_speed_mps=2.5, accel_mps2=0.5)
    >>> round(drift_spacing_m(30.0, Drift(0.2, 0.0), boat), 2)
    34.23
    """
    if drift.is_zero or min_spacing_m <= 0.0:
        return min_spacing_m
    speed, v = profile.cruise_speed_mps, drift.speed_mps
    if v >= speed:
        raise PlanningError(f"{profile.vehicle_id} cruises at {speed:.1f} m/s, not faster than the slick's drift of "
                            f"{v:.2f} m/s; it cannot follow the slick")
    ramp_s = speed / profile.accel_mps2 if profile.accel_mps2 > 0 else 0.0
    return (min_spacing_m + v * ramp_s) / (1.0 - v / speed) + 0.01


def _climb_s(first: MissionItem, profile: VehicleProfile, start_alt_m: float) -> float:
    """A UAV first climbs (or descends) to the first waypoint's altitude (PX4's take-off)."""
    if profile.kind != "uav" or profile.climb_rate_mps <= 0 or not math.isfinite(first.alt_m):
        return 0.0
    start_alt = start_alt_m if math.isfinite(start_alt_m) else 0.0
    return abs(first.alt_m - max(start_alt, 0.0)) / profile.climb_rate_mps
