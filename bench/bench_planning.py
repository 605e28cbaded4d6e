"""Planning benchmark: UAV + ASV planning time against vertex count, and the coverage acceptance figures.

Run: ``.venv/bin/python bench/bench_planning.py`` (writes bench_planning.json into out/bench, or into
bench/results with ``BENCH_SAVE=1``: :mod:`bench.common`); ``--f2c`` runs the Fields2Cover section alone
(bench_planning_f2c.json). ``python -m bench bench_planning`` runs it among the others.

1. Scaling: the 268 ha large-slick outline resampled to 100 ... 100,000 vertices
   (points evenly spaced along its perimeter); median wall time of the UAV plan
   (``plan_coverage``: angle search, legs, order, sorties, metrics) and of the ASV
   plan (``contour.plan_asv_team``, offset method); growth exponent fitted on
   log-log for n >= 1,000, and against n log n.
2. The 4,000-vertex large-slick as shipped: UAV + ASV <= 100 ms; 100,000 vertices <= 2 s.
3. ``groundstation plan`` end to end on the large slick (a subprocess each: start-up, reading, planning,
   writing every file, the figure), median wall time with the figure against the same run with
   ``--no-figure`` measured alongside (the ratio is what the figure costs); target <= 3 s with the figure.
   ``--cli`` runs this section alone (bench_planning_cli.json).
4. Acceptance on the five scenarios (layers vs boustrophedon, same launch) and the
   Fields2Cover reference (route length ratio, coverage; the coverage-target mode at 99.5 %).

Reference measured in the same run: the thesis' layers planner on the same input
(a ratio of planning times), and one shapely ``buffer`` of the outline (machine speed).
"""

from __future__ import annotations

import json
import math
import os
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import shapely
from shapely.geometry import Polygon, shape

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.common import SHARED, write_result  # noqa: E402
from groundstation.io.spill import read_spill  # noqa: E402
from groundstation.model import ROAZ_II, STORK_I, BorderParams, CoverageParams, Spill  # noqa: E402
from groundstation.planning.coverage import (boustrophedon_legs, plan_coverage,  # noqa: E402
                                             route_length_objective, swath_union)
from groundstation.planning.metrics import as_multipolygon, leg_lengths_m  # noqa: E402
from groundstation.planning.team import plan_operation  # noqa: E402

SCENARIOS = ("thesis-blob", "geometric-forms", "u-shape", "slick-with-hole", "large-slick")
VERTEX_COUNTS = (100, 300, 1000, 3000, 10_000, 30_000, 100_000)
F2C_ROUTE_M = {"a_ellipse": 10_200.0, "b_U_concave": 16_995.0, "c_hole": 12_519.0}
F2C_SWATH_M = 8.0
#: Outline simplification tolerance of the "simplified" operation timing (0.025 L, well below kappa = 10 m).
SIMPLIFY_M = 0.2
F2C_COVERAGE = {"a_ellipse": 0.9894, "b_U_concave": 0.9951, "c_hole": 0.9812}


def median_s(fn: Callable[[], Any], repeats: int) -> tuple[float, float]:
    """Median wall time and median process CPU time of ``repeats`` calls (after one warm-up call).

    The machine is shared: CPU time is what the planner itself costs, wall time includes waiting.
    """
    fn()
    wall, cpu = [], []
    for _ in range(repeats):
        w0, c0 = time.perf_counter(), time.process_time()
        fn()
        wall.append(time.perf_counter() - w0)
        cpu.append(time.process_time() - c0)
    return statistics.median(wall), statistics.median(cpu)


def resampled(poly: Polygon, n_vertices: int) -> Polygon:
    """The polygon's exterior resampled to ``n_vertices`` points evenly spaced along its perimeter."""
    ring = poly.exterior
    d = np.linspace(0.0, ring.length, n_vertices, endpoint=False)
    return Polygon(shapely.get_coordinates(shapely.line_interpolate_point(ring, d)))


