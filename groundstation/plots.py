"""The operator's figure of a plan (matplotlib, Agg backend): ``plan_figure(plan, path)``.

What is drawn, in local ENU metres of the spill's frame (north up, equal scale):
oil (dark, holes left clear), sprayed area (green), UAV path (blue, transits dashed, spray legs
solid, coloured per sortie when there are several), ASV loop (red) with its waypoints and the
sprinkler's aim, direction arrows, waypoint numbers (thinned on big plans), launch points, a
scale bar, a north arrow, a legend and a title with the key metrics.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib
import matplotlib.colors
import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch, PathPatch
from matplotlib.path import Path as MplPath
from mpl_toolkits.axes_grid1.anchored_artists import AnchoredSizeBar
from shapely.geometry import Polygon
from shapely.geometry.polygon import orient
from shapely.geometry.base import BaseGeometry

from groundstation.model import BorderPlan, CoveragePlan, Plan
from groundstation.planning.missions import launch_points
from groundstation.summaries import asv_summary, uav_summary  # noqa: E402,F401  (re-exported)

OIL_COLOUR = "#4a3118"
SPRAY_COLOUR = "#3cb44b"
UAV_COLOUR = "#1f5fbf"
ASV_COLOUR = "#d62728"
MAX_LABELS = 40
MAX_ARROWS = 40
MAX_DOTS = 200
#: Paths are drawn with at most this many vertices (every k-th kept, ends kept): at 150 dpi more is not seen.
MAX_PATH_VERTICES = 4000


def decimated(xy: np.ndarray, limit: int = MAX_PATH_VERTICES) -> np.ndarray:
    """At most about ``limit`` of the (n, 2) points: every k-th, the last one kept.

    >>> decimated(np.arange(20.0).reshape(10, 2), 4).tolist()
    [[0.0, 1.0], [6.0, 7.0], [12.0, 13.0], [18.0, 19.0]]
    """
    if len(xy) <= limit:
        return xy
    step = -(-len(xy) // limit)
    kept = xy[::step]
    return kept if len(xy) % step == 1 else np.vstack([kept, xy[-1:]])


# ----------------------------------------------------------------------------- geometry -> artists


def _ring_path(coords: np.ndarray) -> tuple[np.ndarray, list[int]]:
    codes = [MplPath.MOVETO] + [MplPath.LINETO] * (len(coords) - 2) + [MplPath.CLOSEPOLY]
    return coords, codes


def polygon_patch(geometry: BaseGeometry, **style: Any) -> PathPatch:
    """One PathPatch for a (Multi)Polygon, holes cut out (rings oriented so the nonzero fill rule leaves them clear)."""
    vertices: list[np.ndarray] = []
    codes: list[int] = []
    polygons: Sequence[Polygon] = getattr(geometry, "geoms", [geometry])
    for polygon in polygons:
        if polygon.is_empty:
            continue
        polygon = orient(polygon, 1.0)
        for ring in (polygon.exterior, *polygon.interiors):
            v, c = _ring_path(np.asarray(ring.coords)[:, :2])
            vertices.append(v)
            codes.extend(c)
    if not vertices:
        return PathPatch(MplPath(np.zeros((1, 2))), visible=False)
    return PathPatch(MplPath(np.concatenate(vertices), codes), **style)


def _arrows(ax: Axes, xy: np.ndarray, colour: str, size_m: float) -> None:
    """Direction arrows at the middle of the longest legs (at most MAX_ARROWS)."""
    if len(xy) < 2:
        return
    delta = np.diff(xy, axis=0)
    lengths = np.hypot(delta[:, 0], delta[:, 1])
    legs = np.flatnonzero(lengths > 2.5 * size_m)
    if len(legs) > MAX_ARROWS:
        legs = legs[np.linspace(0, len(legs) - 1, MAX_ARROWS).astype(int)]
    for k in legs:
        unit = delta[k] / lengths[k]
        mid = xy[k] + delta[k] / 2.0
        ax.annotate("", xy=mid + unit * size_m / 2, xytext=mid - unit * size_m / 2, zorder=6,
                    arrowprops={"arrowstyle": "-|>", "color": colour, "lw": 1.2, "mutation_scale": 12})


def _labels(ax: Axes, xy: np.ndarray, colour: str, offset_m: float) -> None:
    """Waypoint numbers (1-based, flight order), thinned to at most MAX_LABELS; first and last always shown."""
    if len(xy) == 0:
        return
    step = max(1, math.ceil(len(xy) / MAX_LABELS))
    shown = sorted(set(range(0, len(xy), step)) | {len(xy) - 1})
    for k in shown:
        ax.annotate(str(k + 1), xy=xy[k], xytext=(xy[k][0] + offset_m, xy[k][1] + offset_m), fontsize=7,
                    color=colour, zorder=8, fontweight="bold",
                    bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": colour, "lw": 0.5, "alpha": 0.85})


# ----------------------------------------------------------------------------- layers


def _draw_spill(ax: Axes, plan: Plan) -> None:
    ax.add_patch(polygon_patch(plan.spill.geometry, facecolor=OIL_COLOUR, edgecolor="black", lw=1.2,
                               alpha=0.6, zorder=2))


def _draw_uav(ax: Axes, uav: CoveragePlan, size_m: float) -> None:
    if not uav.swaths.is_empty:
        ax.add_patch(polygon_patch(uav.swaths, facecolor=SPRAY_COLOUR, edgecolor="none", alpha=0.35, zorder=3))
    path = np.asarray(uav.path.coords)[:, :2] if not uav.path.is_empty else np.zeros((0, 2))
    if len(path):
        many = len(uav.sorties) > 20
        shown = decimated(path)
        ax.plot(shown[:, 0], shown[:, 1], color=UAV_COLOUR, lw=0.5 if many else 0.9, alpha=0.5 if many else 1.0,
                ls=(0, (4, 2)), zorder=4)
    colours = _sortie_colours(len(uav.sorties))
    segments, segment_colours = [], []
    for sortie, colour in zip(uav.sorties, colours):
        xy = np.array([(w.east_m, w.north_m) for w in sortie.waypoints]).reshape(-1, 2)
        sprayed = np.array([w.spray_on for w in sortie.waypoints[:-1]], dtype=bool)
        if len(xy) > 1 and sprayed.any():
            segments.append(np.stack([xy[:-1][sprayed], xy[1:][sprayed]], axis=1))
            segment_colours += [colour] * int(sprayed.sum())
    if segments:
        ax.add_collection(LineCollection(np.concatenate(segments), colors=segment_colours, linewidths=1.8, zorder=5,
                                         capstyle="butt"), autolim=False)
    _arrows(ax, path, UAV_COLOUR, size_m)
    waypoints = np.array([(w.east_m, w.north_m) for w in uav.waypoints]).reshape(-1, 2)
    if len(waypoints) <= MAX_DOTS:
        ax.plot(waypoints[:, 0], waypoints[:, 1], "o", ms=2.5, color=UAV_COLOUR, zorder=6)
    _labels(ax, waypoints, UAV_COLOUR, size_m * 0.25)


def _sortie_colours(n: int) -> list[str]:
    if n <= 1:
        return [UAV_COLOUR]
    cmap = matplotlib.colormaps["viridis"]
    return [matplotlib.colors.to_hex(cmap(0.1 + 0.8 * k / (n - 1))) for k in range(n)]


def _draw_asv(ax: Axes, asv: BorderPlan, size_m: float) -> None:
    path = np.asarray(asv.path.coords)[:, :2] if not asv.path.is_empty else np.zeros((0, 2))
    if len(path):
        shown = decimated(path)
        ax.plot(shown[:, 0], shown[:, 1], color=ASV_COLOUR, lw=1.6, zorder=5, alpha=0.9)
    xy = np.array([(w.east_m, w.north_m) for w in asv.waypoints]).reshape(-1, 2)
    if len(xy):
        dots = decimated(xy, MAX_PATH_VERTICES // 4)
        ax.plot(dots[:, 0], dots[:, 1], "s", ms=4, mfc="white", mec=ASV_COLOUR, zorder=7)
        _aim_ticks(ax, asv, xy, size_m)
    _arrows(ax, path, ASV_COLOUR, size_m)
    _labels(ax, xy, ASV_COLOUR, -size_m * 0.6)


def _aim_ticks(ax: Axes, asv: BorderPlan, xy: np.ndarray, size_m: float) -> None:
    """A short orange tick from ASV waypoints (every k-th on a big plan) in the sprinkler's aim direction."""
    delta = np.roll(xy, -1, axis=0) - xy
    aim = np.array([np.nan if w.aim_deg is None else w.aim_deg for w in asv.waypoints], float)
    keep = np.isfinite(aim) & (np.hypot(delta[:, 0], delta[:, 1]) > 0)
    keep &= np.arange(len(xy)) % max(1, -(-len(xy) // (MAX_PATH_VERTICES // 4))) == 0
    bearing = np.arctan2(delta[keep, 0], delta[keep, 1]) + np.radians(aim[keep])  # clockwise from north
    tips = xy[keep] + size_m * 0.6 * np.column_stack([np.sin(bearing), np.cos(bearing)])
    if len(tips):
        ax.add_collection(LineCollection(np.stack([xy[keep], tips], axis=1), colors="#ff9f1c", linewidths=1.4,
                                         zorder=6), autolim=False)


def _draw_asv_approaches(ax: Axes, plan: Plan) -> None:
    """Dashed red line from each ASV's start to its first waypoint (the mission's first leg)."""
    first = {a.vehicle_id: a.waypoints[0] for a in plan.asv if a.waypoints}
    for point in launch_points(plan):
        if point.role == "asv_start" and point.vehicle_id in first:
            w = first[point.vehicle_id]
            ax.plot([point.east_m, w.east_m], [point.north_m, w.north_m], color=ASV_COLOUR, lw=1.0,
                    ls=(0, (2, 2)), zorder=4)


def _draw_launches(ax: Axes, plan: Plan) -> None:
    _draw_asv_approaches(ax, plan)
    for point in launch_points(plan):
        vehicle_id, east, north, is_uav = point.vehicle_id, point.east_m, point.north_m, point.role == "uav_home"
        ax.plot(east, north, "^" if is_uav else "D", ms=12 if is_uav else 8, color=UAV_COLOUR if is_uav else ASV_COLOUR,
                mec="black", zorder=10 if is_uav else 11)
        ax.annotate(f"{vehicle_id} {'home' if is_uav else 'start'}", xy=(east, north),
                    xytext=(-8, -14) if is_uav else (8, -14), ha="right" if is_uav else "left",
                    textcoords="offset points", fontsize=8, zorder=9)


# ----------------------------------------------------------------------------- furniture


def nice_length_m(span_m: float) -> float:
    """A round scale-bar length near a fifth of ``span_m`` (1, 2 or 5 x 10^k metres)."""
    target = max(span_m / 5.0, 1e-3)
    power = 10 ** math.floor(math.log10(target))
    return float(max(m * power for m in (1, 2, 5) if m * power <= target))


def _scale_bar(ax: Axes, span_m: float) -> None:
    length = nice_length_m(span_m)
    label = f"{length / 1000:g} km" if length >= 1000 else f"{length:g} m"
    bar = AnchoredSizeBar(ax.transData, length, label, loc="lower left", pad=0.6, sep=4, frameon=True,
                          size_vertical=span_m / 250.0)
    bar.patch.set_alpha(0.8)
    ax.add_artist(bar)


def _north_arrow(ax: Axes) -> None:
    ax.annotate("N", xy=(0.96, 0.95), xytext=(0.96, 0.85), xycoords="axes fraction", ha="center",
                fontsize=11, fontweight="bold",
                arrowprops={"arrowstyle": "-|>", "color": "black", "lw": 1.5})


def _legend(ax: Axes, plan: Plan) -> None:
    handles = [Patch(facecolor=OIL_COLOUR, alpha=0.6, edgecolor="black", label="oil slick")]
    if plan.uav:
        handles.append(Patch(facecolor=SPRAY_COLOUR, alpha=0.35, label="sprayed area (UAV swaths)"))
        handles += _sortie_handles(plan)
        handles.append(Line2D([], [], color=UAV_COLOUR, lw=0.9, ls=(0, (4, 2)), label="UAV transit (sprayer off)"))
    if plan.asv:
        handles += [Line2D([], [], color=ASV_COLOUR, lw=1.6, marker="s", mfc="white", label="ASV loop + waypoints"),
                    Line2D([], [], color=ASV_COLOUR, lw=1.0, ls=(0, (2, 2)), label="ASV approach from start"),
                    Line2D([], [], color="#ff9f1c", lw=1.4, label="sprinkler aim")]
    if launch_points(plan):
        handles += [Line2D([], [], ls="", marker="^", ms=8, color=UAV_COLOUR, mec="black", label="UAV home"),
                    Line2D([], [], ls="", marker="D", ms=7, color=ASV_COLOUR, mec="black", label="ASV start")]
    ax.legend(handles=handles, loc="upper left", fontsize=8, framealpha=0.9)


def _sortie_handles(plan: Plan) -> list[Line2D]:
    """One legend entry per sortie when there are a few, else one for all spray legs."""
    n_sorties = sum(len(u.sorties) for u in plan.uav)
    if len(plan.uav) != 1 or n_sorties <= 1:
        return [Line2D([], [], color=UAV_COLOUR, lw=1.8, label=f"UAV spray legs ({n_sorties} sortie(s))")]
    if n_sorties > 6:
        first, last = _sortie_colours(n_sorties)[0], _sortie_colours(n_sorties)[-1]
        return [Line2D([], [], color=first, lw=1.8, label=f"spray legs, sortie 1 (dark) ..."),
                Line2D([], [], color=last, lw=1.8, label=f"... sortie {n_sorties} (light)")]
    return [Line2D([], [], color=c, lw=1.8, label=f"spray legs, sortie {k + 1}")
            for k, c in enumerate(_sortie_colours(n_sorties))]


def _title(ax: Axes, plan: Plan) -> None:
    name = plan.spill.name or "slick"
    lines = [f"{name} - {plan.spill.area_m2 / 1e4:.2f} ha"]
    lines += [uav_summary(u) for u in plan.uav] + [asv_summary(a) for a in plan.asv]
    ax.set_title(lines[0], fontsize=12, fontweight="bold", loc="left", pad=8 + 12 * (len(lines) - 1))
    ax.text(0.0, 1.005, "\n".join(lines[1:]), transform=ax.transAxes, fontsize=8.5, va="bottom", ha="left")


# ----------------------------------------------------------------------------- figure


def _extent(plan: Plan) -> tuple[float, float, float, float]:
    xs, ys = [], []
    for geom in [plan.spill.geometry, *[u.path for u in plan.uav], *[a.path for a in plan.asv]]:
        if not geom.is_empty:
            minx, miny, maxx, maxy = geom.bounds
            xs += [minx, maxx]
            ys += [miny, maxy]
    for point in launch_points(plan):
        xs.append(point.east_m)
        ys.append(point.north_m)
    return min(xs), min(ys), max(xs), max(ys)


def _margins(fig: Figure, title_lines: int) -> None:
    """Fixed margins in inches (what tight_layout found, without the extra draw it costs): room for the
    axis labels and the title's lines."""
    width_in, height_in = fig.get_size_inches()
    fig.subplots_adjust(left=0.85 / width_in, right=1 - 0.15 / width_in, bottom=0.65 / height_in,
                        top=1 - (0.4 + 0.2 * title_lines) / height_in)


def plan_figure(plan: Plan, path: str | Path, dpi: int = 150) -> Path:
    """Draw ``plan`` into a PNG at ``path``; returns the path."""
    minx, miny, maxx, maxy = _extent(plan)
    span_m = max(maxx - minx, maxy - miny, 1.0)
    margin = 0.08 * span_m
    size_m = span_m / 40.0
    aspect = (maxy - miny + 3.5 * margin) / max(maxx - minx + 2 * margin, 1.0)
    fig = Figure(figsize=(11, min(max(11 * aspect + 1.5, 6.5), 13)))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    try:
        _draw_spill(ax, plan)
        for uav in plan.uav:
            _draw_uav(ax, uav, size_m)
        for asv in plan.asv:
            _draw_asv(ax, asv, size_m)
        _draw_launches(ax, plan)
        ax.set_xlim(minx - margin, maxx + margin)
        ax.set_ylim(miny - margin, maxy + margin * 2.5)  # room for the legend
        ax.set_aspect("equal")
        ax.set_xlabel(f"east (m) from {plan.spill.frame.lat0:.5f} N, {plan.spill.frame.lon0:.5f} E")
        ax.set_ylabel("north (m)")
        ax.grid(True, lw=0.3, alpha=0.5)
        ax.set_facecolor("#e8f1f8")
        _scale_bar(ax, span_m)
        _north_arrow(ax)
        _legend(ax, plan)
        _title(ax, plan)
        _margins(fig, 1 + len(plan.uav) + len(plan.asv))
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(path, dpi=dpi, pil_kwargs={"compress_level": 3})  # zlib level 3: a third of the encoding time
    finally:
        fig.clear()
    return path
