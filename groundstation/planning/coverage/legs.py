"""Spray legs, the value type every coverage stage hands to the next (pure).

A :class:`SprayLegs` is a set of directed legs in flight order, the sprayer on along each.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely
from shapely.geometry import LineString


@dataclass(frozen=True)
class SprayLegs:
    """Directed spray legs in flight order: leg i flies ``starts[i]`` -> ``ends[i]`` (ENU m) with the sprayer on."""

    starts: np.ndarray
    ends: np.ndarray
    sweep_angle_deg: float

    def __len__(self) -> int:
        return len(self.starts)

    def path_xy(self) -> np.ndarray:
        """(2m, 2) waypoints start0, end0, start1, end1, ... (transits join consecutive legs)."""
        return np.stack([self.starts, self.ends], axis=1).reshape(-1, 2)

    def has_joints(self) -> bool:
        """Whether some leg starts where the one before ends (a transit flown with the sprayer on,
        :func:`~groundstation.planning.coverage.turns.with_turns`)."""
        return bool(len(self) > 1 and (np.hypot(*(self.ends[:-1] - self.starts[1:]).T) <= 1e-6).any())

    def spray_on(self) -> np.ndarray:
        """Sprayer state on each of the 2m-1 legs of :meth:`path_xy`."""
        return np.arange(max(2 * len(self) - 1, 0)) % 2 == 0

    def lines(self, altitude_m: float = 0.0) -> list[LineString]:
        """One 3-D LineString per leg at ``altitude_m``."""
        z = np.full((len(self), 2, 1), float(altitude_m))
        return list(shapely.linestrings(np.concatenate([np.stack([self.starts, self.ends], 1), z], 2)))
