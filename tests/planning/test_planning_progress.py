"""Planning progress: the core's report/sink (contextvar) and the shell's rate-limited stderr lines."""

from __future__ import annotations

import io
import threading

from shapely.geometry import box

from groundstation.commands.progress_sink import format_line, stderr_progress
from groundstation.geo import leixoes
from groundstation.model import ROAZ_II, BorderParams, Spill
from groundstation.planning import progress
from groundstation.planning.border import plan_asv_team
from groundstation.planning.metrics import as_multipolygon


def test_report_without_a_sink_does_nothing_and_a_sink_sees_every_report() -> None:
    progress.report("nobody", 1, 2)
    seen: list[tuple] = []
    with progress.sink(lambda *a: seen.append(a)):
        assert progress.active()
        progress.report("stage", 3, 10)
        progress.report("stage")
    assert not progress.active()
    progress.report("after", 1, 1)
    assert seen == [("stage", 3, 10), ("stage", None, None)]


def test_sinks_nest_and_other_threads_do_not_see_this_one() -> None:
    outer: list[tuple] = []
    inner: list[tuple] = []
    other: list[bool] = []
    with progress.sink(lambda *a: outer.append(a)):
        with progress.sink(lambda *a: inner.append(a)):
            progress.report("in", 1, 1)
            thread = threading.Thread(target=lambda: other.append(progress.active()))
            thread.start()
            thread.join()
        progress.report("out", 2, 2)
    assert inner == [("in", 1, 1)] and outer == [("out", 2, 2)] and other == [False]


class FakeClock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def test_stderr_progress_is_silent_at_first_then_at_most_every_interval() -> None:
    clock, out = FakeClock(), io.StringIO()
    with stderr_progress(min_interval_s=2.0, after_s=3.0, stream=out, clock=clock):
        for step in range(100):  # 0.25 s apart: 25 s in all
            progress.report("ASV loop 1/3", step, 100)
            clock.now += 0.25
    # the first line once 3 s have gone by (step 12), then one every 2 s (8 steps)
    assert out.getvalue().splitlines() == [f"planning: ASV loop 1/3 {step}/100" for step in range(12, 100, 8)]


def test_a_quick_plan_prints_nothing() -> None:
    out = io.StringIO()
    with stderr_progress(stream=out):
        progress.report("ASV loop", 1, 2)
    assert out.getvalue() == ""


def test_format_line() -> None:
    assert format_line("ASV transits", 2, None) == "planning: ASV transits 2"


def test_the_border_planner_reports_its_loops() -> None:
    spill = Spill(as_multipolygon(box(0, 0, 3000, 200).union(box(0, 400, 3000, 600))), leixoes(), "two")
    seen: list[tuple] = []
    with progress.sink(lambda *a: seen.append(a)):
        plan_asv_team(spill, [ROAZ_II], BorderParams(), [(0.0, -500.0)])
    stages = {s for s, _, _ in seen}
    assert {"ASV loop 1/2", "ASV loop 2/2", "ASV transits"} <= stages
    assert all(done is None or total is None or 0 <= done <= total for _, done, total in seen)


def test_each_new_stage_gets_its_line_and_counts_within_a_stage_are_rate_limited() -> None:
    clock, out = FakeClock(), io.StringIO()
    with stderr_progress(min_interval_s=2.0, after_s=0.0, stream=out, clock=clock):
        for stage in ("uav1 sorties", "writing plan.kml", "writing report.json"):
            for step in range(3):  # 0.1 s apart: well inside the interval
                progress.report(stage, step, 3)
                clock.now += 0.1
    assert out.getvalue().splitlines() == ["planning: uav1 sorties 0/3", "planning: writing plan.kml 0/3",
                                           "planning: writing report.json 0/3"]
