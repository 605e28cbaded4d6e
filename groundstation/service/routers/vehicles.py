from __future__ import annotations

from typing import Any, Literal

from fastapi import APIRouter, Request
from fastapi.responses import JSONResponse
from pydantic import BaseModel, ConfigDict

from groundstation.service.routers.deps import OperatorDep, reply, services

router = APIRouter(prefix="/vehicles", tags=["vehicles"])

#: The dashboard's warning when the boat's GCS failsafe is off (issue #16).
GCS_FAILSAFE_OFF = "GCS failsafe off: a lost link will not hold the boat"
_SIGNING_COUNTS = ("good", "unsigned", "bad_signature", "replayed", "stale", "spoofed")


class Command(BaseModel):
    model_config = ConfigDict(extra="forbid")
    command: Literal["upload", "start", "pause", "resume", "rtl", "abort"]
    plan_id: int | None = None
    #: upload only: replace the mission the vehicle is flying (it is closed as superseded); without it, 409
    replace: bool = False


def link_safety(link: Any) -> dict[str, Any] | None:
    """What the vehicle's link knows of its safety: the GCS failsafe as read from the vehicle and the
    signing counters. None when the link knows neither (the UAV's MAVSDK link, isolated in its own
    process); ``gcs_failsafe`` None while not read yet, ``signing`` None when the link does not count.
    Read defensively: a link's property that fails never fails the vehicle's answer."""
    failsafe = _attribute(link, "gcs_failsafe")
    stats = _attribute(link, "signing_stats")
    if failsafe is None and not isinstance(stats, dict) and _attribute(link, "check_gcs_failsafe") is None:
        return None
    return {"gcs_failsafe": _failsafe_json(failsafe), "signing": _signing_json(link, stats)}


def _attribute(link: Any, name: str) -> Any:
    try:
        return getattr(link, name, None)
    except Exception:  # noqa: BLE001 - a link's property must not break the vehicle list
        return None


def _failsafe_json(failsafe: Any) -> dict[str, Any] | None:
    if failsafe is None:
        return None
    off = bool(getattr(failsafe, "off", True))
    timeout_s = getattr(failsafe, "timeout_s", None)
    return {"off": off, "enabled": getattr(failsafe, "enabled", None), "action": getattr(failsafe, "action", None),
            "timeout_s": timeout_s if isinstance(timeout_s, (int, float)) and timeout_s == timeout_s else None,
            "text": failsafe.describe() if callable(getattr(failsafe, "describe", None)) else "",
            "warning": GCS_FAILSAFE_OFF if off else None}


def _signing_json(link: Any, stats: Any) -> dict[str, Any] | None:
    if not isinstance(stats, dict):
        return None
    config = _attribute(link, "config")
    timestamp = _attribute(link, "signing_timestamp")
    on = getattr(config, "signing_key", None) is not None or (isinstance(timestamp, int) and timestamp > 0)
    counts = {k: int(stats.get(k, 0)) for k in _SIGNING_COUNTS}
    return {"on": on, **counts, "refused": counts["unsigned"] + counts["bad_signature"] + counts["replayed"]
            + counts["stale"]}


def _with_safety(request: Request, vehicle: dict[str, Any]) -> dict[str, Any]:
    handle = services(request).fleet.handles.get(vehicle.get("vehicle_id", ""))
    return {**vehicle, "safety": link_safety(handle.link) if handle is not None else None}


@router.get("")
async def list_vehicles(request: Request) -> JSONResponse:
    """Every vehicle's last state, link status and mission, with ``safety`` (see :func:`link_safety`)."""
    return reply([_with_safety(request, v) for v in services(request).fleet.list()])


@router.get("/{vehicle_id}")
async def get_vehicle(vehicle_id: str, request: Request) -> JSONResponse:
    return reply(_with_safety(request, services(request).fleet.describe(vehicle_id)))


@router.get("/{vehicle_id}/track")
async def get_track(vehicle_id: str, request: Request, since: float = 0.0) -> JSONResponse:
    """The vehicle's downsampled track (WGS84, time in UNIX seconds)."""
    s = services(request)
    s.fleet.get(vehicle_id)
    return reply(s.history.track(vehicle_id, since))


@router.post("/{vehicle_id}/commands")
async def command(vehicle_id: str, body: Command, request: Request, who: OperatorDep) -> JSONResponse:
    """upload (needs plan_id of an approved plan; ``replace: true`` over a running mission), start, pause, resume,
    rtl, abort. Logged with who and when. Refused (409, with the reason) before the vehicle is asked when the
    command makes no sense in the mission's or the vehicle's state; after a timeout, the answer is what the
    vehicle's own telemetry shows."""
    result = await services(request).fleet.command(vehicle_id, body.command, body.plan_id, who.name,
                                                   replace=body.replace)
    return reply({"ok": True, "result": result})
