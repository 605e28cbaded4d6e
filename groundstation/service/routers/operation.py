from __future__ import annotations

from typing import Any

from fastapi import APIRouter, Request
from fastapi.responses import JSONResponse
from pydantic import BaseModel, ConfigDict, Field

from groundstation.errors import StateError
from groundstation.service.routers.deps import OperatorDep, reply, services

router = APIRouter(prefix="/operation", tags=["operation"])


class Survey(BaseModel):
    model_config = ConfigDict(extra="forbid")
    lat_deg: float = Field(ge=-90, le=90)
    lon_deg: float = Field(ge=-180, le=180)


class FromSpill(BaseModel):
    model_config = ConfigDict(extra="forbid")
    spill_id: int = Field(ge=1, le=2**63 - 1)   # a SQLite INTEGER


def _operation(request: Request) -> Any:
    operation = services(request).pipeline
    if operation is None:
        raise StateError("the operation pipeline is not running in this service")
    return operation


@router.get("")
async def get_operation(request: Request) -> JSONResponse:
    """State of the operation (idle, surveying, mapping, planning, awaiting_approval, running, completed, failed)."""
    return reply(_operation(request).describe())


@router.post("/survey")
async def survey(body: Survey, request: Request, who: OperatorDep) -> JSONResponse:
    """Send the UAV over a reported slick position; it climbs until the whole slick is in view."""
    return reply(await _operation(request).survey(body.lat_deg, body.lon_deg, who.name))


@router.post("/plan")
async def plan_spill(body: FromSpill, request: Request, _: OperatorDep) -> JSONResponse:
    """Run the operation from a stored spill: plan, approval, upload, start, monitor."""
    return reply(_operation(request).plan_spill(body.spill_id))


@router.post("/replan")
async def replan(request: Request, who: OperatorDep) -> JSONResponse:
    """Plan again from the latest fused detection (or the operation's spill)."""
    return reply(await _operation(request).replan(who.name))