def asv_planner() -> Callable[..., Any] | None:
    try:
        from groundstation.planning.contour import plan_asv_team
    except ImportError:
        return None
    return plan_asv_team


def launch_points(geom: shapely.Geometry) -> tuple[tuple[float, float], tuple[float, float]]:
    """UAV launch at the slick's centroid (from a vessel), ASV start 100 m south of it."""
    cx, cy = np.array(geom.centroid.coords)[0]
    return (float(cx), float(cy)), (float(cx), float(geom.bounds[1] - 100.0))


def time_plans(spill: Spill, repeats: int) -> dict[str, float]:
    """Median UAV, ASV and layers-baseline planning times for one spill, in ms (wall and CPU)."""
    uav_launch, asv_start = launch_points(spill.geometry)
    jobs: dict[str, Callable[[], Any]] = {
        "uav": lambda: plan_coverage(spill, STORK_I, CoverageParams(), uav_launch),
        "layers": lambda: plan_coverage(spill, STORK_I, CoverageParams(method="layers"), uav_launch),
        "buffer": lambda: spill.geometry.buffer(10.0),
    }
    plan_asv = asv_planner()
    if plan_asv is not None:
        jobs["asv"] = lambda: plan_asv(spill, [ROAZ_II], BorderParams(), [asv_start])
    out: dict[str, float] = {}
    for name, job in jobs.items():
        wall, cpu = median_s(job, repeats)
        out[f"{name}_ms"], out[f"{name}_cpu_ms"] = 1e3 * wall, 1e3 * cpu
    if plan_asv is not None:
        out["uav_asv_ms"] = out["uav_ms"] + out["asv_ms"]
        out["uav_asv_cpu_ms"] = out["uav_cpu_ms"] + out["asv_cpu_ms"]
    out["uav_over_buffer"] = out["uav_cpu_ms"] / max(out["buffer_cpu_ms"], 1e-3)
    if plan_asv is not None:
        out.update(_operation(spill, repeats))
    return out


def _operation(spill: Spill, repeats: int) -> dict[str, float]:
    """``plan_operation`` (one UAV + one ASV) on the outline simplified by SIMPLIFY_M, and the plans
    measured against the exact outline."""
    from groundstation.planning.metrics import border_metrics

    uav_launch, asv_start = launch_points(spill.geometry)
    def run() -> Any:
        return plan_operation(spill, [STORK_I], [ROAZ_II], CoverageParams(), BorderParams(), [uav_launch],
                              [asv_start], simplify_m=SIMPLIFY_M)
    wall, cpu = median_s(run, repeats)
    plan = run()
    covered = shapely.intersection(spill.geometry, plan.uav[0].swaths, grid_size=1e-6).area / spill.area_m2
    loop = np.array([(w.east_m, w.north_m) for w in plan.asv[0].waypoints])
    border = border_metrics(spill.geometry, loop, BorderParams().border_offset_m)
    return {"simplified_uav_asv_ms": 1e3 * wall, "simplified_uav_asv_cpu_ms": 1e3 * cpu,
            "simplified_coverage_of_exact_oil": covered,
            "simplified_asv_clearance_min_m": border["clearance_min_m"],
            "simplified_asv_offset_error_mean_m": border["waypoint_offset_error_mean_m"],
            "simplified_asv_encloses_exact_oil": border["encloses_oil"],
            "simplified_asv_crosses_exact_oil": border["crosses_oil"]}


def growth_exponent(n: np.ndarray, t: np.ndarray) -> float:
    """Least-squares slope of log t against log n."""
    return float(np.polyfit(np.log(n), np.log(t), 1)[0])


