"""Parameters of the boat, through the ASV link: read / set, the servo-channel check, the GCS failsafe.

MAVLink parameter protocol (https://mavlink.io/en/services/parameter.html): ``PARAM_REQUEST_READ``
by name is answered with ``PARAM_VALUE``; ``PARAM_SET`` is answered with the ``PARAM_VALUE`` the
vehicle now holds. Both are re-sent on silence. ArduPilot sends values as floats (not bytewise).

* Before an upload the channels of the mission's DO_SET_SERVO items (sprinkler pump and aim) are
  checked against the boat's ``SERVOn_FUNCTION``: ArduPilot refuses DO_SET_SERVO on a channel with a
  function ("ServoRelayEvent: Channel 1 is already in use") - as a mission item it would silently do
  nothing, so the upload is refused here with one line.
* On connect the GCS failsafe is read (``FS_GCS_ENABLE``, ``FS_GCS_TIMEOUT``, ``FS_ACTION``) and, when
  the link is configured to, set so that a lost link holds the boat. ArduRover 4.5.7's default is off.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Protocol

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from groundstation.errors import LinkError, LinkTimeout, MissionRejected
from groundstation.links.asv_port import AsvPort
from groundstation.links.asv_wire import servo_channels, servo_conflicts
from groundstation.model import Mission


class ParamPort(AsvPort, Protocol):
    """What the parameter protocol needs of the link: its port, and where it keeps the values read."""

    params: dict[str, float]

#: Rover FS_ACTION values.
FS_ACTIONS = {0: "Nothing", 1: "RTL", 2: "Hold", 3: "SmartRTL or RTL", 4: "SmartRTL or Hold", 5: "Terminate"}
FS_ACTION_HOLD = 2


@dataclass(frozen=True)
class GcsFailsafe:
    """The boat's GCS failsafe as read from it: what happens when this ground station falls silent."""

    enabled: int                # FS_GCS_ENABLE: 0 off, 1 on, 2 on but an AUTO mission continues
    timeout_s: float            # FS_GCS_TIMEOUT
    action: int | None          # FS_ACTION (None: the boat has no such parameter)

    @property
    def off(self) -> bool:
        """True when a lost link leaves the boat doing what it was doing (nothing holds it)."""
        return self.enabled != 1 or self.action in (None, 0)

    def describe(self) -> str:
        if self.enabled == 0:
            return "GCS failsafe OFF (FS_GCS_ENABLE 0): if the link drops the boat carries on"
        action = FS_ACTIONS.get(self.action, str(self.action)) if self.action is not None else "unknown"
        extra = ", but an AUTO mission continues" if self.enabled == 2 else ""
        return f"GCS failsafe on: {action} after {self.timeout_s:g} s without this ground station{extra}"


async def read_param(link: ParamPort, name: str) -> float:
    """One parameter by name; :class:`LinkTimeout` when the boat does not answer, LinkError if it lacks it."""
    request = mavlink.MAVLink_param_request_read_message(*link._target(), name.encode(), -1)
    value = await _param_exchange(link, request, name, lambda v: True)
    if value is None:
        raise LinkError(f"{link.vehicle_id} has no parameter {name}: check its firmware (ArduRover expected)",
                        result="NO_PARAM")
    return value


async def set_param(link: ParamPort, name: str, value: float) -> float:
    """Set a parameter and return what the boat now holds (re-sent until it echoes the new value)."""
    request = mavlink.MAVLink_param_set_message(*link._target(), name.encode(), float(value),
                                                mavlink.MAV_PARAM_TYPE_REAL32)
    held = await _param_exchange(link, request, name, lambda v: math.isclose(v, value, abs_tol=1e-4))
    if held is None:
        raise LinkError(f"{link.vehicle_id} has no parameter {name}", result="NO_PARAM")
    return held


async def _param_exchange(link: ParamPort, request: object, name: str, accept: object) -> float | None:
    cfg = link.config
    deadline = time.monotonic() + cfg.param_timeout_s
    with link._mailbox("PARAM_VALUE", "STATUSTEXT") as box:
        while time.monotonic() < deadline:
            link._send(request)
            resend_at = time.monotonic() + cfg.param_retry_s
            while (left := resend_at - time.monotonic()) > 0:
                msg = await box.get(left)
                if msg is None:
                    break
                if msg.get_type() == "STATUSTEXT":
                    if "unknown parameter" in str(msg.text).lower() and name in str(msg.text):
                        return None
                    continue
                pid = msg.param_id.decode() if isinstance(msg.param_id, bytes) else str(msg.param_id)
                if pid.rstrip("\x00") == name and accept(float(msg.param_value)):  # type: ignore[operator]
                    link.params[name] = float(msg.param_value)
                    return float(msg.param_value)
    raise LinkTimeout(f"{link.vehicle_id} did not answer for parameter {name} within {cfg.param_timeout_s:g} s: "
                      "check the radio link (and, with signing, the key)", result="TIMEOUT")


async def servo_functions(link: ParamPort, channels: list[int]) -> dict[int, int]:
    """``SERVOn_FUNCTION`` of each channel (missing channels are left out)."""
    functions = {}
    for channel in channels:
        if not 1 <= channel <= 16:
            continue                        # SERVO17+ exist only with SERVO_32_ENABLE: treated as missing
        try:
            functions[channel] = int(await read_param(link, f"SERVO{channel}_FUNCTION"))
        except LinkError as exc:
            if exc.result != "NO_PARAM":
                raise
    return functions


async def check_servo_channels(link: ParamPort, mission: Mission) -> None:
    """Refuse (one line, nothing sent) a mission that drives a servo channel the boat uses for something else."""
    channels = servo_channels(mission)
    if not channels:
        return
    functions = await servo_functions(link, sorted(channels))
    phrases = servo_conflicts(channels, functions)
    if phrases:
        items = ", ".join(str(n) for ch in sorted(channels) for n in channels[ch][:3])
        raise MissionRejected(f"{link.vehicle_id}: the mission's DO_SET_SERVO {'; '.join(phrases)} (items {items}); "
                              "nothing was sent: give the sprinkler pump / aim a free channel (SERVOn_FUNCTION 0) "
                              "in the vehicle's config, or free that channel on the boat", result="SERVO_IN_USE")


async def read_gcs_failsafe(link: ParamPort) -> GcsFailsafe:
    enabled = int(await read_param(link, "FS_GCS_ENABLE"))
    timeout_s = await _optional(link, "FS_GCS_TIMEOUT")
    action = await _optional(link, "FS_ACTION")
    return GcsFailsafe(enabled, timeout_s if timeout_s is not None else math.nan,
                       int(action) if action is not None else None)


async def enable_gcs_failsafe(link: ParamPort, timeout_s: float) -> GcsFailsafe:
    """FS_GCS_ENABLE 1, FS_ACTION Hold, FS_GCS_TIMEOUT ``timeout_s``: a silent ground station holds the boat."""
    await set_param(link, "FS_ACTION", FS_ACTION_HOLD)
    await set_param(link, "FS_GCS_TIMEOUT", timeout_s)
    await set_param(link, "FS_GCS_ENABLE", 1)
    return await read_gcs_failsafe(link)


async def _optional(link: ParamPort, name: str) -> float | None:
    try:
        return await read_param(link, name)
    except LinkError as exc:
        if exc.result == "NO_PARAM":
            return None
        raise
