"""``groundstation serve``: the token is generated on first start, stored 0600, printed once."""

from __future__ import annotations

import os
import stat
import subprocess
import sys
import time
from pathlib import Path

import httpx
import pytest

ROOT = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.timeout(120)
from support import free_tcp_port


def _serve_once(data_dir: Path) -> tuple[str, int]:
    port = free_tcp_port()
    env = {k: v for k, v in os.environ.items() if not k.startswith("GROUNDSTATION_")}
    proc = subprocess.Popen([sys.executable, "-m", "groundstation", "serve", "--port", str(port),
                             "--data-dir", str(data_dir)], cwd=ROOT, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            try:
                if httpx.get(f"http://127.0.0.1:{port}/api/health", timeout=2).status_code == 200:
                    break
            except httpx.HTTPError:
                time.sleep(0.2)
        else:
            raise AssertionError("serve did not come up")
        token = (data_dir / "token").read_text().strip()
        # a token in a URL (the dashboard's ?token= link, a careless script) must not reach the log
        httpx.get(f"http://127.0.0.1:{port}/?token={token}", timeout=5)
        httpx.get(f"http://127.0.0.1:{port}/api/health?token={token}&x=1", timeout=5)
        r = httpx.post(f"http://127.0.0.1:{port}/api/spills", json={}, timeout=5,
                       headers={"Authorization": f"Bearer {token}"})
        assert r.status_code == 400            # authorised, and the empty body is refused with a reason
    finally:
        proc.terminate()
        out, err = proc.communicate(timeout=30)
    return err + out, proc.returncode


def test_token_printed_once_and_kept_0600(tmp_path: Path) -> None:
    data = tmp_path / "data"
    first, code = _serve_once(data)
    token = (data / "token").read_text().strip()
    assert "New API token" in first and token in first
    assert stat.S_IMODE(os.stat(data / "token").st_mode) == 0o600
    assert first.count(token) == 1                    # printed once, in the banner; not in the access log
    assert '"GET /api/health HTTP/1.1" 200' in first  # the access log is on, its query strings dropped
    second, _ = _serve_once(data)
    assert token not in second and "New API token" not in second
    assert (data / "groundstation.sqlite3").exists()
