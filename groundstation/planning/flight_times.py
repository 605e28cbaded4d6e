"""Flight times of many sorties in one vectorised pass (the mission-time model of :mod:`.metrics`)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from groundstation.errors import InputError
from groundstation.planning.metrics import leg_times_s


def flight_times_s(flights: Sequence[np.ndarray], speed_mps: float, accel_mps2: float) -> np.ndarray:
    """(K,) time of each of K flights, each from rest to rest, in one vectorised pass.

    The same as ``[leg_times_s(f, ...).sum() for f in flights]`` (every flight's ends are stops, so
    the flights do not interact), without a numpy call per flight: a plan of thousands of sorties
    costs one scan.

    >>> flight_times_s([np.array([[0.0, 0.0], [100.0, 0.0]]), np.array([[0.0, 0.0], [2.0, 0.0]])], 5.0, 1.0)
    array([25.        ,  2.82842712])
    """
    paths = [np.asarray(f, dtype=float).reshape(-1, 2) for f in flights]
    if not paths:
        return np.zeros(0)
    sizes = np.array([len(p) for p in paths])
    if (sizes < 2).any():
        raise InputError("a flight needs at least two points (take-off and landing)")
    path = np.concatenate(paths)
    ends = np.cumsum(sizes) - 1
    starts = ends - sizes + 1
    stops = np.zeros(len(path), bool)
    stops[starts] = stops[ends] = True
    times = leg_times_s(path, speed_mps, accel_mps2, stops)
    times[ends[:-1]] = 0.0  # the legs joining one flight's landing to the next one's take-off are not flown
    return np.add.reduceat(times, starts)
