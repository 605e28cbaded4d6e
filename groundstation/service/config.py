"""The service's configuration: frozen dataclasses read from a TOML or JSON file plus an injectable environment.

Nothing here is global: :func:`load_config` returns a :class:`ServiceConfig` that the caller
passes down. Precedence: defaults < file < environment (``GROUNDSTATION_*``) < explicit overrides.

Example ``groundstation.toml``::

    host = "127.0.0.1"
    port = 8080
    data_dir = "~/.local/share/groundstation"
    allowed_hosts = ["gcs.local"]   # Host names answered besides the bind address and localhost ("*": any)

    [tokens]                        # named operator tokens (the audit log names who sent each command)
    alice = "a-long-random-token-for-alice"

    [safety]
    max_altitude_m = 120
    operating_area = [[-8.74, 41.16], [-8.69, 41.16], [-8.69, 41.20], [-8.74, 41.20]]

    [[vehicles]]
    vehicle_id = "uav1"
    kind = "uav"
    url = "udp://:14540"

    [[vehicles]]
    vehicle_id = "asv1"
    kind = "asv"
    url = "udpin:0.0.0.0:14550"

    [camera]
    url = "udp://127.0.0.1:5600"
    latency_s = 0.15      # exposure -> arrival; each frame's pose is interpolated that much earlier

    [drift]               # the slick's drift: surface current + 3 % of the wind (both toward, ENU m/s)
    current_mps = [0.10, 0.05]
    wind_mps = [4.0, -2.0]
    max_start_delay_s = 30  # a mission moved for the drift must start within this of its upload
    estimate = true         # measure it from the camera instead, when the measurement is good enough
"""

from __future__ import annotations

import json
import math
import os
import re
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

from groundstation.errors import InputError
from groundstation.geo import LEIXOES_LAT, LEIXOES_LON

ENV_PREFIX = "GROUNDSTATION_"


@dataclass(frozen=True)
class VehicleConfig:
    """One vehicle the service talks to; ``url`` is its link's address (MAVSDK / pymavlink syntax)."""

    vehicle_id: str
    kind: str
    url: str
    home_lat_deg: float | None = None
    home_lon_deg: float | None = None
    sprinkler_aim_channel: int | None = None   # ASV: servo aiming the sprinkler (DO_SET_SERVO per leg)
    pump_channel: int | None = None            # ASV: servo switching the pump (on at the loop, off at the end)
    #: ASV: MAVLink 2 signing key, 64 hex digits, or a file holding it (the signing timestamps are then kept
    #: next to it in FILE.state.json, for replay protection across restarts). Not both.
    signing_key: str | None = None
    signing_key_file: str | None = None
    #: UAV: run the link (MAVSDK, in-process in mavsdk 4) in its own supervised process (links/isolated.py).
    isolated: bool = True


@dataclass(frozen=True)
class CameraConfig:
    """The UAV's video: a stream URL, a file or a folder (``url`` empty = no camera)."""

    url: str = ""
    vehicle_id: str = "uav1"
    #: Seconds from exposure to the frame's arrival here (encoder + network): poses are taken that much earlier.
    latency_s: float = 0.0


@dataclass(frozen=True)
class SafetyConfig:
    """Rules checked before any upload. ``operating_area`` is a lon/lat ring (empty = unlimited)."""

    operating_area: tuple[tuple[float, float], ...] = ()
    max_altitude_m: float = 120.0
    max_range_m: float = 3000.0


@dataclass(frozen=True)
class DriftConfig:
    """The slick's drift, from the forecast or observed forcing (``planning/drift.py``); zero = a still slick.

    Every mission is moved onto the slick as it will be when the vehicle gets there, at upload time.
    """

    current_mps: tuple[float, float] = (0.0, 0.0)     # surface current, toward (east, north)
    wind_mps: tuple[float, float] = (0.0, 0.0)        # wind at 10 m, toward (east, north)
    windage: float = 0.03
    deflection_deg: float = 0.0
    max_start_delay_s: float = 30.0
    #: Measure the drift from the camera (the slick's centre over the survey and mapping) and use it
    #: instead of the forcing when its 1-sigma error is at most ``max_sigma_mps`` over ``min_span_s``.
    estimate: bool = False
    max_sigma_mps: float = 0.02
    min_span_s: float = 20.0

    def drift(self) -> Any:
        from groundstation.planning.drift import forcing_drift

        return forcing_drift(self.current_mps, self.wind_mps, self.windage, self.deflection_deg)


