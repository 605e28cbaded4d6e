"""Route objectives (pure): the cost a coverage route is judged by, passed in as in Fields2Cover."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from groundstation.model import VehicleProfile
from groundstation.planning.metrics import leg_lengths_m, mission_time_s


#: A route objective: cost(path of the legs in order (2m, 2), launch xy, vehicle) -> float, lower is better.
Objective = Callable[[np.ndarray, np.ndarray, VehicleProfile], float]


def mission_time_objective(legs_xy: np.ndarray, launch_xy: np.ndarray, profile: VehicleProfile) -> float:
    """Mission time launch -> legs -> launch with the metrics' speed model (the default objective)."""
    path = np.vstack([launch_xy, legs_xy, launch_xy])
    return mission_time_s(path, profile.cruise_speed_mps, profile.accel_mps2)


def route_length_objective(legs_xy: np.ndarray, launch_xy: np.ndarray, profile: VehicleProfile) -> float:
    """Route length from the first leg's start to the last leg's end, transits included, no launch transit."""
    return float(leg_lengths_m(legs_xy).sum())


def tour_cost(a_pts: np.ndarray, b_pts: np.ndarray, launch_xy: np.ndarray, profile: VehicleProfile,
              objective: Objective) -> float:
    """``objective`` of the legs a_pts[i] -> b_pts[i] flown in order."""
    return objective(np.stack([a_pts, b_pts], 1).reshape(-1, 2), launch_xy, profile)
