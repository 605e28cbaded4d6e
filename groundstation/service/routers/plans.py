from __future__ import annotations

from typing import Literal

from fastapi import APIRouter, Request
from fastapi.responses import JSONResponse, Response
from pydantic import BaseModel, ConfigDict, Field

from groundstation.service import budget
from groundstation.service.plans import PlanRequest
from groundstation.service.routers.deps import (
    MAX_ID, OperatorDep, PlanId, reply, services, unless_client_leaves,
)

router = APIRouter(prefix="/plans", tags=["plans"])


class PlanBody(BaseModel):
    model_config = ConfigDict(extra="forbid")
    spill_id: int = Field(ge=1, le=MAX_ID)
    uav_method: Literal["layers", "boustrophedon"] = "boustrophedon"
    swath_width_m: float | None = Field(default=None, ge=budget.MIN_SWATH_M, le=200)
    spray_height_m: float = Field(default=10.0, ge=0.5, le=300)
    nozzle_half_angle_deg: float = Field(default=30.0, ge=1, lt=80)
    application_rate_kg_per_ha: float = Field(default=5.0, ge=0.01, le=1000)
    coverage_target: float = Field(default=1.0, ge=0.5, le=1,
                                   description="below 1 (e.g. 0.995) the UAV's legs may stop short of the tips "
                                               "down to that covered fraction of the oil: a shorter route")
    sweep_angle_deg: float | None = Field(default=None, ge=-360, le=360)
    border_offset_m: float = Field(default=10.0, ge=0.5, le=500)
    asv_spacing_m: float = Field(default=30.0, ge=1, le=1000)
    asv_method: Literal["I", "II", "III", "offset"] = "offset"
    outline_age_s: float = Field(default=0.0, ge=0, le=7 * 86400,
                                 description="how long ago the outline was seen: with a drift configured, the "
                                             "missions are moved by the drift since then")
    operating_hours_per_day: float = Field(default=10.0, gt=0, le=24,
                                           description="the team's working day, for the plan's capacity "
                                                       "(report.capacity: time to treat, days, hectares a day)")


@router.post("", status_code=201)
async def create_plan(body: PlanBody, request: Request, _: OperatorDep) -> JSONResponse:
    """Plan both vehicles' work on a stored spill; the plan starts as a draft for the operator to approve.

    The work (legs, sorties, waypoints) is estimated first and refused (422) above the planner's budget;
    a client that leaves before the answer cancels the plan (nothing is stored)."""
    plan = PlanRequest(**body.model_dump())
    services(request).plans.check_budget(plan)          # 422 before anything runs
    return reply(await unless_client_leaves(request, services(request).plans.create(plan)), 201)


@router.get("")
async def list_plans(request: Request) -> JSONResponse:
    return reply(services(request).plans.list())


@router.get("/{plan_id}")
async def get_plan(plan_id: PlanId, request: Request) -> JSONResponse:
    return reply(services(request).plans.get(plan_id))


@router.get("/{plan_id}/predicted")
async def predicted_slick(plan_id: PlanId, request: Request) -> JSONResponse:
    """The plan's slick where its drift has taken it by now (layer ``predicted_slick``)."""
    return reply(services(request).plans.predicted(plan_id))


@router.post("/{plan_id}/approve")
async def approve_plan(plan_id: PlanId, request: Request, who: OperatorDep) -> JSONResponse:
    return reply(services(request).plans.approve(plan_id, who.name))


@router.post("/{plan_id}/reject")
async def reject_plan(plan_id: PlanId, request: Request, who: OperatorDep) -> JSONResponse:
    return reply(services(request).plans.reject(plan_id, who.name))


@router.get("/{plan_id}/export", response_class=Response)
async def export_plan(plan_id: PlanId, request: Request,
                      format: Literal["plan", "waypoints", "geojson", "kml"] = "plan",
                      vehicle_id: str | None = None) -> Response:
    """QGC .plan / QGC WPL 110 (one vehicle's mission: ``vehicle_id``, default the first), GeoJSON or KML (all)."""
    body, media_type, filename = services(request).plans.export(plan_id, format, vehicle_id)
    return Response(body, media_type=media_type, headers={"Content-Disposition": f'attachment; filename="{filename}"'})
