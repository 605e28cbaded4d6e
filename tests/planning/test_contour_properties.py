"""Property tests of the offset planner over the shared gallery: never touches oil, spacing kept, no crash."""

from __future__ import annotations

import numpy as np
import pytest
import shapely
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gallery import gallery, multipart_with_holes, random_blobs, slivers, stars
from groundstation.geo import leixoes
from groundstation.model import ROAZ_II, BorderParams, Spill
from groundstation.planning.contour import plan_border
from groundstation.planning.metrics import as_multipolygon, border_metrics

QUICK = settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def _plan_and_check(geom, kappa: float = 10.0, spacing_m: float = 30.0) -> None:
    spill = Spill(as_multipolygon(geom), leixoes())
    minx, miny, _, _ = geom.bounds
    plan = plan_border(spill, ROAZ_II, BorderParams(border_offset_m=kappa, spacing_m=spacing_m),
                       (minx - 500.0, miny - 500.0))
    xy = np.array([[w.east_m, w.north_m] for w in plan.waypoints])
    # the whole flown path (transits included) keeps half the offset from the oil
    assert plan.path.distance(spill.geometry) >= 0.5 * kappa
    assert not shapely.intersects(plan.path, spill.geometry)
    legs = np.hypot(*np.diff(np.vstack([xy, xy[:1]]), axis=0).T)
    assert legs[legs > 1e-9].min() >= spacing_m - 1e-6
    if plan.metrics["loops_count"] == 1:
        m = border_metrics(spill.geometry, xy, kappa)
        assert m["encloses_oil"] and not m["crosses_oil"]
    assert all(-180.0 < w.aim_deg <= 180.0 for w in plan.waypoints)


@QUICK
@given(random_blobs())
def test_random_blobs(geom) -> None:
    _plan_and_check(geom)


@QUICK
@given(stars())
def test_stars(geom) -> None:
    _plan_and_check(geom)


@QUICK
@given(slivers())
def test_thin_slivers(geom) -> None:
    _plan_and_check(geom)


@QUICK
@given(multipart_with_holes())
def test_multipart_slicks_with_holes(geom) -> None:
    _plan_and_check(geom)


@pytest.mark.cpu_heavy
@settings(max_examples=15, deadline=None)
@given(stars(), st.floats(2.0, 40.0), st.floats(15.0, 60.0))
def test_any_offset_and_spacing(geom, kappa: float, spacing_m: float) -> None:
    _plan_and_check(geom, kappa, spacing_m)


@pytest.mark.parametrize("name", sorted(gallery()))
def test_every_gallery_shape(name: str) -> None:
    _plan_and_check(gallery()[name])
