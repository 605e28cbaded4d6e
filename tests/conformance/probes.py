"""Raw MAVLink probes (pymavlink, blocking) for the PX4 conformance suite: one ground station on a target's API port.

Every probe is written once and run against both targets (the project's mock PX4 and real PX4 v1.16 SITL);
the answers it returns are what the suite compares. The probes were first run against real PX4 to
measure its answers (see docs/vehicles.md), then the mock was fixed to give the same ones.
"""

from __future__ import annotations

import math
import socket
import time
from collections import Counter
from dataclasses import dataclass, field
from typing import Any

from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mav

NAN = float("nan")
INT32_MIN = -(2**31)
#: PX4 custom modes as (main, sub), the DO_SET_MODE params 2 and 3.
MODES = {"MISSION": (4, 4), "LOITER": (4, 3), "TAKEOFF": (4, 2), "RTL": (4, 5), "LAND": (4, 6),
         "STABILIZED": (7, 0), "POSCTL": (3, 0), "MANUAL": (1, 0)}
BASE_CUSTOM = mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
RCVBUF_BYTES = 4 * 1024 * 1024
#: The densest streams, slowed to QUIET_US by :meth:`Gcs.quiet` (a probe that is not about rates).
DENSE_STREAMS = (mav.MAVLINK_MSG_ID_ATTITUDE, mav.MAVLINK_MSG_ID_ATTITUDE_QUATERNION, mav.MAVLINK_MSG_ID_HIGHRES_IMU,
                 mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
                 mav.MAVLINK_MSG_ID_ODOMETRY)
QUIET_US = 100_000
#: Resend a command not acknowledged within this many seconds, as MAVSDK does.
RESEND_S = 2.0


@dataclass
class Answer:
    """A COMMAND_ACK result and the STATUSTEXTs seen in order around it (``"<ACK>"`` marks the ACK)."""

    result: int | None
    sequence: list[str] = field(default_factory=list)

    @property
    def texts(self) -> list[str]:
        return [t for t in self.sequence if t != "<ACK>"]

    def texts_after_ack(self) -> list[str]:
        if "<ACK>" not in self.sequence:
            return []
        return self.sequence[self.sequence.index("<ACK>") + 1:]

    @property
    def result_name(self) -> str:
        return mav.enums["MAV_RESULT"][self.result].name if self.result is not None else "NO ACK"


