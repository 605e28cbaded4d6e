"""What the mock ASV does as ArduRover 4.5.7 does, beyond driving: parameters, GCS failsafe, signing setup, clock.

Seen on the real autopilot (../shared/ardupilot-sitl, docs/vehicles-asv.md has the table):

* ``PARAM_REQUEST_READ`` by name -> ``PARAM_VALUE``; an unknown name gets no answer at all;
  ``PARAM_SET`` -> ``PARAM_VALUE`` with the value now held. ``SERVO1_FUNCTION`` 26 (steering),
  ``SERVO3_FUNCTION`` 70 (throttle), the rest 0; ``FS_GCS_ENABLE`` 0, ``FS_GCS_TIMEOUT`` 5,
  ``FS_ACTION`` 2 (Hold).
* DO_SET_SERVO on a channel with a function (or above 16) is refused:
  ACK FAILED + "ServoRelayEvent: Channel N is already in use".
* ``SETUP_SIGNING`` while disarmed installs the key (no ACK); armed: "ERROR: Won't setup signing
  when armed". An all-zero key turns signing off. A key set that way leaves the mock taking unsigned
  packets too (ArduPilot's SERIAL0); a key given at start (``signing_key=``) makes it refuse them
  (ArduPilot's other ports).
* ``SYSTEM_TIME`` from the vehicle's clock, which may run ahead of the wall clock (``clock_ahead_s``,
  as SITL under ``--speed``); the vehicle signs with that clock.
* GCS failsafe: with ``FS_GCS_ENABLE`` 1, no heartbeat from ``SYSID_MYGCS`` for ``FS_GCS_TIMEOUT``
  while armed and driving -> ``FS_ACTION`` (2: HOLD, 1: RTL) with "Failsafe: GCS".
"""

from __future__ import annotations

import time
from typing import Any, Protocol

from groundstation.links.asv_signing import VerifyFirstMAVLink, unix_us_to_signing
from groundstation.sim.transport import DIALECT as mavlink
from groundstation.sim.transport import MavlinkEndpoint
from groundstation.sim.world import World

FREE_SERVO_FUNCTIONS = frozenset({0, 1})
_DRIVING = frozenset({"AUTO", "RTL", "GUIDED", "SMART_RTL", "LOITER"})


def default_params(sysid: int) -> dict[str, float]:
    params: dict[str, float] = {f"SERVO{ch}_FUNCTION": 0.0 for ch in range(1, 17)}
    params.update({"SERVO1_FUNCTION": 26.0, "SERVO3_FUNCTION": 70.0, "FS_GCS_ENABLE": 0.0, "FS_GCS_TIMEOUT": 5.0,
                   "FS_ACTION": 2.0, "FS_TIMEOUT": 1.5, "MIS_DONE_BEHAVE": 1.0, "SYSID_MYGCS": 255.0,
                   "SYSID_THISMAV": float(sysid), "WP_SPEED": 2.0})
    return params


class Boat(Protocol):
    """What :class:`ArduPilotExtras` uses of its boat (:class:`~groundstation.sim.asv.MockASV`, which
    composes it: the boat imports this module, never the reverse)."""

    sysid: int
    endpoint: MavlinkEndpoint
    world: World
    armed: bool
    mode: str

    def _send(self, msg: Any) -> None: ...

    def _statustext(self, text: str, severity: int = ...) -> None: ...

    def _set_mode(self, mode: str) -> int: ...

    def _boot_ms(self) -> int: ...