@dataclass(frozen=True)
class ServiceConfig:
    host: str = "127.0.0.1"
    port: int = 8080
    data_dir: Path = Path("~/.local/share/groundstation")
    token: str | None = None
    token_file: Path | None = None
    #: Named tokens (name, token): each operator's commands are logged under the token's name.
    tokens: tuple[tuple[str, str], ...] = ()
    #: Host header names answered besides the bind address and localhost; "*" answers any (not advised).
    allowed_hosts: tuple[str, ...] = ()
    max_body_bytes: int = 20 * 1024 * 1024
    max_json_bytes: int = 1024 * 1024
    origin_lat_deg: float = LEIXOES_LAT
    origin_lon_deg: float = LEIXOES_LON
    auto: bool = False
    vehicles: tuple[VehicleConfig, ...] = ()
    camera: CameraConfig = field(default_factory=CameraConfig)
    safety: SafetyConfig = field(default_factory=SafetyConfig)
    drift: DriftConfig = field(default_factory=DriftConfig)
    link_timeout_s: float = 30.0
    link_lost_after_s: float = 3.0
    track_interval_s: float = 1.0
    static_dir: Path | None = None

    @property
    def db_path(self) -> Path:
        return self.data_dir / "groundstation.sqlite3"

    @property
    def token_path(self) -> Path:
        return self.token_file or self.data_dir / "token"


def default_data_dir(env: Mapping[str, str]) -> Path:
    """``$XDG_DATA_HOME/groundstation`` or ``~/.local/share/groundstation``."""
    base = env.get("XDG_DATA_HOME") or str(Path(env.get("HOME", "~")).expanduser() / ".local" / "share")
    return Path(base) / "groundstation"


def load_config(path: str | Path | None = None, env: Mapping[str, str] | None = None,
                **overrides: Any) -> ServiceConfig:
    """Defaults, then the file (``.toml`` or ``.json``), then ``GROUNDSTATION_*`` variables, then ``overrides``."""
    env = os.environ if env is None else env
    values: dict[str, Any] = {"data_dir": default_data_dir(env)}
    path = path or env.get(ENV_PREFIX + "CONFIG")
    if path:
        values.update(_read_file(Path(path)))
    values.update(_from_env(env))
    values.update({k: v for k, v in overrides.items() if v is not None})
    return config_from_mapping(values)


def config_from_mapping(values: Mapping[str, Any]) -> ServiceConfig:
    """Build a validated :class:`ServiceConfig` from plain values (file / env / overrides)."""
    known = {f.name for f in fields(ServiceConfig)}
    unknown = sorted(set(values) - known)
    if unknown:
        raise InputError(f"unknown configuration keys {unknown}; known keys are {sorted(known)}")
    kw = dict(values)
    kw["vehicles"] = tuple(_vehicle(v) for v in kw.get("vehicles", ()))
    kw["camera"] = _sub(CameraConfig, kw.get("camera", {}))
    safety = dict(kw.get("safety", {})) if not isinstance(kw.get("safety"), SafetyConfig) else kw["safety"]
    if isinstance(safety, dict):
        safety["operating_area"] = tuple(tuple(map(float, p)) for p in safety.get("operating_area", ()))
    kw["safety"] = _sub(SafetyConfig, safety)
    drift = kw.get("drift", {})
    if isinstance(drift, Mapping):
        drift = {k: _pair(f"drift.{k}", v) if k in ("current_mps", "wind_mps") else v for k, v in drift.items()}
    kw["drift"] = _sub(DriftConfig, drift)
    kw["tokens"] = _tokens(kw.get("tokens", ()))
    hosts = kw.get("allowed_hosts", ())
    if isinstance(hosts, str) or not all(isinstance(h, str) for h in hosts):
        raise InputError(f"allowed_hosts must be a list of host names, e.g. [\"gcs.local\"], not {hosts!r}")
    kw["allowed_hosts"] = tuple(hosts)
    for key in ("data_dir", "token_file", "static_dir"):
        if kw.get(key) is not None:
            kw[key] = Path(kw[key]).expanduser()
    config = ServiceConfig(**kw)
    _validate(config)
    return config