def scaling(base: Spill) -> dict[str, Any]:
    rows = []
    for n in VERTEX_COUNTS:
        spill = Spill(geometry=as_multipolygon(resampled(base.polygons[0], n)), frame=base.frame, name=f"n={n}")
        row = {"vertices": n, **time_plans(spill, repeats=5 if n <= 10_000 else 3)}
        rows.append(row)
        print(json.dumps(row), flush=True)
    big = [r for r in rows if r["vertices"] >= 1000]
    n = np.array([r["vertices"] for r in big], float)
    fits: dict[str, Any] = {}
    for key in ("uav_cpu_ms", "asv_cpu_ms", "uav_asv_cpu_ms", "uav_ms", "asv_ms", "simplified_uav_asv_cpu_ms"):
        if all(key in r for r in big):
            t = np.array([r[key] for r in big])
            fits[key] = {"exponent": growth_exponent(n, t),
                         "exponent_of_n_log_n": growth_exponent(n, n * np.log(n)),
                         "ratio_t_over_nlogn_last_first": float((t[-1] / (n[-1] * math.log(n[-1])))
                                                                / (t[0] / (n[0] * math.log(n[0]))))}
    return {"rows": rows, "fit_n_ge_1000": fits}


def scenario_acceptance() -> list[dict[str, Any]]:
    out = []
    for name in SCENARIOS:
        spill = read_spill(SHARED / "scenarios" / f"{name}.geojson")
        minx, miny, maxx, _ = spill.geometry.bounds
        launch = ((minx + maxx) / 2, miny - 100.0) if name != "large-slick" else launch_points(spill.geometry)[0]
        m = {method: plan_coverage(spill, STORK_I, CoverageParams(method=method), launch).metrics  # type: ignore[arg-type]
             for method in ("layers", "boustrophedon")}
        row = {"scenario": name, "launch_enu": launch}
        for method, metrics in m.items():
            for key in ("coverage", "overspray", "mission_time_s", "path_length_m", "sorties", "spray_legs",
                        "turns", "product_kg", "sweep_angle_deg", "double_sprayed_m2"):
                row[f"{method}_{key}"] = metrics[key]
        row["overspray_reduction"] = 1.0 - m["boustrophedon"]["overspray"] / m["layers"]["overspray"]
        row["time_ratio"] = m["boustrophedon"]["mission_time_s"] / m["layers"]["mission_time_s"]
        out.append(row)
        print(json.dumps(row), flush=True)
    return out


REAL_SLICKS = ("noaa-nesdis/20160516_0013d.shp", "noaa-nesdis/20190417_2351.shp",
               "noaa-nesdis/Overflight1050_May14.shp", "ksat/RS2_20151116_Oil.gml")


def _legs_metrics(oil: shapely.Geometry, legs: Any, launch: np.ndarray) -> dict[str, float]:
    """Coverage, overspray and single-flight time (no payload limit) of ordered legs."""
    from groundstation.planning.coverage import mission_time_objective

    sprayed = swath_union(legs, CoverageParams().swath_m)
    covered = shapely.intersection(oil, sprayed, grid_size=1e-6).area
    return {"coverage": covered / oil.area, "overspray": 1.0 - covered / sprayed.area,
            "flight_time_s": mission_time_objective(legs.path_xy(), launch, STORK_I), "legs": len(legs)}


def real_outlines() -> list[dict[str, Any]]:
    """Layers vs boustrophedon on the real slick outlines, as one flight each (their size needs many
    launch points for the 25 min UAV, so sorties are not planned here)."""
    from groundstation.planning.coverage import SprayLegs, layers_coverage

    out = []
    swath = CoverageParams().swath_m
    for rel in REAL_SLICKS:
        spill = read_spill(SHARED / "data" / "slicks" / rel)
        launch = np.array(spill.geometry.centroid.coords)[0]
        t0 = time.perf_counter()
        bous = boustrophedon_legs(spill.geometry, swath, tuple(launch), STORK_I)
        plan_ms = 1e3 * (time.perf_counter() - t0)
        xy = shapely.get_coordinates(np.asarray(layers_coverage(spill.geometry, swath, 0.0), dtype=object))
        layers = SprayLegs(xy[0::2], xy[1::2], 0.0)
        row = {"slick": rel, "area_ha": spill.area_m2 / 1e4,
               "vertices": int(len(shapely.get_coordinates(spill.geometry))), "boustrophedon_plan_ms": plan_ms,
               "layers": _legs_metrics(spill.geometry, layers, launch),
               "boustrophedon": _legs_metrics(spill.geometry, bous, launch)}
        out.append(row)
        print(json.dumps(row), flush=True)
    return out


