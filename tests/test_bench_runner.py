"""``python -m bench``: every benchmark runs though one exits early, failures are reported, the exit status
says so, and the committed bench/results/ is written only when asked."""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "bench" / "results"

EXITS = """import sys
print("bench_a ran")
sys.exit(1)
"""

WRITES = """from pathlib import Path
from bench.common import write_result
Path(__file__).with_name("b_ran").write_text("yes")
write_result("tiny_b", {"value": 42})
"""


def _snapshot(folder: Path) -> dict[str, str]:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(folder.iterdir()) if p.is_file()}


def _run(*args: str, env: dict[str, str] | None = None) -> subprocess.CompletedProcess[str]:
    base = {k: v for k, v in os.environ.items() if k not in ("BENCH_SAVE", "BENCH_OUT")}
    return subprocess.run([sys.executable, "-m", "bench", *args], cwd=ROOT, capture_output=True, text=True,
                          timeout=300, env={**base, **(env or {})})


@pytest.fixture()
def benches(tmp_path: Path) -> Path:
    folder = tmp_path / "benches"
    folder.mkdir()
    (folder / "bench_a.py").write_text(EXITS)
    (folder / "bench_b.py").write_text(WRITES)
    return folder


def test_a_benchmark_that_exits_does_not_stop_the_others(benches: Path, tmp_path: Path) -> None:
    before = _snapshot(RESULTS)
    out = tmp_path / "out"
    proc = _run("--dir", str(benches), "--out", str(out))
    assert proc.returncode == 1, proc.stdout + proc.stderr
    assert "bench_a ran" in proc.stdout
    assert "bench_a FAILED (exit status 1)" in proc.stdout
    assert (benches / "b_ran").read_text() == "yes"               # the second ran after the first exited
    assert json.loads((out / "tiny_b.json").read_text())["value"] == 42
    assert f"wrote {out / 'tiny_b.json'}" in proc.stdout          # it says where the result went
    assert "1 of 2 failed: bench_a" in proc.stderr
    assert _snapshot(RESULTS) == before                           # nothing tracked was touched
    assert not (RESULTS / "tiny_b.json").exists()


def test_all_passing_exits_zero_and_one_can_be_picked(benches: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    proc = _run("--dir", str(benches), "bench_b", env={"BENCH_OUT": str(out)})
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "bench_a ran" not in proc.stdout
    assert (out / "tiny_b.json").is_file()


def test_an_unknown_benchmark_is_named(benches: Path) -> None:
    proc = _run("--dir", str(benches), "bench_nope")
    assert proc.returncode == 2
    assert "no benchmark bench_nope" in proc.stderr and "bench_a, bench_b" in proc.stderr
    assert not (benches / "b_ran").exists()