class ArduPilotExtras:
    """Parameters, the GCS failsafe, SETUP_SIGNING and SYSTEM_TIME for one boat."""

    def __init__(self, boat: Boat, clock_ahead_s: float = 0.0) -> None:
        self.boat = boat
        self.params = default_params(boat.sysid)
        self.clock_ahead_s = clock_ahead_s
        self.last_gcs_heartbeat = time.monotonic()
        self.gcs_failsafe_active = False

    # -- codec --------------------------------------------------------------------------
    def install_codec(self, signing_key: bytes | None) -> None:
        """Swap the endpoint's codec for one that verifies before it stores, as ArduPilot's C library does."""
        endpoint = self.boat.endpoint
        old = endpoint.mav
        endpoint.mav = VerifyFirstMAVLink(old.file, srcSystem=old.srcSystem, srcComponent=old.srcComponent)
        endpoint.mav.robust_parsing = True
        if signing_key is not None:
            self.start_signing(signing_key)

    def start_signing(self, key: bytes, timestamp: int = 0) -> None:
        mav = self.boat.endpoint.mav
        mav.start_signing(key, link_id=0, timestamp=max(timestamp, unix_us_to_signing(self.time_unix_us())))

    def time_unix_us(self) -> int:
        return int((time.time() + self.clock_ahead_s) * 1e6)

    # -- handlers -----------------------------------------------------------------------
    def handlers(self) -> dict[str, Any]:
        return {"PARAM_REQUEST_READ": self.on_param_read, "PARAM_SET": self.on_param_set,
                "PARAM_REQUEST_LIST": self.on_param_list, "SETUP_SIGNING": self.on_setup_signing,
                "HEARTBEAT": self.on_heartbeat}

    def _param_value(self, name: str) -> Any:
        names = sorted(self.params)
        return mavlink.MAVLink_param_value_message(name.encode(), self.params[name], mavlink.MAV_PARAM_TYPE_REAL32,
                                                   len(names), names.index(name))

    def _name(self, raw: Any) -> str:
        return (raw.decode(errors="replace") if isinstance(raw, bytes) else str(raw)).rstrip("\x00")

    def on_param_read(self, msg: Any) -> None:
        names = sorted(self.params)
        name = self._name(msg.param_id)
        if msg.param_index >= 0:
            name = names[msg.param_index] if msg.param_index < len(names) else ""
        if name in self.params:
            self.boat._send(self._param_value(name))      # unknown: no answer, as ArduPilot

    def on_param_set(self, msg: Any) -> None:
        name = self._name(msg.param_id)
        if name in self.params:
            self.params[name] = float(msg.param_value)
            self.boat._send(self._param_value(name))

    def on_param_list(self, msg: Any) -> None:
        for name in sorted(self.params):
            self.boat._send(self._param_value(name))

    def on_setup_signing(self, msg: Any) -> None:
        if self.boat.armed:
            self.boat._statustext("ERROR: Won't setup signing when armed", mavlink.MAV_SEVERITY_WARNING)
            return
        key = bytes(msg.secret_key)
        mav = self.boat.endpoint.mav
        if not any(key) and msg.initial_timestamp == 0:
            mav.stop_signing()
            return
        was_unsigned = mav.signing.secret_key is None
        self.start_signing(key, int(msg.initial_timestamp))
        if was_unsigned:      # the port the key came in by keeps taking unsigned packets: ArduPilot's SERIAL0
            mav.signing.allow_unsigned_callback = lambda _mav, _msg_id: True

    def on_heartbeat(self, msg: Any) -> None:
        if msg.get_srcSystem() == int(self.params["SYSID_MYGCS"]) and msg.type == mavlink.MAV_TYPE_GCS:
            self.last_gcs_heartbeat = time.monotonic()
            self.gcs_failsafe_active = False

    # -- behaviour ----------------------------------------------------------------------
    def servo_refusal(self, channel: int) -> str | None:
        """ArduPilot's text when DO_SET_SERVO may not drive ``channel``; None when it may."""
        function = self.params.get(f"SERVO{channel}_FUNCTION")
        if function is None or int(function) not in FREE_SERVO_FUNCTIONS:
            return f"ServoRelayEvent: Channel {channel} is already in use"
        return None

    def tick(self) -> None:
        """GCS failsafe: a silent ground station while armed and driving -> FS_ACTION (wall seconds x speed)."""
        boat = self.boat
        if int(self.params["FS_GCS_ENABLE"]) != 1 or not boat.armed or boat.mode not in _DRIVING:
            return
        silent_s = (time.monotonic() - self.last_gcs_heartbeat) * boat.world.clock.speed
        if silent_s > self.params["FS_GCS_TIMEOUT"] and not self.gcs_failsafe_active:
            self.gcs_failsafe_active = True
            boat._statustext("Failsafe: GCS", mavlink.MAV_SEVERITY_CRITICAL)
            action = int(self.params["FS_ACTION"])
            if action == 1:
                boat._set_mode("RTL")
            elif action in (2, 4):
                boat._set_mode("HOLD")

    def send_system_time(self) -> None:
        self.boat._send(mavlink.MAVLink_system_time_message(self.time_unix_us(), self.boat._boot_ms()))
