"""The parameters of the mock PX4 and its side of the parameter protocol (PARAM_REQUEST_LIST,
PARAM_REQUEST_READ, PARAM_SET, each answered with PARAM_VALUE), as PX4 v1.16 does for the few
parameters MAVSDK and ground stations touch."""

from __future__ import annotations

import struct
from collections.abc import Callable
from typing import Any

from groundstation.model import VehicleProfile
from groundstation.sim.transport import DIALECT as mav
from groundstation.sim.transport import MavlinkEndpoint

#: The messages :class:`Px4ParamServer` answers.
PARAM_MESSAGES = frozenset({"PARAM_REQUEST_LIST", "PARAM_REQUEST_READ", "PARAM_SET"})


class Px4Params:
    """The parameters MAVSDK and ground stations read or set (PX4 names and defaults)."""

    def __init__(self, profile: VehicleProfile) -> None:
        real, int32 = mav.MAV_PARAM_TYPE_REAL32, mav.MAV_PARAM_TYPE_INT32
        self.values: dict[str, tuple[float, int]] = {
            "MIS_TAKEOFF_ALT": (2.5, real), "MPC_XY_CRUISE": (profile.cruise_speed_mps, real),
            "MPC_XY_VEL_MAX": (profile.max_speed_mps, real), "MPC_Z_VEL_MAX_UP": (profile.climb_rate_mps, real),
            "NAV_ACC_RAD": (max(profile.acceptance_radius_m, 0.1), real), "RTL_RETURN_ALT": (60.0, real),
            "RTL_DESCEND_ALT": (30.0, real), "COM_RC_IN_MODE": (1, int32), "NAV_DLL_ACT": (0, int32),
            "MAV_SYS_ID": (1, int32), "SYS_AUTOSTART": (4001, int32),
        }

    def get(self, name: str) -> float:
        return float(self.values[name][0])

    def names(self) -> list[str]:
        return list(self.values)

    @staticmethod
    def encode(value: float, ptype: int) -> float:
        """PX4 sends integers bytewise inside the float field (PARAM_ENCODE_BYTEWISE)."""
        if ptype == mav.MAV_PARAM_TYPE_REAL32:
            return float(value)
        return struct.unpack("<f", struct.pack("<i", int(value)))[0]

    @staticmethod
    def decode(raw: float, ptype: int) -> float:
        if ptype == mav.MAV_PARAM_TYPE_REAL32:
            return float(raw)
        return float(struct.unpack("<i", struct.pack("<f", raw))[0])


class Px4ParamServer:
    """Answers the parameter protocol for one mock PX4 (``for_me``: the message is addressed to it)."""

    def __init__(self, endpoint: MavlinkEndpoint, params: Px4Params, for_me: Callable[[Any], bool]) -> None:
        self.endpoint = endpoint
        self.params = params
        self._for_me = for_me

    def handle(self, msg: Any) -> None:
        """One of :data:`PARAM_MESSAGES`."""
        self._HANDLERS[msg.get_type()](self, msg)

    def _on_param_request_list(self, msg: Any) -> None:
        if self._for_me(msg):
            for index, name in enumerate(self.params.names()):
                self._send_param(name, index)

    def _on_param_request_read(self, msg: Any) -> None:
        if not self._for_me(msg):
            return
        names = self.params.names()
        name = _param_name(msg.param_id) if msg.param_index < 0 else (
            names[msg.param_index] if msg.param_index < len(names) else "")
        if name in self.params.values:
            self._send_param(name, names.index(name))

    def _on_param_set(self, msg: Any) -> None:
        name = _param_name(msg.param_id)
        if not self._for_me(msg) or name not in self.params.values:
            return
        ptype = self.params.values[name][1]
        self.params.values[name] = (self.params.decode(msg.param_value, ptype), ptype)
        self._send_param(name, self.params.names().index(name))

    def _send_param(self, name: str, index: int) -> None:
        value, ptype = self.params.values[name]
        self.endpoint.send(self.endpoint.mav.param_value_encode(
            name.encode(), self.params.encode(value, ptype), ptype, len(self.params.values), index))

    _HANDLERS: dict[str, Callable[[Px4ParamServer, Any], None]] = {
        "PARAM_REQUEST_LIST": _on_param_request_list,
        "PARAM_REQUEST_READ": _on_param_request_read,
        "PARAM_SET": _on_param_set,
    }


def _param_name(raw: Any) -> str:
    text = raw.decode(errors="replace") if isinstance(raw, bytes | bytearray) else str(raw)
    return text.split("\x00", 1)[0]
