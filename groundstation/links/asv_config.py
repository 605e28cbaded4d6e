"""How the ASV link reaches one boat (:class:`AsvLinkConfig`), the link's connection states and its transfer states."""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from groundstation.errors import LinkError
from groundstation.protocol.mission import ITEM_TIMEOUT_S

Address = tuple[str, int]

#: What the link does when the boat reports this mission complete (ArduRover stays armed in AUTO).
ON_COMPLETE = ("hold_disarm", "handover")


@dataclass(frozen=True)
class AsvLinkConfig:
    """How to reach one ASV. Defaults: listen like a GCS on UDP 14541 for an ArduPilot boat."""

    listen: Address = ("0.0.0.0", 14541)
    remote: Address | None = None           # send here first (udpout); else answer the first boat heard
    target_system: int | None = None        # None: the first boat heard (then bound to its address)
    target_component: int = 1
    source_system: int = 255                # ArduPilot's SYSID_MYGCS: its GCS failsafe watches this system
    source_component: int = mavlink.MAV_COMP_ID_MISSIONPLANNER
    min_wp_spacing_m: float = 30.0
    transfer_timeout_s: float = 5.0         # no progress for this long ends a mission transfer
    initial_rto_s: float = ITEM_TIMEOUT_S   # spec: 250 ms for mission items
    min_rto_s: float = 0.02
    max_rto_s: float = 1.5
    command_timeout_s: float = 0.5          # per attempt (as MAVSDK: 0.5 s, 3 retries)
    command_retries: int = 3
    heartbeat_timeout_s: float = 3.0
    #: Our GCS heartbeat. The boat's GCS failsafe counts its own (simulated) time: under SITL --speed N keep
    #: N x this well below FS_GCS_TIMEOUT, or the failsafe fires while the link is fine.
    heartbeat_interval_s: float = 1.0
    param_timeout_s: float = 3.0            # one parameter read / set
    param_retry_s: float = 0.5
    pump_servo: int = 10                    # SERVO_OUTPUT_RAW channel of the sprinkler pump; on above 1500 us
    #: Seconds start_mission / arm keep retrying while the boat refuses to arm (EKF not on GPS yet ...).
    arm_wait_s: float = 0.0
    #: Seconds arm / AUTO are retried while the boat is still starting (its refusals are all boot-time ones).
    boot_wait_s: float = 30.0
    #: On connect, read FS_GCS_ENABLE / FS_GCS_TIMEOUT / FS_ACTION (``gcs_failsafe`` on the link).
    check_failsafe: bool = True
    #: A number: on connect set FS_GCS_ENABLE 1, FS_ACTION 2 (Hold) and FS_GCS_TIMEOUT to it.
    set_gcs_failsafe_s: float | None = None
    #: "hold_disarm": HOLD and disarm at the end of the loop; "handover": leave it armed in AUTO, saying so.
    on_complete: str = "hold_disarm"
    signing_key: bytes | None = None
    signing_link_id: int = 1
    #: JSON file keeping the signing timestamps across restarts (replay protection); None: not kept.
    signing_state_file: str | None = None

    def __post_init__(self) -> None:
        if self.signing_key is not None and len(self.signing_key) != 32:
            raise LinkError(f"the MAVLink 2 signing key must be 32 bytes, got {len(self.signing_key)}: "
                            "use the same 32-byte key as the vehicle (e.g. sha256 of its passphrase)")
        if self.min_wp_spacing_m < 0:
            raise LinkError(f"min_wp_spacing_m must be >= 0, got {self.min_wp_spacing_m}")
        if self.on_complete not in ON_COMPLETE:
            raise LinkError(f"on_complete must be one of {', '.join(ON_COMPLETE)}, got {self.on_complete!r}")
        if self.set_gcs_failsafe_s is not None and not 0.5 <= self.set_gcs_failsafe_s <= 120:
            raise LinkError(f"set_gcs_failsafe_s must be 0.5-120 s, got {self.set_gcs_failsafe_s}")


class LinkState(Enum):
    CLOSED = "closed"
    OPEN = "open"              # socket bound, no vehicle heard yet
    CONNECTED = "connected"    # heartbeats arriving
    LOST = "lost"              # no heartbeat for heartbeat_timeout_s


LINK_TRANSITIONS = {
    LinkState.CLOSED: {LinkState.OPEN},
    LinkState.OPEN: {LinkState.CONNECTED, LinkState.CLOSED},
    LinkState.CONNECTED: {LinkState.LOST, LinkState.CLOSED},
    LinkState.LOST: {LinkState.CONNECTED, LinkState.CLOSED},
}


class TransferState(Enum):
    """Where the mission transfer of the link is (:mod:`~groundstation.links.asv_transfer`)."""

    IDLE = "idle"
    VALIDATING = "validating"
    SENDING_COUNT = "sending count"
    SENDING_ITEMS = "sending items"
    VERIFYING = "verifying"
    DOWNLOADING = "downloading"
    DONE = "done"
    FAILED = "failed"
