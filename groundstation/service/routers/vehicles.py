from __future__ import annotations

from typing import Literal

from fastapi import APIRouter, Request
from fastapi.responses import JSONResponse
from pydantic import BaseModel, ConfigDict

from groundstation.service.routers.deps import OperatorDep, reply, services

router = APIRouter(prefix="/vehicles", tags=["vehicles"])


class Command(BaseModel):
    model_config = ConfigDict(extra="forbid")
    command: Literal["upload", "start", "pause", "resume", "rtl", "abort"]
    plan_id: int | None = None
    #: upload only: replace the mission the vehicle is flying (it is closed as superseded); without it, 409
    replace: bool = False


@router.get("")
async def list_vehicles(request: Request) -> JSONResponse:
    return reply(services(request).fleet.list())


@router.get("/{vehicle_id}")
async def get_vehicle(vehicle_id: str, request: Request) -> JSONResponse:
    return reply(services(request).fleet.describe(vehicle_id))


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
