"""Commands of the ASV link: ``COMMAND_LONG`` until its ``COMMAND_ACK``, and waiting out a starting boat.

MAVLink command protocol (https://mavlink.io/en/services/command.html): a command is re-sent with a
rising ``confirmation`` until a ``COMMAND_ACK`` for it arrives; ``IN_PROGRESS`` restarts the wait,
``TEMPORARILY_REJECTED`` is retried, any other refusal raises :class:`CommandDenied` quoting the
boat's own reasons (the STATUSTEXT warnings that trail the ACK). ArduRover refuses arming and AUTO
while it is still starting ("Arm: Gyros not healthy", "AHRS: waiting for home" ...):
:func:`while_starting` retries those for ``boot_wait_s``.
"""

from __future__ import annotations

import asyncio
import logging
import time
from collections.abc import Awaitable, Callable
from typing import Any, Protocol

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from groundstation.errors import CommandDenied, LinkTimeout
from groundstation.links.asv_port import AsvPort, Mailbox
from groundstation.links.asv_telemetry import still_starting
from groundstation.links.asv_wire import command_name, denied

log = logging.getLogger(__name__)

#: STATUSTEXT severities quoted when a command is refused (EMERGENCY ... WARNING: "Arm: ...", "PreArm: ...").
REASON_SEVERITY = mavlink.MAV_SEVERITY_WARNING


class CommandPort(AsvPort, Protocol):
    """What a command needs of the link: its port, one lock for all commands, whether it signs."""

    _command_lock: asyncio.Lock

    @property
    def _signing(self) -> bool: ...

    def _for_us(self, msg: Any) -> bool: ...


async def send_command(link: CommandPort, command: int, *params: float) -> None:
    """``COMMAND_LONG`` with retries until a ``COMMAND_ACK``; raise unless ACCEPTED."""
    link._require_vehicle(f"send command {command}")
    name = command_name(command)
    values = (list(params) + [0.0] * 7)[:7]
    cfg = link.config
    async with link._command_lock:
        with link._mailbox("COMMAND_ACK") as box:
            for attempt in range(cfg.command_retries + 1):
                link._send(mavlink.MAVLink_command_long_message(*link._target(), command, attempt, *values))
                result = await _await_ack(link, box, command)
                if result == mavlink.MAV_RESULT_ACCEPTED:
                    return
                if result == mavlink.MAV_RESULT_TEMPORARILY_REJECTED and attempt < cfg.command_retries:
                    await asyncio.sleep(cfg.command_timeout_s)
                    continue
                if result is not None:
                    await asyncio.sleep(0.05)  # a STATUSTEXT with the reason may trail the ACK
                    raise denied(link.vehicle_id, name, result, reasons(link))
    raise LinkTimeout(f"{link.vehicle_id} did not answer {name} ({cfg.command_retries + 1} tries, "
                      f"{cfg.command_timeout_s:g} s each): check the radio link"
                      + (" and the signing key" if link._signing else ""), result="TIMEOUT")


def reasons(link: AsvPort) -> list[str]:
    """The refusal's reasons: the warnings of the last second, each once, in order."""
    return list(dict.fromkeys(link.recent_status(1.0, REASON_SEVERITY)))


async def _await_ack(link: CommandPort, box: Mailbox, command: int) -> int | None:
    deadline = time.monotonic() + link.config.command_timeout_s
    while (left := deadline - time.monotonic()) > 0:
        ack = await box.get(left)
        if ack is None or ack.command != command or not link._for_us(ack):
            continue
        if ack.result == mavlink.MAV_RESULT_IN_PROGRESS:
            deadline = time.monotonic() + link.config.command_timeout_s
            continue
        return int(ack.result)
    return None


async def while_starting(link: AsvPort, action: Callable[[], Awaitable[None]], wait_s: float,
                         booting_too: bool) -> None:
    """Run ``action``, retried while refused: any refusal for ``wait_s``, boot-time ones (``booting_too``) for
    ``boot_wait_s``; then its :class:`CommandDenied`."""
    start = time.monotonic()
    while True:
        try:
            return await action()
        except CommandDenied as exc:
            elapsed = time.monotonic() - start
            starting = booting_too and exc.result == "FAILED" and still_starting(reasons(link))
            if not (elapsed < wait_s and exc.result in ("FAILED", "DENIED", "TEMPORARILY_REJECTED")
                    or starting and elapsed < link.config.boot_wait_s):
                raise
            log.info("%s not ready yet: %s", link.vehicle_id, exc)
        await asyncio.sleep(1.0)
