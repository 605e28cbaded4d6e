"""Camera poses from telemetry: a time-indexed buffer and readers for MAVLink ``.tlog`` and PX4 ``.ulg``.

:class:`PoseBuffer` stores :class:`~groundstation.model.CameraPose` samples and
interpolates them at a frame's timestamp: linearly for position, by spherical linear
interpolation (slerp) for attitude. Asking outside the samples (beyond
``max_extrapolation_s``) or across a gap longer than ``max_gap_s`` raises
:class:`~groundstation.errors.PoseError` - a frame without a trustworthy pose is not
georeferenced.

:func:`pose_from_state` turns a live link's :class:`~groundstation.model.VehicleState`
into a pose for the buffer.

Readers (edges of the program: WGS84 is converted to the ENU frame here, once):

* :func:`read_tlog` - ``GLOBAL_POSITION_INT`` (lat, lon, altitude above home) and
  ``ATTITUDE`` (roll, pitch, yaw) through pymavlink's ``mavutil``; times are the
  tlog's receive timestamps (Unix seconds).
* :func:`read_ulog` - ``vehicle_local_position`` (NED x, y, z from the EKF origin,
  whose WGS84 reference it carries; raw GPS when the EKF has no global xy) and
  ``vehicle_attitude`` (quaternion) through pyulog; times are the log's microsecond
  timestamps in seconds since boot.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from groundstation.errors import InputError, PoseError
from groundstation.geo import LocalFrame
from groundstation.model import CameraPose, VehicleState


def _to_rotation(roll_deg: np.ndarray, pitch_deg: np.ndarray, yaw_deg: np.ndarray) -> Rotation:
    """R_ned_frd = Rz(yaw) Ry(pitch) Rx(roll) (intrinsic ZYX), as scipy Rotations."""
    return Rotation.from_euler("ZYX", np.column_stack((yaw_deg, pitch_deg, roll_deg)), degrees=True)


@dataclass
class PoseBuffer:
    """Time-ordered camera poses with interpolation (the shell owns and fills it; lookups are pure)."""

    max_gap_s: float = 5.0
    max_extrapolation_s: float = 0.25
    frame: LocalFrame | None = None
    _t: list[float] = field(default_factory=list)
    _poses: list[CameraPose] = field(default_factory=list)
    _cache: tuple[np.ndarray, np.ndarray, Slerp | None] | None = field(default=None, repr=False)

    def __len__(self) -> int:
        return len(self._t)

    @property
    def span_s(self) -> tuple[float, float]:
        if not self._t:
            raise PoseError("no telemetry received yet")
        return self._t[0], self._t[-1]

    def add(self, t_s: float, pose: CameraPose) -> None:
        """Add one sample; out-of-order samples are inserted in place, non-finite ones are refused."""
        values = (t_s, pose.east_m, pose.north_m, pose.alt_m, pose.roll_deg, pose.pitch_deg, pose.yaw_deg)
        if not all(math.isfinite(v) for v in values):
            raise PoseError(f"telemetry sample at t={t_s} is not finite: {pose}")
        i = int(np.searchsorted(self._t, t_s, side="right"))
        if i > 0 and self._t[i - 1] == t_s:
            self._poses[i - 1] = pose
        else:
            self._t.insert(i, float(t_s))
            self._poses.insert(i, pose)
        self._cache = None

    def _arrays(self) -> tuple[np.ndarray, np.ndarray, Slerp | None]:
        if self._cache is None:
            t = np.asarray(self._t)
            xyz = np.array([(p.east_m, p.north_m, p.alt_m) for p in self._poses])
            slerp = None
            if len(t) >= 2:
                att = np.array([(p.roll_deg, p.pitch_deg, p.yaw_deg) for p in self._poses])
                slerp = Slerp(t, _to_rotation(att[:, 0], att[:, 1], att[:, 2]))
            self._cache = (t, xyz, slerp)
        return self._cache

    def time_above_s(self, alt_m: float) -> tuple[float, float] | None:
        """First and last time the camera is above ``alt_m``, in seconds after the first sample (None: never)."""
        if not self._t:
            return None
        t, xyz, _ = self._arrays()
        above = np.flatnonzero(xyz[:, 2] > alt_m)
        return (float(t[above[0]] - t[0]), float(t[above[-1]] - t[0])) if above.size else None

    def at(self, t_s: float) -> CameraPose:
        """The pose at ``t_s``, interpolated; PoseError when the buffer cannot vouch for that time."""
        if not self._t:
            raise PoseError("no telemetry received yet: cannot georeference the frame")
        if not math.isfinite(t_s):
            raise PoseError(f"frame timestamp {t_s} is not finite")
        t, xyz, slerp = self._arrays()
        if t_s < t[0] - self.max_extrapolation_s or t_s > t[-1] + self.max_extrapolation_s:
            raise PoseError(f"no telemetry at t={t_s:.3f} s: samples cover {t[0]:.3f}..{t[-1]:.3f} s")
        if len(t) == 1 or t_s <= t[0] or t_s >= t[-1]:
            p = self._poses[0] if t_s <= t[0] else self._poses[-1]
            return CameraPose(p.east_m, p.north_m, p.alt_m, p.roll_deg, p.pitch_deg, p.yaw_deg, float(t_s))
        i = int(np.searchsorted(t, t_s))
        if t[i] - t[i - 1] > self.max_gap_s:
            raise PoseError(f"telemetry gap of {t[i] - t[i - 1]:.1f} s around t={t_s:.3f} s (max {self.max_gap_s} s)")
        w = (t_s - t[i - 1]) / (t[i] - t[i - 1])
        e, n, a = xyz[i - 1] + w * (xyz[i] - xyz[i - 1])
        assert slerp is not None
        yaw, pitch, roll = slerp([t_s]).as_euler("ZYX", degrees=True)[0]
        return CameraPose(float(e), float(n), float(a), float(roll), float(pitch), float(yaw), float(t_s))


def pose_from_state(state: VehicleState, frame: LocalFrame) -> CameraPose:
    """A link's telemetry snapshot (WGS84, degrees) -> camera pose in ``frame`` (heading = PX4 yaw).

    This is how a live link feeds a :class:`PoseBuffer`:
    ``buffer.add(state.time_s, pose_from_state(state, frame))``.
    """
    east, north = frame.to_enu(state.lon_deg, state.lat_deg)
    return CameraPose(float(east), float(north), state.alt_m, state.roll_deg, state.pitch_deg,
                      state.heading_deg, state.time_s)


def _check_file(path: str | Path, suffixes: tuple[str, ...]) -> Path:
    p = Path(path)
    if not p.is_file():
        raise InputError(f"telemetry log not found: {p}")
    if p.suffix.lower() not in suffixes:
        raise InputError(f"telemetry log {p.name}: expected {' or '.join(suffixes)}")
    return p


def read_telemetry(path: str | Path, frame: LocalFrame | None = None) -> PoseBuffer:
    """A ``.tlog`` or ``.ulg`` file -> PoseBuffer (by suffix)."""
    suffix = Path(path).suffix.lower()
    if suffix == ".ulg":
        return read_ulog(path, frame)
    if suffix in (".tlog", ".mavlink", ".bin_tlog"):
        return read_tlog(path, frame)
    raise InputError(f"telemetry log {Path(path).name}: unknown format, expected .tlog or .ulg")


def read_tlog(path: str | Path, frame: LocalFrame | None = None) -> PoseBuffer:
    """Mission Planner / QGC telemetry log -> poses at each ATTITUDE with interpolated position."""
    from pymavlink import mavutil

    p = _check_file(path, (".tlog", ".mavlink"))
    try:
        conn = mavutil.mavlink_connection(str(p), robust_parsing=True)
    except Exception as exc:  # pymavlink raises plain exceptions for unreadable files
        raise InputError(f"cannot read tlog {p.name}: {exc}") from exc
    pos: list[tuple[float, float, float, float]] = []
    att: list[tuple[float, float, float, float]] = []
    try:
        while (msg := conn.recv_match(type=["GLOBAL_POSITION_INT", "ATTITUDE"], blocking=False)) is not None:
            t = float(getattr(msg, "_timestamp", math.nan))
            if msg.get_type() == "GLOBAL_POSITION_INT":
                if msg.lat != 0 or msg.lon != 0:  # 0, 0 = no fix yet
                    pos.append((t, msg.lat * 1e-7, msg.lon * 1e-7, msg.relative_alt * 1e-3))
            else:
                att.append((t, math.degrees(msg.roll), math.degrees(msg.pitch), math.degrees(msg.yaw)))
    finally:
        conn.close()
    return _buffer_from(np.array(pos).reshape(-1, 4), np.array(att).reshape(-1, 4), frame, p.name, geodetic=True)


def read_ulog(path: str | Path, frame: LocalFrame | None = None) -> PoseBuffer:
    """PX4 ULog -> poses at each vehicle_attitude sample with interpolated position.

    Horizontal position: ``vehicle_local_position`` x/y on its WGS84 reference when
    the EKF has a valid global xy, else the raw GPS (``vehicle_gps_position`` or
    ``sensor_gps``). Height above home: ``-z`` of ``vehicle_local_position`` when valid,
    else GPS altitude relative to the first fix.
    """
    from pyulog import ULog

    p = _check_file(path, (".ulg",))
    try:
        ulog = ULog(str(p), ["vehicle_local_position", "vehicle_attitude", "vehicle_gps_position", "sensor_gps"])
    except Exception as exc:  # pyulog raises plain exceptions for corrupt files
        raise InputError(f"cannot read ULog {p.name}: {exc}") from exc
    topics = {d.name: d.data for d in ulog.data_list if d.multi_id == 0}
    if "vehicle_attitude" not in topics:
        raise InputError(f"ULog {p.name} has no vehicle_attitude: cannot make poses")
    va = topics["vehicle_attitude"]
    q = np.column_stack([va[f"q[{i}]"] for i in (1, 2, 3, 0)])  # scipy wants x, y, z, w
    yaw, pitch, roll = Rotation.from_quat(q).as_euler("ZYX", degrees=True).T
    att = np.column_stack((va["timestamp"] * 1e-6, roll, pitch, yaw))
    return _buffer_from(_ulog_positions(topics, p.name), att, frame, p.name, geodetic=True)


def _ulog_positions(topics: dict[str, dict[str, np.ndarray]], name: str) -> np.ndarray:
    """Rows (t_s, lat_deg, lon_deg, height_above_home_m) from the best position source in a ULog."""
    lp = topics.get("vehicle_local_position")
    if lp is not None:
        ok = lp["xy_valid"].astype(bool) & (lp["ref_lat"] != 0) & (lp["ref_lon"] != 0)
        if ok.any():
            ref = LocalFrame(float(lp["ref_lat"][ok][0]), float(lp["ref_lon"][ok][0]))
            lon, lat = ref.to_wgs84(lp["y"][ok], lp["x"][ok])
            return np.column_stack((lp["timestamp"][ok] * 1e-6, lat, lon, -lp["z"][ok]))
    gps = topics.get("vehicle_gps_position") or topics.get("sensor_gps")
    if gps is None:
        raise InputError(f"ULog {name}: neither a valid local position nor GPS: cannot place the camera")
    if "lat" in gps:
        lat, lon, alt = gps["lat"] * 1e-7, gps["lon"] * 1e-7, gps["alt"] * 1e-3
    else:
        lat, lon, alt = gps["latitude_deg"], gps["longitude_deg"], gps["altitude_msl_m"]
    fix = (lat != 0) | (lon != 0)
    if not fix.any():
        raise InputError(f"ULog {name}: the GPS never had a fix")
    t = gps["timestamp"][fix] * 1e-6
    height = alt[fix] - alt[fix][0]
    if lp is not None and lp["z_valid"].astype(bool).any():
        zv = lp["z_valid"].astype(bool)
        height = np.interp(t, lp["timestamp"][zv] * 1e-6, -lp["z"][zv])
    return np.column_stack((t, lat[fix], lon[fix], height))


def _buffer_from(pos: np.ndarray, att: np.ndarray, frame: LocalFrame | None, name: str, geodetic: bool) -> PoseBuffer:
    """Position rows (t, lat, lon, alt) or (t, e, n, alt) + attitude rows (t, roll, pitch, yaw) -> PoseBuffer."""
    if len(pos) == 0 or len(att) == 0:
        raise InputError(f"{name}: no position fix or no attitude in the log ({len(pos)} fixes, {len(att)} attitudes)")
    pos = pos[np.argsort(pos[:, 0], kind="stable")]
    att = att[np.argsort(att[:, 0], kind="stable")]
    if geodetic:
        frame = frame or LocalFrame(float(pos[0, 1]), float(pos[0, 2]))
        east, north = frame.to_enu(pos[:, 2], pos[:, 1])
    else:
        east, north = pos[:, 1], pos[:, 2]
    att = att[(att[:, 0] >= pos[0, 0]) & (att[:, 0] <= pos[-1, 0])]
    buf = PoseBuffer(frame=frame)
    for t, roll, pitch, yaw in att:
        e = float(np.interp(t, pos[:, 0], east))
        n = float(np.interp(t, pos[:, 0], north))
        a = float(np.interp(t, pos[:, 0], pos[:, 3]))
        buf.add(float(t), CameraPose(e, n, a, float(roll), float(pitch), float(yaw), float(t)))
    if len(buf) == 0:
        raise InputError(f"{name}: attitude and position samples do not overlap in time")
    return buf
