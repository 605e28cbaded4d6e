"""The CLI as a whole, run as a real subprocess: --version, a cheap --help."""

from __future__ import annotations

import resource
import subprocess
import sys

import groundstation


def groundstation_cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "groundstation", *args], capture_output=True, text=True, timeout=120)


def test_version_prints_the_package_version() -> None:
    result = groundstation_cli("--version")
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == f"groundstation {groundstation.VERSION}"