def _square_footprint(legs: Any, f2c_m: float) -> dict[str, float]:
    """What if the spray footprint were the thesis' L x L square under the UAV (not a flat-ended strip)?

    Each leg of the full-coverage, no-lead plan could then stop L/2 short at both ends
    and spray the same area; the route is re-measured in the same order.
    """
    d = legs.ends - legs.starts
    length = np.hypot(*d.T)
    cut = np.minimum(F2C_SWATH_M / 2.0, length / 2.0)[:, None] * d / np.maximum(length, 1e-12)[:, None]
    path = np.stack([legs.starts + cut, legs.ends - cut], 1).reshape(-1, 2)
    route_m = float(leg_lengths_m(path).sum())
    return {"route_m": route_m, "ratio_to_f2c": route_m / f2c_m}


#: Coverage target of issue #2's Fields2Cover comparison.
F2C_TARGET = 0.995


def _f2c_row(geom: shapely.Geometry, launch: tuple[float, float], f2c_m: float, **kwargs: Any) -> tuple[dict, Any]:
    """Route (first swath start -> last swath end, transits, no launch), coverage (strips of width L around
    every spray leg, metrics.coverage_metrics) and swath count of one boustrophedon_legs call."""
    from groundstation.planning.metrics import coverage_metrics, spray_footprints

    t0 = time.process_time()
    legs = boustrophedon_legs(geom, F2C_SWATH_M, launch, STORK_I, **kwargs)
    cpu_ms = 1e3 * (time.process_time() - t0)
    route_m = float(leg_lengths_m(legs.path_xy()).sum())
    covered = coverage_metrics(geom, spray_footprints(legs.starts, legs.ends, F2C_SWATH_M), legs.path_xy(),
                               legs.spray_on(), STORK_I)["coverage"]
    return ({"route_m": route_m, "ratio_to_f2c": route_m / f2c_m, "coverage": covered, "swaths": len(legs),
             "sweep_angle_deg": legs.sweep_angle_deg, "plan_cpu_ms": cpu_ms}, legs)


def _coverage_at_f2c_route(geom: shapely.Geometry, launch: tuple[float, float], f2c_m: float) -> dict[str, float]:
    """Highest coverage target (bisected, 0.98 ... 1) whose route is no longer than Fields2Cover's."""
    lo, hi, best = 0.98, 1.0, None
    for _ in range(8):
        mid = 0.5 * (lo + hi)
        row, _ = _f2c_row(geom, launch, f2c_m, objective=route_length_objective, lead_m=0.0, coverage_target=mid)
        if row["route_m"] <= f2c_m:
            lo, best = mid, row
        else:
            hi = mid
    return {"coverage_target": lo, **(best or {})}


