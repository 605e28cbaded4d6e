"""The figure of a big plan: paths decimated, per-leg artists gathered into collections (no speed assert here;
the wall time is in bench/bench_planning.py)."""

from __future__ import annotations

import numpy as np
from matplotlib.collections import LineCollection
from shapely.geometry import LineString, MultiPolygon, box

from groundstation.geo import leixoes
from groundstation.model import BorderPlan, Plan, Spill, Waypoint
from groundstation.plots import MAX_PATH_VERTICES, _draw_asv, decimated, plan_figure


def test_decimated_keeps_the_ends_and_at_most_about_the_limit() -> None:
    xy = np.c_[np.arange(10_001.0), np.zeros(10_001)]
    out = decimated(xy, 1000)
    assert len(out) <= 1001 and out[0].tolist() == xy[0].tolist() and out[-1].tolist() == xy[-1].tolist()
    assert decimated(xy[:5], 1000) is not None and len(decimated(xy[:5], 1000)) == 5


def big_asv_plan(n: int = 20_000) -> BorderPlan:
    angles = np.linspace(0, 2 * np.pi, n, endpoint=False)
    xy = np.c_[9000 * np.cos(angles), 9000 * np.sin(angles)]
    waypoints = tuple(Waypoint(float(x), float(y), spray_on=True, aim_deg=90.0) for x, y in xy)
    return BorderPlan("asv1", "offset", waypoints, LineString(np.vstack([xy, xy[:1]])), completed=True)


def test_a_20000_waypoint_loop_is_drawn_with_a_few_thousand_vertices() -> None:
    from matplotlib.figure import Figure

    ax = Figure().add_subplot()
    _draw_asv(ax, big_asv_plan(), 100.0)
    drawn = sum(len(line.get_xydata()) for line in ax.lines)
    ticks = sum(len(c.get_segments()) for c in ax.collections if isinstance(c, LineCollection))
    assert drawn <= MAX_PATH_VERTICES * 1.3 and 0 < ticks <= MAX_PATH_VERTICES // 4 + 1


def test_the_figure_of_a_big_plan_is_written(tmp_path) -> None:
    spill = Spill(MultiPolygon([box(-8000, -8000, 8000, 8000)]), leixoes(), "big")
    plan = Plan(spill=spill, uav=(), asv=(big_asv_plan(),))
    out = plan_figure(plan, tmp_path / "plan.png")
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and out.stat().st_size > 10_000