def _validate(config: ServiceConfig) -> None:
    if not 0 <= config.port <= 65535:
        raise InputError(f"port {config.port} is not a TCP port (0-65535)")
    if config.max_body_bytes <= 0 or config.max_json_bytes <= 0:
        raise InputError("body size limits must be positive")
    if not (math.isfinite(config.safety.max_altitude_m) and config.safety.max_altitude_m > 0):
        raise InputError(f"safety.max_altitude_m must be a positive number, not {config.safety.max_altitude_m}")
    if config.safety.operating_area and len(config.safety.operating_area) < 3:
        raise InputError("safety.operating_area needs at least 3 lon/lat points")
    for name in ("current_mps", "wind_mps"):
        value = getattr(config.drift, name)
        if len(value) != 2 or not all(math.isfinite(x) for x in value):
            raise InputError(f"drift.{name} must be two finite numbers [east, north] in m/s, not {list(value)}")
    if not config.drift.max_start_delay_s > 0:
        raise InputError(f"drift.max_start_delay_s must be > 0 s, not {config.drift.max_start_delay_s}")
    config.drift.drift()   # windage out of range -> InputError with its reason
    ids = [v.vehicle_id for v in config.vehicles]
    if len(ids) != len(set(ids)):
        raise InputError(f"vehicle ids must be unique, got {ids}")
    for v in config.vehicles:
        if v.kind not in ("uav", "asv"):
            raise InputError(f"vehicle {v.vehicle_id!r}: kind must be 'uav' or 'asv', not {v.kind!r}")


def _sub(cls: type, value: Any) -> Any:
    if isinstance(value, cls):
        return value
    if not isinstance(value, Mapping):
        raise InputError(f"configuration section for {cls.__name__} must be a table, not {value!r}")
    known = {f.name for f in fields(cls)}
    unknown = sorted(set(value) - known)
    if unknown:
        raise InputError(f"unknown keys {unknown} in {cls.__name__}; known keys are {sorted(known)}")
    return cls(**value)


def _pair(name: str, value: Any) -> tuple[float, ...]:
    try:
        return tuple(float(x) for x in value)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be two numbers [east, north] in m/s, not {value!r}") from None


MIN_TOKEN_CHARS = 16
_TOKEN_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_.\-]{0,63}$")


def _tokens(value: Any) -> tuple[tuple[str, str], ...]:
    """``{name: token}`` (or pairs) -> checked pairs: plain names, tokens of 16+ characters, no repeats."""
    pairs = list(value.items()) if isinstance(value, Mapping) else list(value)
    out: list[tuple[str, str]] = []
    for pair in pairs:
        if not (isinstance(pair, (tuple, list)) and len(pair) == 2 and all(isinstance(x, str) for x in pair)):
            raise InputError(f"tokens must be a table of name = \"token\" lines, not {pair!r}")
        name, token = pair
        if not _TOKEN_NAME.match(name):
            raise InputError(f"token name {name!r} is not allowed: start with a letter; letters, digits, '_.-'")
        if len(token) < MIN_TOKEN_CHARS:
            raise InputError(f"the token of {name!r} is shorter than {MIN_TOKEN_CHARS} characters; use a long "
                             "random one (e.g. python -c 'import secrets; print(secrets.token_urlsafe(32))')")
        out.append((name, token))
    names, tokens = [n for n, _ in out], [t for _, t in out]
    if len(set(names)) != len(names) or len(set(tokens)) != len(tokens):
        raise InputError("token names and tokens must each be unique")
    return tuple(out)


def _vehicle(value: Any) -> VehicleConfig:
    return _sub(VehicleConfig, value)  # type: ignore[no-any-return]


def _read_file(path: Path) -> dict[str, Any]:
    try:
        text = path.expanduser().read_bytes()
    except OSError as exc:
        raise InputError(f"cannot read configuration file {path}: {exc.strerror}") from exc
    try:
        if path.suffix.lower() == ".json":
            data = json.loads(text)
        else:
            data = tomllib.loads(text.decode("utf-8"))
    except (ValueError, UnicodeDecodeError) as exc:
        raise InputError(f"configuration file {path} is not valid {path.suffix[1:] or 'TOML'}: {exc}") from exc
    if not isinstance(data, dict):
        raise InputError(f"configuration file {path} must hold a table / object at the top level")
    return data


_ENV_KEYS: dict[str, tuple[str, Any]] = {
    "HOST": ("host", str),
    "PORT": ("port", int),
    "DATA_DIR": ("data_dir", Path),
    "TOKEN": ("token", str),
    "TOKEN_FILE": ("token_file", Path),
    "CAMERA_URL": ("camera", str),
}


def _from_env(env: Mapping[str, str]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for suffix, (key, conv) in _ENV_KEYS.items():
        raw = env.get(ENV_PREFIX + suffix)
        if raw is None or raw == "":
            continue
        try:
            out[key] = conv(raw)
        except ValueError as exc:
            raise InputError(f"environment variable {ENV_PREFIX + suffix}={raw!r} is not valid: {exc}") from exc
    if "camera" in out:
        out["camera"] = CameraConfig(url=out["camera"])
    return out


def with_overrides(config: ServiceConfig, **changes: Any) -> ServiceConfig:
    """A copy of ``config`` with ``changes`` (None values ignored)."""
    return replace(config, **{k: v for k, v in changes.items() if v is not None})
