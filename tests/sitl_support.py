"""The real autopilots for the ``sitl`` test tier: PX4 v1.16 SITL and ArduRover 4.5.7 SITL from ../shared.

Each start is a fresh vehicle in its own work folder under the test's ``tmp_path``; the process is
the autopilot itself (the launch scripts ``exec``), stopped by PID. Instance numbers are claimed with
a lock file under the system temp folder, so tests of several checkouts (or several developers) on one
machine never share an instance's ports. The console is kept in ``WORKDIR/console.log``; the tier's
conftest attaches its tail to the report of a failed test.

The tier skips (with the reason) only where the autopilot is absent; with ``CI=true`` and the
autopilot present, nothing skips.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import signal
import socket
import subprocess
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Iterator

import pytest

from support import SHARED

PX4_DIR = SHARED / "px4-sitl"
ARDU_DIR = SHARED / "ardupilot-sitl"
LOCK_DIR = Path(tempfile.gettempdir()) / "groundstation-sitl-locks"
#: PX4 instance I sends its API link to 14540 + I; 14550 is every instance's ground-station port, so
#: instance 10 (14550) is never used; 0 and 1 are left to the acceptance run's fixed ports (14540, 14541).
PX4_INSTANCES = tuple(i for i in range(2, 40) if i != 10)
ARDU_INSTANCES = tuple(range(1, 30))
#: Every running autopilot, by the pytest node id of the module (or test) that started it: the
#: conftest reads it to attach consoles to failed tests.
RUNNING: dict[str, list["Autopilot"]] = {}


def require(path: Path, what: str) -> Path:
    launcher = path / ("run-px4" if path == PX4_DIR else "run-ardurover")
    if not launcher.exists():
        pytest.skip(f"{what} not found at {launcher} (checkout without ../shared)")
    return launcher


def _udp_free(port: int) -> bool:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        try:
            s.bind(("0.0.0.0", port))
        except OSError:
            return False
    return True


@dataclass
class Claim:
    instance: int
    handle: IO[str]

    def release(self) -> None:
        with contextlib.suppress(OSError):
            fcntl.flock(self.handle, fcntl.LOCK_UN)
            self.handle.close()


def claim_instance(kind: str, candidates: tuple[int, ...], port_of: "callable[[int], int] | None" = None) -> Claim:
    """An instance number nobody else on this machine holds (lock file), whose listening port is free."""
    LOCK_DIR.mkdir(parents=True, exist_ok=True)
    for instance in candidates:
        handle = open(LOCK_DIR / f"{kind}-{instance}.lock", "w")
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.close()
            continue
        if port_of is not None and not _udp_free(port_of(instance)):
            fcntl.flock(handle, fcntl.LOCK_UN)
            handle.close()
            continue
        return Claim(instance, handle)
    raise RuntimeError(f"no free {kind} SITL instance among {candidates}")


@contextlib.contextmanager
def fixed_ports(owner: str, wait_s: float = 1200.0) -> "Iterator[None]":
    """Hold the fixed ports the acceptance runs use (PX4 instance 0: 14540, 14550; the ASV's 14541) while the
    body runs: ``make test`` runs the PX4 and the boat lanes side by side, and the two whole operations must
    never overlap. Waits up to ``wait_s`` for the other one, saying so."""
    LOCK_DIR.mkdir(parents=True, exist_ok=True)
    with open(LOCK_DIR / "fixed-ports.lock", "w") as handle:
        deadline, said = time.monotonic() + wait_s, False
        while True:
            try:
                fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except OSError:
                if time.monotonic() > deadline:
                    raise TimeoutError(f"{owner}: the fixed ports 14540/14541/14550 stayed taken for {wait_s:.0f} s")
                if not said:
                    print(f"{owner}: waiting for the fixed ports (another whole operation is running)", flush=True)
                    said = True
                time.sleep(1.0)
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


@dataclass
class Autopilot:
    """One running SITL autopilot process; ``console`` is its stdout + stderr file."""

    name: str
    args: list[str]
    workdir: Path
    instance: int
    claim: Claim | None = None
    proc: subprocess.Popen[bytes] | None = None
    started_at: float = 0.0
    extra_env: dict[str, str] = field(default_factory=dict)

    @property
    def console(self) -> Path:
        return self.workdir / "console.log"

    def start(self) -> "Autopilot":
        self.workdir.mkdir(parents=True, exist_ok=True)
        env = dict(os.environ)
        env.setdefault("XDG_CACHE_HOME", str(Path.home() / ".cache"))
        env.update(self.extra_env)
        out = open(self.console, "ab")
        self.proc = subprocess.Popen(self.args, stdout=out, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                     env=env, cwd=self.workdir, start_new_session=True)
        out.close()
        self.started_at = time.monotonic()
        return self

    def console_text(self) -> str:
        try:
            return self.console.read_text(errors="replace")
        except OSError:
            return ""

    def console_tail(self, lines: int = 150) -> str:
        return "\n".join(self.console_text().splitlines()[-lines:])

    def wait_console(self, needle: str, timeout_s: float) -> None:
        """Wait until ``needle`` shows on the console; fail with its tail if it does not, or the process ends."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if needle in self.console_text():
                return
            if self.proc is not None and self.proc.poll() is not None:
                raise RuntimeError(f"{self.name} exited with {self.proc.returncode} before {needle!r}:\n"
                                   f"{self.console_tail(60)}")
            time.sleep(0.2)
        raise TimeoutError(f"{self.name}: no {needle!r} on its console within {timeout_s:.0f} s:\n"
                           f"{self.console_tail(60)}")

    def alive(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def stop(self, timeout_s: float = 10.0) -> None:
        """SIGTERM by PID (the autopilot itself), SIGKILL after ``timeout_s``; release the instance."""
        if self.proc is not None and self.proc.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.kill(self.proc.pid, signal.SIGTERM)
            try:
                self.proc.wait(timeout_s)
            except subprocess.TimeoutExpired:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait(5.0)
        if self.claim is not None:
            self.claim.release()
            self.claim = None


@dataclass
class Px4Sitl(Autopilot):
    """PX4 v1.16 SITL (SIH quadrotor): MAVSDK's port ``api_port``, system id ``sysid``."""

    home: tuple[float, float] = (0.0, 0.0)
    speed: float = 4.0

    @property
    def api_port(self) -> int:
        return 14540 + self.instance

    @property
    def api_url(self) -> str:
        return f"udpin://0.0.0.0:{self.api_port}"

    @property
    def sysid(self) -> int:
        return 1 + self.instance

    def wait_ready(self, timeout_s: float = 60.0) -> "Px4Sitl":
        """Until PX4 says "Ready for takeoff!" (its GPS home is set)."""
        self.wait_console("Ready for takeoff!", timeout_s)
        return self


def start_px4(workdir: Path, home: tuple[float, float], speed: float = 4.0, instance: int | None = None,
              owner: str = "") -> Px4Sitl:
    """A fresh PX4 SITL, started and ready; ``instance`` None claims a free one (see :data:`PX4_INSTANCES`)."""
    launcher = require(PX4_DIR, "real PX4 SITL")
    claim = None
    if instance is None:
        claim = claim_instance("px4", PX4_INSTANCES, port_of=lambda i: 14540 + i)
        instance = claim.instance
    args = [str(launcher), "--home", f"{home[0]:.7f},{home[1]:.7f}", "--speed", f"{speed:g}",
            "--instance", str(instance), "--workdir", str(workdir)]
    px4 = Px4Sitl(name=f"PX4 SITL instance {instance}", args=args, workdir=workdir, instance=instance,
                  claim=claim, home=home, speed=speed)
    RUNNING.setdefault(owner, []).append(px4)
    px4.start()
    try:
        px4.wait_ready()
    except BaseException:
        px4.stop()
        raise
    return px4


@dataclass
class ArduRoverSitl(Autopilot):
    """ArduRover 4.5.7 SITL (motor boat); SERIAL0 goes to ``out`` (e.g. ``udpclient:127.0.0.1:PORT``)."""

    sysid: int = 1
    speed: float = 4.0


def start_ardurover(workdir: Path, home: tuple[float, float], out: str, speed: float = 4.0, sysid: int = 1,
                    instance: int | None = None, extra: tuple[str, ...] = (), owner: str = "") -> ArduRoverSitl:
    """A fresh ArduRover SITL boat; home altitude 1 m (0 m makes 4.5.7 repeat "Field Elevation Set")."""
    launcher = require(ARDU_DIR, "real ArduRover SITL")
    claim = None
    if instance is None:
        claim = claim_instance("ardurover", ARDU_INSTANCES, port_of=lambda i: 5501 + 10 * i)
        instance = claim.instance
    args = [str(launcher), "--home", f"{home[0]:.7f},{home[1]:.7f},1,0", "--speed", f"{speed:g}",
            "--instance", str(instance), "--out", out, "--sysid", str(sysid), "--workdir", str(workdir), *extra]
    boat = ArduRoverSitl(name=f"ArduRover SITL instance {instance}", args=args, workdir=workdir, instance=instance,
                         claim=claim, sysid=sysid, speed=speed)
    RUNNING.setdefault(owner, []).append(boat)
    boat.start()
    return boat
