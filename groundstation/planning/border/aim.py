"""Where the sprayer aims (pure): per waypoint, the bearing to the nearest oil relative to the leg's heading."""

from __future__ import annotations

import numpy as np

from groundstation.model import Waypoint
from groundstation.planning.border.oil import OilIndex


def bearing_deg(dx: np.ndarray, dy: np.ndarray) -> np.ndarray:
    """Compass bearing in degrees (clockwise from north) of ENU displacements.

    >>> bearing_deg(np.array([1.0, 0.0]), np.array([0.0, -1.0])).tolist()
    [90.0, 180.0]
    """
    return np.degrees(np.arctan2(dx, dy)) % 360.0


def wrap_deg(angle_deg: np.ndarray) -> np.ndarray:
    """Angles wrapped into (-180, 180].

    >>> wrap_deg(np.array([180.0, -180.0, 270.0, 10.0])).tolist()
    [180.0, 180.0, -90.0, 10.0]
    """
    wrapped = np.mod(np.asarray(angle_deg, float) + 180.0, 360.0) - 180.0
    return np.where(wrapped == -180.0, 180.0, wrapped)


def aim_angles_deg(waypoints_xy: np.ndarray, oil: OilIndex, closed: bool = True) -> np.ndarray:
    """Per waypoint, the bearing to the nearest oil relative to the heading of the leg leaving it.

    The last waypoint of an open path uses the heading of the leg arriving there.
    """
    pts = np.asarray(waypoints_xy, float)
    nxt = np.roll(pts, -1, axis=0)
    heading_vec = nxt - pts
    if not closed and len(pts) > 1:
        heading_vec[-1] = pts[-1] - pts[-2]
    heading = bearing_deg(heading_vec[:, 0], heading_vec[:, 1])
    target = oil.nearest_oil_xy(pts) - pts
    return wrap_deg(bearing_deg(target[:, 0], target[:, 1]) - heading)


def border_waypoints(xy: np.ndarray, aims: np.ndarray, spray_on: np.ndarray | None = None) -> tuple[Waypoint, ...]:
    """Waypoints with their aim and the sprayer state on the leg leaving each (default: on)."""
    spray = np.ones(len(xy), dtype=bool) if spray_on is None else spray_on
    return tuple(Waypoint(float(x), float(y), spray_on=bool(on), aim_deg=float(a))
                 for (x, y), a, on in zip(xy, aims, spray))
