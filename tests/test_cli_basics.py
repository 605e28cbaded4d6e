"""The CLI as a whole, run as a real subprocess: --version, a cheap --help."""

from __future__ import annotations

import resource
import subprocess
import sys
import time
from pathlib import Path

import groundstation


def groundstation_cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "groundstation", *args], capture_output=True, text=True, timeout=120)


def test_version_prints_the_package_version() -> None:
    result = groundstation_cli("--version")
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == f"groundstation {groundstation.VERSION}"


#: What `groundstation --help` must not import: the numeric, imaging, geodesy, MAVLink and server stacks
#: (each command imports them when it runs).
HEAVY_MODULES = ("numpy", "cv2", "shapely", "pyproj", "scipy", "matplotlib", "pymavlink", "mavsdk", "lxml",
                 "shapefile", "fastapi", "uvicorn", "asyncio", "groundstation.sim", "groundstation.service",
                 "groundstation.planning", "groundstation.perception", "groundstation.geo", "groundstation.model")


def test_help_imports_no_heavy_module() -> None:
    probe = ("import sys, contextlib, io\n"
             "from groundstation.cli import build_parser\n"
             "parser = build_parser()\n"
             "with contextlib.redirect_stdout(io.StringIO()):\n"
             "    for argv in (['--help'], *[[name, '--help'] for name in ('plan', 'detect', 'sim', 'serve', 'replay')]):\n"
             "        try:\n"
             "            parser.parse_args(argv)\n"
             "        except SystemExit:\n"
             "            pass\n"
             "print(' '.join(sorted(sys.modules)))\n")
    result = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    loaded = set(result.stdout.split())
    heavy = sorted(m for m in loaded if any(m == h or m.startswith(h + ".") for h in HEAVY_MODULES))
    assert not heavy, f"--help imports {heavy}"


def test_help_costs_little_cpu() -> None:
    """Measured on the child alone (CPU, not wall time: a busy machine does not change it much); it was 0.55 s."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    result = groundstation_cli("--help")
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    assert result.returncode == 0 and "plan" in result.stdout
    cpu_s = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    assert cpu_s < 0.4, f"groundstation --help took {cpu_s:.2f} s of CPU"


def test_serve_on_an_existing_data_directory_says_where_the_token_is(tmp_path: Path) -> None:
    from support import free_tcp_port

    data = tmp_path / "data"
    data.mkdir()
    (data / "token").write_text("an-existing-token-of-enough-length\n")
    proc = subprocess.Popen([sys.executable, "-m", "groundstation", "serve", "--data-dir", str(data), "--port",
                             str(free_tcp_port())], stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True)
    lines: list[str] = []
    try:
        deadline = time.monotonic() + 120
        assert proc.stderr is not None
        while time.monotonic() < deadline:
            line = proc.stderr.readline()
            if not line:
                break
            lines.append(line.rstrip())
            if "groundstation service on" in line:
                break
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=60)
        except subprocess.TimeoutExpired:
            proc.kill()
    text = "\n".join(lines)
    assert f"API token: in {data / 'token'}" in text and f"cat {data / 'token'}" in text, text
    assert "an-existing-token-of-enough-length" not in text  # shown only when new