def f2c_reference() -> list[dict[str, Any]]:
    """Route length first swath -> last swath, transits included, no launch transit; swath 8 m.

    ``default``: the default planner (mission time, lead L/4, 100 %); ``route_objective_no_lead``:
    100 % coverage, route objective, no lead; ``coverage_target_99_5``: the coverage-target mode
    (CoverageParams.coverage_target / boustrophedon_legs(coverage_target=0.995)), route objective,
    no lead, the sprayer on through the turns at the tips: issue #2's comparison
    (``..._sprayer_off_in_turns``: the same with the sprayer off on every transit, flat strips only); ``coverage_at_f2c_route``: the most our planner covers with a
    route no longer than Fields2Cover's.
    """
    out = []
    for name, f2c_m in F2C_ROUTE_M.items():
        data = json.loads((SHARED / "scenarios" / "reference" / f"{name}.geojson").read_text())
        geom = shape(data["features"][0]["properties"]["local_enu_m"])
        launch = (geom.centroid.x, geom.bounds[1] - 100.0)
        row: dict[str, Any] = {"slick": name, "f2c_route_m": f2c_m, "f2c_coverage": F2C_COVERAGE[name]}
        row["default"], _ = _f2c_row(geom, launch, f2c_m)
        row["route_objective_no_lead"], full = _f2c_row(geom, launch, f2c_m, objective=route_length_objective,
                                                        lead_m=0.0)
        row["coverage_target_99_5"], _ = _f2c_row(geom, launch, f2c_m, objective=route_length_objective,
                                                  lead_m=0.0, coverage_target=F2C_TARGET)
        row["coverage_target_99_5_sprayer_off_in_turns"], _ = _f2c_row(
            geom, launch, f2c_m, objective=route_length_objective, lead_m=0.0, coverage_target=F2C_TARGET,
            spray_turns=False)
        row["meets_issue_2"] = bool(row["coverage_target_99_5"]["coverage"] >= F2C_TARGET
                                    and row["coverage_target_99_5"]["ratio_to_f2c"] <= 1.0)
        row["coverage_at_f2c_route"] = _coverage_at_f2c_route(geom, launch, f2c_m)
        row["square_footprint_what_if"] = _square_footprint(full, f2c_m)
        out.append(row)
        print(json.dumps(row), flush=True)
    return out


#: The end-to-end target of `groundstation plan` on the large slick with its figure, seconds (idle machine).
CLI_TARGET_S = 3.0


def cli_end_to_end(repeats: int = 3) -> dict[str, Any]:
    """Median wall time of `groundstation plan large-slick --out D` with and without the figure, interleaved."""
    import subprocess
    import tempfile

    spill = SHARED / "scenarios" / "large-slick.geojson"
    times: dict[str, list[float]] = {"with_figure": [], "no_figure": []}
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(repeats):
            for key, extra in (("with_figure", []), ("no_figure", ["--no-figure"])):
                t0 = time.perf_counter()
                subprocess.run([sys.executable, "-m", "groundstation.cli", "plan", str(spill), "--out",
                                f"{tmp}/{key}{k}", *extra], check=True, capture_output=True)
                times[key].append(time.perf_counter() - t0)
    with_s, without_s = statistics.median(times["with_figure"]), statistics.median(times["no_figure"])
    return {"with_figure_s": with_s, "no_figure_s": without_s, "ratio_with_over_without": with_s / without_s,
            "target_with_figure_s": CLI_TARGET_S, "met": with_s <= CLI_TARGET_S, "runs_s": times,
            "load_average": list(os.getloadavg())}


def main() -> int:
    if "--cli" in sys.argv[1:]:  # the end-to-end CLI section alone (bench_planning_cli.json)
        row = cli_end_to_end()
        print(json.dumps(row), flush=True)
        write_result("bench_planning_cli", row)
        return 0
    if "--f2c" in sys.argv[1:]:  # the Fields2Cover section alone (bench_planning_f2c.json)
        write_result("bench_planning_f2c", {"fields2cover": f2c_reference(), "load_average": list(os.getloadavg())})
        return 0
    base = read_spill(SHARED / "scenarios" / "large-slick.geojson")
    shipped = time_plans(base, repeats=7)
    print("large-slick as shipped:", json.dumps(shipped), flush=True)
    result: dict[str, Any] = {
        "large_slick_4000_vertices": {**shipped, "target_uav_asv_ms": 100.0,
                                      "asv_included": asv_planner() is not None},
        "scaling": scaling(base),
        "scenarios": scenario_acceptance(),
        "real_outlines": real_outlines(),
        "fields2cover": f2c_reference(),
        "cli_large_slick": cli_end_to_end(),
        "notes": ["times are medians of wall time (_ms) and process CPU time (_cpu_ms) on the machine below, "
                  "shared with other jobs (load average recorded)",
                  "UAV plan includes angle search, legs, ordering, sorties and metrics",
                  "ASV plan is contour.plan_asv_team with the offset method (the border engineer's code)"],
    }
    result["load_average"] = list(os.getloadavg())
    write_result("bench_planning", result)
    return 0


if __name__ == "__main__":
    sys.exit(main())
