"""Explicit state enums of the service's records, with their allowed transitions checked."""

from __future__ import annotations

from enum import Enum

from groundstation.errors import StateError


class LinkStatus(str, Enum):
    CONNECTING = "connecting"
    CONNECTED = "connected"
    LOST = "lost"


class PlanStatus(str, Enum):
    DRAFT = "draft"
    APPROVED = "approved"
    UPLOADED = "uploaded"
    REJECTED = "rejected"


class MissionStatus(str, Enum):
    PLANNED = "planned"
    UPLOADED = "uploaded"
    RUNNING = "running"
    PAUSED = "paused"
    COMPLETED = "completed"
    ABORTED = "aborted"
    #: stopped by the vehicle itself (failsafe: RTL / LAND / HOLD, disarm in flight) or by an operator's RTL
    INTERRUPTED = "interrupted"
    #: closed: another upload replaced it on the vehicle
    SUPERSEDED = "superseded"


_PLAN_MOVES: dict[PlanStatus, frozenset[PlanStatus]] = {
    PlanStatus.DRAFT: frozenset({PlanStatus.APPROVED, PlanStatus.REJECTED}),
    PlanStatus.APPROVED: frozenset({PlanStatus.UPLOADED, PlanStatus.REJECTED}),
    PlanStatus.UPLOADED: frozenset({PlanStatus.UPLOADED}),
    PlanStatus.REJECTED: frozenset(),
}

_M = MissionStatus
_MISSION_MOVES: dict[MissionStatus, frozenset[MissionStatus]] = {
    _M.PLANNED: frozenset({_M.UPLOADED}),
    _M.UPLOADED: frozenset({_M.UPLOADED, _M.RUNNING, _M.ABORTED, _M.SUPERSEDED}),
    _M.RUNNING: frozenset({_M.PAUSED, _M.COMPLETED, _M.ABORTED, _M.RUNNING, _M.INTERRUPTED, _M.SUPERSEDED}),
    _M.PAUSED: frozenset({_M.RUNNING, _M.ABORTED, _M.COMPLETED, _M.INTERRUPTED, _M.SUPERSEDED}),
    _M.INTERRUPTED: frozenset({_M.RUNNING, _M.UPLOADED, _M.ABORTED, _M.COMPLETED, _M.SUPERSEDED}),
    _M.COMPLETED: frozenset({_M.UPLOADED}),
    _M.ABORTED: frozenset({_M.UPLOADED}),
    _M.SUPERSEDED: frozenset({_M.UPLOADED}),
}


def plan_move(current: str, new: PlanStatus) -> PlanStatus:
    """``new`` if a plan in ``current`` may become it, else :class:`StateError`."""
    now = PlanStatus(current)
    if new not in _PLAN_MOVES[now]:
        raise StateError(f"a plan that is {now.value} cannot become {new.value}")
    return new


def mission_move(current: str, new: MissionStatus) -> MissionStatus:
    now = MissionStatus(current)
    if new not in _MISSION_MOVES[now]:
        raise StateError(f"a mission that is {now.value} cannot become {new.value}")
    return new
