"""The mock ASV's twin-thruster kinematics (pure): surge speed with an acceleration limit, yaw rate
limited to cruise / turn radius, drift by current and wind."""

from __future__ import annotations

import math
from dataclasses import dataclass

from groundstation.model import VehicleProfile


@dataclass
class BoatState:
    """Where the boat is (ENU metres from home) and how it moves."""

    east_m: float = 0.0
    north_m: float = 0.0
    heading_rad: float = 0.0      # compass: 0 north, clockwise
    surge_mps: float = 0.0        # through the water, along the heading
    yaw_rate_rps: float = 0.0
    ground_e_mps: float = 0.0
    ground_n_mps: float = 0.0


def wrap_pi(angle: float) -> float:
    return (angle + math.pi) % (2 * math.pi) - math.pi


def step_boat(s: BoatState, target: tuple[float, float] | None, speed_mps: float, profile: VehicleProfile,
              drift: tuple[float, float], dt: float) -> None:
    """Advance the boat ``dt`` simulated seconds toward ``target`` (None: thrusters idle)."""
    yaw_limit = profile.cruise_speed_mps / max(profile.turn_radius_m, 1e-3)
    if target is None:
        want_speed, want_rate = 0.0, 0.0
    else:
        bearing = math.atan2(target[0] - s.east_m, target[1] - s.north_m)
        error = wrap_pi(bearing - s.heading_rad)
        want_rate = max(-yaw_limit, min(yaw_limit, 1.5 * error))
        # full speed up to 60 deg off, slower beyond (a twin-thruster boat slows to turn round)
        want_speed = min(speed_mps, profile.max_speed_mps) * max(0.25, min(1.0, math.cos(error) + 0.5))
    dv = max(-profile.accel_mps2 * dt, min(profile.accel_mps2 * dt, want_speed - s.surge_mps))
    s.surge_mps += dv
    s.yaw_rate_rps = want_rate
    s.heading_rad = (s.heading_rad + want_rate * dt) % (2 * math.pi)
    s.ground_e_mps = s.surge_mps * math.sin(s.heading_rad) + drift[0]
    s.ground_n_mps = s.surge_mps * math.cos(s.heading_rad) + drift[1]
    s.east_m += s.ground_e_mps * dt
    s.north_m += s.ground_n_mps * dt
