"""The oil an ASV keeps off (pure): its outline, the offset rings round it, and a clearance index."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import shapely
from shapely.geometry import LineString, Polygon
from shapely.geometry.base import BaseGeometry
from shapely.geometry.polygon import orient

from groundstation.errors import GeometryError


#: Oil outlines are simplified by this fraction of kappa before offsetting (speed; error << 10 %).
SIMPLIFY_FRACTION = 0.01


def oil_outline(oil: BaseGeometry) -> BaseGeometry:
    """The union of the slicks' outer rings (holes filled): the area the ASV must stay out of."""
    shells = [Polygon(p.exterior) for p in shapely.get_parts(oil) if isinstance(p, Polygon) and not p.is_empty]
    if not shells:
        raise GeometryError("the spill has no polygon with an area; give a slick outline with at least 3 vertices")
    return shapely.union_all(shells)


def offset_region(outline: BaseGeometry, border_offset_m: float, turn_radius_m: float,
                  simplify_m: float | None = None) -> BaseGeometry:
    """Everything within kappa of the oil, closed by the turning radius: ``buffer(k + r).buffer(-r)``.

    The closing only adds area, so the region's boundary is never closer than kappa to the oil.
    The outline is first simplified by ``simplify_m`` (default 0.01 kappa; 0: not at all).

    >>> from shapely.geometry import Point
    >>> round(offset_region(Point(0, 0).buffer(50, quad_segs=64), 10.0, 5.0).exterior.distance(Point(0, 0)))
    60
    """
    tolerance_m = SIMPLIFY_FRACTION * border_offset_m if simplify_m is None else simplify_m
    simplified = outline.simplify(tolerance_m, preserve_topology=True) if tolerance_m > 0 else outline
    if turn_radius_m <= 0:
        return simplified.buffer(border_offset_m)
    return simplified.buffer(border_offset_m + turn_radius_m).buffer(-turn_radius_m)


def offset_loops(outline: BaseGeometry, border_offset_m: float, turn_radius_m: float,
                 clockwise: bool = True, simplify_m: float | None = None) -> list[np.ndarray]:
    """The closed offset rings (one per separate group of slicks) as (M, 2) arrays, first point not repeated."""
    return region_rings(offset_region(outline, border_offset_m, turn_radius_m, simplify_m), clockwise)


def region_rings(region: BaseGeometry, clockwise: bool) -> list[np.ndarray]:
    """The oriented outer rings of a region's polygons, first point not repeated."""
    sign = -1.0 if clockwise else 1.0
    parts = [orient(Polygon(p.exterior), sign) for p in shapely.get_parts(region) if isinstance(p, Polygon)]
    return [np.asarray(p.exterior.coords)[:-1] for p in parts if p.area > 0]


def densify_ring(ring_xy: np.ndarray, step_m: float) -> np.ndarray:
    """A closed ring's points at most ``step_m`` apart (first point not repeated)."""
    closed = shapely.segmentize(LineString(np.vstack([ring_xy, ring_xy[:1]])), step_m)
    return np.asarray(closed.coords)[:-1]


def outward_normals(ring_xy: np.ndarray, clockwise: bool) -> np.ndarray:
    """Unit normals pointing away from the enclosed area at each point of a closed ring."""
    tangent = np.roll(ring_xy, -1, axis=0) - np.roll(ring_xy, 1, axis=0)
    tangent /= np.maximum(np.hypot(*tangent.T), 1e-12)[:, None]
    left = np.column_stack([-tangent[:, 1], tangent[:, 0]])
    return left if clockwise else -left


@dataclass(frozen=True)
class OilIndex:
    """The oil's boundary segments in an STRtree, for fast leg-to-oil distances."""

    segments: np.ndarray
    tree: shapely.STRtree
    #: the indexed oil itself (prepared), for area tests
    shape: BaseGeometry
    #: how far the indexed outline may lie inside the true oil (simplification tolerance), metres
    tolerance_m: float = 0.0
    #: buffers of the oil by a distance, computed once each (:meth:`surely_near`)
    _buffers: dict[float, BaseGeometry] = field(default_factory=dict, compare=False, repr=False)

    @classmethod
    def build(cls, oil: BaseGeometry, tolerance_m: float = 0.0) -> OilIndex:
        """Index the rings of ``oil``; ``tolerance_m`` > 0 when ``oil`` is a simplified outline."""
        rings = shapely.get_rings(shapely.get_parts(oil))
        coords = [np.asarray(r.coords) for r in rings]
        segs = shapely.linestrings(np.concatenate([np.stack([c[:-1], c[1:]], axis=1) for c in coords]))
        shapely.prepare(oil)
        return cls(segs, shapely.STRtree(segs), oil, tolerance_m)

    def legs_clear(self, start_xy: np.ndarray, end_xy: np.ndarray, min_clearance_m: float) -> np.ndarray:
        """Per leg start->end, True when no oil is within ``min_clearance_m`` of it."""
        end = np.asarray(end_xy, float).reshape(-1, 2)
        start = np.broadcast_to(np.asarray(start_xy, float).reshape(-1, 2), end.shape)
        legs = shapely.linestrings(np.stack([start, end], axis=1))
        near = self.tree.query(legs, predicate="dwithin", distance=min_clearance_m + self.tolerance_m)[0]
        clear = np.ones(len(end), dtype=bool)
        clear[near] = False
        return clear

    def surely_near(self, start_xy: np.ndarray, end_xy: np.ndarray, distance_m: float) -> np.ndarray:
        """Per leg, True when it certainly comes within ``distance_m`` of the oil (a quick test for long legs).

        It meets the oil's buffer, whose polygonal arcs lie inside the true offset; False says nothing.
        """
        if distance_m not in self._buffers:
            buffered = self.shape.buffer(distance_m)
            shapely.prepare(buffered)
            self._buffers[distance_m] = buffered
        end = np.asarray(end_xy, float).reshape(-1, 2)
        start = np.broadcast_to(np.asarray(start_xy, float).reshape(-1, 2), end.shape)
        return shapely.intersects(self._buffers[distance_m], shapely.linestrings(np.stack([start, end], axis=1)))

    def nearest_oil_xy(self, xy: np.ndarray) -> np.ndarray:
        """(N, 2) nearest point of the oil boundary to each (x, y)."""
        pts = shapely.points(np.asarray(xy, float).reshape(-1, 2))
        idx = self.tree.query_nearest(pts, all_matches=False)
        lines = shapely.shortest_line(pts[idx[0]], self.segments[idx[1]])
        return shapely.get_coordinates(shapely.get_point(lines, 1))
