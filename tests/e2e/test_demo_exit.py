"""``groundstation demo --headless --speed 10`` exits quietly: status 0, no traceback, no task left running
or failing unseen, and no temporary folder left behind (it runs with a TMPDIR of its own, so the check is exact)."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

#: What a clean exit never prints (asyncio's tracebacks, a supervisor outliving the fleet or the store).
NEVER = ("Traceback", "did not stop", "never retrieved", "Exception in callback", "CancelledError",
         "Cannot operate on a closed database", "unhandled exception")


def _command() -> list[str]:
    script = Path(sys.executable).with_name("groundstation")      # the installed console script
    return [str(script)] if script.is_file() else [sys.executable, "-m", "groundstation"]


@pytest.mark.e2e
@pytest.mark.timeout(700)
def test_headless_demo_exits_cleanly(tmp_path: Path) -> None:
    private_tmp = tmp_path / "tmp"
    private_tmp.mkdir()
    env = {**os.environ, "TMPDIR": str(private_tmp)}
    proc = subprocess.run([*_command(), "demo", "--headless", "--speed", "10", "--port", "0", "--no-browser",
                           "--timeout-s", "560"],      # generous: the machine is shared and busy
                          cwd=ROOT, env=env, capture_output=True, text=True, timeout=660)
    output = proc.stdout + proc.stderr
    assert proc.returncode == 0, output[-4000:]
    summary = next(json.loads(line) for line in proc.stdout.splitlines() if line.startswith('{"completed"'))
    assert summary["completed"] is True
    for text in NEVER:
        assert text not in output, f"{text!r} in the demo's output:\n{output[-4000:]}"
    data_dir = re.search(r"data in (\S+)", proc.stderr)
    assert data_dir is not None and Path(data_dir.group(1)).parent == private_tmp   # the default: a temporary one
    assert sorted(os.listdir(private_tmp)) == [], "left behind in TMPDIR"
    assert "demo: shut down in" in proc.stderr