class Gcs:
    """A ground station on ``udpin:0.0.0.0:PORT`` talking to autopilot ``sysid`` (component 1)."""

    def __init__(self, port: int, sysid: int) -> None:
        self.port, self.sysid = port, sysid
        self.m = mavutil.mavlink_connection(f"udpin:0.0.0.0:{port}", source_system=245, source_component=190,
                                            dialect="common")
        self.mav = self.m.mav
        # PX4 sends ~1,500 messages a second at --speed 4: room for them while this process waits for the CPU
        self.m.port.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RCVBUF_BYTES)
        self.last_hb: Any = None
        self.texts: list[str] = []
        self.reached: list[int] = []
        self.current: list[int] = []
        self._next_beat = 0.0

    def close(self) -> None:
        self.m.close()

    # -- receiving ----------------------------------------------------------------------
    def recv(self, timeout_s: float = 0.5) -> Any:
        """The next message of our autopilot (None on timeout); keeps heartbeat, texts, reached, current.

        Sends our own 1 Hz GCS heartbeat on the way, as every ground station does."""
        if time.monotonic() >= self._next_beat:
            self.mav.heartbeat_send(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            self._next_beat = time.monotonic() + 1.0
        msg = self.m.recv_match(blocking=True, timeout=timeout_s)
        if msg is None or msg.get_srcSystem() != self.sysid:
            return None
        kind = msg.get_type()
        if kind == "HEARTBEAT" and msg.get_srcComponent() == 1:
            self.last_hb = msg
        elif kind == "STATUSTEXT":
            self.texts.append(msg.text)
        elif kind == "MISSION_ITEM_REACHED":
            self.reached.append(msg.seq)
        elif kind == "MISSION_CURRENT" and (not self.current or self.current[-1] != msg.seq):
            self.current.append(msg.seq)
        return msg

    def expect(self, types: str | tuple[str, ...], timeout_s: float = 15.0, where: Any = None) -> Any:
        wanted = (types,) if isinstance(types, str) else types
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            msg = self.recv(min(0.5, max(deadline - time.monotonic(), 0.01)))
            if msg is not None and msg.get_type() in wanted and (where is None or where(msg)):
                return msg
        raise TimeoutError(f"no {wanted} from system {self.sysid} on port {self.port} within {timeout_s:.0f} s")

    def wait_heartbeat(self, timeout_s: float = 30.0) -> Any:
        msg = self.expect("HEARTBEAT", timeout_s, where=lambda m: m.get_srcComponent() == 1)
        self.mav.heartbeat_send(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0)  # the vehicle learns our port
        return msg

    def wait_sim(self, sim_s: float, timeout_s: float = 60.0) -> None:
        """Let ``sim_s`` simulated seconds pass, counted in the vehicle's heartbeats (one a simulated second):
        a busy machine slows PX4 SITL down, so wall seconds say nothing."""
        beats = math.ceil(sim_s) + 1
        for _ in range(beats):
            self.expect("HEARTBEAT", timeout_s, where=lambda m: m.get_srcComponent() == 1)

    def drain(self, seconds: float) -> None:
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            self.recv(0.05)

    # -- state --------------------------------------------------------------------------
    @property
    def mode(self) -> str:
        hb = self.last_hb
        return mavutil.interpret_px4_mode(hb.base_mode, hb.custom_mode) if hb is not None else "?"

    @property
    def armed(self) -> bool:
        return bool(self.last_hb is not None and self.last_hb.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED)

    def wait_until(self, condition: Any, timeout_s: float, what: str) -> None:
        deadline = time.monotonic() + timeout_s
        while not condition():
            if time.monotonic() > deadline:
                raise TimeoutError(f"{what} not seen within {timeout_s:.0f} s (mode {self.mode}, armed {self.armed}, "
                                   f"texts {self.texts[-5:]})")
            self.recv(0.2)

    # -- commands -----------------------------------------------------------------------
    def command(self, cmd: int, *params: float, text_window_s: float = 1.5, timeout_s: float = 20.0) -> Answer:
        """COMMAND_LONG (resent with a higher confirmation while unanswered, as MAVSDK does); the ACK and the
        STATUSTEXTs from sending until ``text_window_s`` after the ACK."""
        p = list(params) + [0.0] * (7 - len(params))
        answer = Answer(None)
        deadline = time.monotonic() + timeout_s
        confirmation, resend_at = 0, 0.0
        while time.monotonic() < deadline:
            if answer.result is None and time.monotonic() >= resend_at and confirmation < 8:
                self.mav.command_long_send(self.sysid, 1, cmd, confirmation, *p)
                confirmation, resend_at = confirmation + 1, time.monotonic() + RESEND_S
            msg = self.recv(0.1)
            if msg is None:
                continue
            if msg.get_type() == "STATUSTEXT":
                answer.sequence.append(msg.text)
            elif msg.get_type() == "COMMAND_ACK" and msg.command == cmd and answer.result is None:
                answer.result = msg.result
                answer.sequence.append("<ACK>")
                deadline = time.monotonic() + text_window_s
        return answer

    def wait_answering(self, timeout_s: float = 180.0) -> None:
        """Until the vehicle answers a command and a mission request: a freshly started PX4 SITL on a busy
        machine can stay deaf for a while after "Ready for takeoff!"."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            answer = self.command(mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION,
                                  text_window_s=0.0)
            if answer.result == mav.MAV_RESULT_ACCEPTED:
                try:
                    self.clear(attempts=1)
                    return
                except TimeoutError:
                    continue
        raise TimeoutError(f"system {self.sysid} did not answer commands and mission requests within {timeout_s:.0f} s")

    def quiet(self) -> None:
        """Slow the densest streams to 10 per simulated second (PX4 obeys SET_MESSAGE_INTERVAL; so does the mock)."""
        for msg_id in DENSE_STREAMS:
            self.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, QUIET_US, text_window_s=0.0)

    def restore_rates(self) -> None:
        for msg_id in DENSE_STREAMS:
            self.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, 0, text_window_s=0.0)

    def set_mode(self, name: str, **kw: Any) -> Answer:
        main, sub = MODES[name]
        return self.command(mav.MAV_CMD_DO_SET_MODE, BASE_CUSTOM, main, sub, **kw)

    def arm(self, on: bool = True, **kw: Any) -> Answer:
        return self.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1.0 if on else 0.0, **kw)

    def set_param(self, name: str, value: float) -> None:
        for attempt in range(3):
            self.mav.param_set_send(self.sysid, 1, name.encode(), value, mav.MAV_PARAM_TYPE_REAL32)
            try:
                self.expect("PARAM_VALUE", 10.0, where=lambda m: m.param_id == name and abs(m.param_value - value) < 1e-3)
                return
            except TimeoutError:
                if attempt == 2:
                    raise

    # -- missions -----------------------------------------------------------------------
    def upload(self, items: list[tuple[int, int, tuple[float, ...], int, int, float]], timeout_s: float = 60.0) -> int:
        """Upload (frame, command, (p1..p4), x, y, z) items with MISSION_ITEM_INT; the final MISSION_ACK type."""
        self.drain(0.2)  # nothing of an earlier exchange may count as this upload's answer
        self.mav.mission_count_send(self.sysid, 1, len(items), 0)
        deadline = time.monotonic() + timeout_s
        requested = not items  # PX4 asks for item 0 first: an ACK before any request is a stale one
        count_at = time.monotonic()
        while time.monotonic() < deadline:
            if not requested and time.monotonic() - count_at > 10.0:  # the count was not heard: again
                self.mav.mission_count_send(self.sysid, 1, len(items), 0)
                count_at = time.monotonic()
            msg = self.recv(0.5)
            if msg is None:
                continue
            kind = msg.get_type()
            if kind == "MISSION_ACK" and msg.mission_type == 0 and (requested or msg.type != 0):
                return int(msg.type)
            requested = requested or kind in ("MISSION_REQUEST", "MISSION_REQUEST_INT")
            if kind in ("MISSION_REQUEST", "MISSION_REQUEST_INT") and msg.mission_type == 0:
                frame, command, p, x, y, z = items[msg.seq]
                self.mav.mission_item_int_send(self.sysid, 1, msg.seq, frame, command, 0, 1, *p, x, y, z, 0)
        raise TimeoutError(f"upload of {len(items)} items not acknowledged within {timeout_s:.0f} s")

    def download(self, use_int: bool = True, timeout_s: float = 30.0) -> list[Any]:
        self.mav.mission_request_list_send(self.sysid, 1, 0)
        count = self.expect("MISSION_COUNT", 5.0).count
        items = []
        for seq in range(count):
            want = "MISSION_ITEM_INT" if use_int else "MISSION_ITEM"
            for _ in range(5):
                if use_int:
                    self.mav.mission_request_int_send(self.sysid, 1, seq, 0)
                else:
                    self.mav.mission_request_send(self.sysid, 1, seq, 0)
                try:
                    items.append(self.expect(want, 1.0, where=lambda m, s=seq: m.seq == s))
                    break
                except TimeoutError:
                    continue
            else:
                raise TimeoutError(f"item {seq} of {count} not sent (asked 5 times with {want})")
        self.mav.mission_ack_send(self.sysid, 1, mav.MAV_MISSION_ACCEPTED, 0)
        return items

    def clear(self, attempts: int = 3) -> int:
        """MISSION_CLEAR_ALL, asked again when its ACK does not come (a busy machine slows PX4 SITL down)."""
        for attempt in range(attempts):
            self.drain(0.2)
            self.mav.mission_clear_all_send(self.sysid, 1, 0)
            try:
                return int(self.expect("MISSION_ACK", 10.0, where=lambda m: m.mission_type == 0).type)
            except TimeoutError:
                if attempt == attempts - 1:
                    raise
        raise AssertionError("unreachable")

    def mission_current(self, timeout_s: float = 15.0) -> Any:
        return self.expect("MISSION_CURRENT", timeout_s)

    def set_current(self, seq: int) -> None:
        self.mav.mission_set_current_send(self.sysid, 1, seq)

    def rates(self, seconds: float) -> tuple[Counter[str], float]:
        """Messages per type over ``seconds`` of wall time, and the simulated seconds they span (time_boot_ms)."""
        counts: Counter[str] = Counter()
        first = last = None
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            msg = self.recv(0.2)
            if msg is None:
                continue
            counts[msg.get_type()] += 1
            if msg.get_type() == "ATTITUDE":
                first = msg.time_boot_ms if first is None else first
                last = msg.time_boot_ms
        sim_s = (last - first) / 1000.0 if first is not None and last is not None else math.nan
        return counts, sim_s


def lat_lon_e7(home: tuple[float, float], north_m: float, east_m: float) -> tuple[int, int]:
    lat = home[0] + north_m / 111_320.0
    lon = home[1] + east_m / (111_320.0 * math.cos(math.radians(home[0])))
    return int(round(lat * 1e7)), int(round(lon * 1e7))


def waypoint(home: tuple[float, float], north_m: float, east_m: float, alt_m: float = 10.0,
             accept_m: float = 2.0) -> tuple[int, int, tuple[float, ...], int, int, float]:
    x, y = lat_lon_e7(home, north_m, east_m)
    return (mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, mav.MAV_CMD_NAV_WAYPOINT, (0.0, accept_m, 0.0, NAN), x, y, alt_m)


def actuator(on: bool) -> tuple[int, int, tuple[float, ...], int, int, float]:
    """DO_SET_ACTUATOR on actuator 1 (the sprayer), as the planner writes it: frame MISSION, x = y = 0."""
    return (mav.MAV_FRAME_MISSION, mav.MAV_CMD_DO_SET_ACTUATOR, (1.0 if on else 0.0, NAN, NAN, NAN), 0, 0, 0.0)


def rtl() -> tuple[int, int, tuple[float, ...], int, int, float]:
    return (mav.MAV_FRAME_MISSION, mav.MAV_CMD_NAV_RETURN_TO_LAUNCH, (0.0, 0.0, 0.0, 0.0), 0, 0, 0.0)
