"""UAV coverage on shapes the gallery does not hold (issue #13): many patches, sub-swath, a ring, a comb,
a strip beyond one launch point's reach; coverage measured here with flat swaths along the sprayed legs."""

from __future__ import annotations

import numpy as np
import pytest
import shapely
from shapely import affinity
from shapely.geometry import MultiPolygon, Point, Polygon, box

from groundstation.geo import leixoes
from groundstation.model import STORK_I, CoverageParams, Spill
from groundstation.planning.metrics import as_multipolygon
from groundstation.planning.team import plan_uav_team


def twenty_patches(seed: int = 7) -> MultiPolygon:
    """20 separate elliptic patches 8-60 m across over 1.5 km, at least 5 m apart."""
    rng = np.random.default_rng(seed)
    patches: list[Polygon] = []
    while len(patches) < 20:
        disc = affinity.scale(Point(*rng.uniform(0, 1500, 2)).buffer(rng.uniform(8, 60), quad_segs=8),
                              rng.uniform(0.5, 1.5), 1.0)
        if all(disc.distance(other) > 5 for other in patches):
            patches.append(disc)
    return MultiPolygon(patches)


def comb() -> Polygon:
    teeth = [box(60.0 * k, 0.0, 60.0 * k + 25.0, 300.0) for k in range(6)]
    return shapely.union_all([box(0.0, 280.0, 325.0, 340.0), *teeth])


SHAPES = {
    "twenty-patches": twenty_patches,
    "sub-swath": lambda: affinity.rotate(Polygon([(0, 0), (7.99, 0), (7.0, 3.0), (1.0, 3.5)]), 33.0),
    "ring": lambda: Point(0, 300).buffer(200.0).difference(Point(0, 300).buffer(150.0)),
    "comb": comb,
    "far-strip": lambda: affinity.rotate(box(-20.0, 0.0, 20.0, 4000.0), -25.0, origin=(0, 0)),
}


@pytest.mark.parametrize("name", sorted(SHAPES))
@pytest.mark.parametrize("method", ["boustrophedon", "layers"])
def test_unseen_shapes_are_covered(name: str, method: str) -> None:
    geom = as_multipolygon(SHAPES[name]())
    launch = (float(geom.centroid.x), float(geom.bounds[1]) - 150.0)
    plan = plan_uav_team(Spill(geom, leixoes(), name), [STORK_I], CoverageParams(method=method, launch="auto"),
                         [launch])[0]
    strips = shapely.union_all([shapely.buffer(shapely.force_2d(leg), plan.swath_width_m / 2, cap_style="flat")
                                for leg in plan.spray_legs])
    assert geom.intersection(strips).area >= 0.99 * geom.area, name
    for sortie in plan.sorties:  # each within the payload
        assert sortie.product_kg <= STORK_I.payload_kg + 1e-9
