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


def planned_figures(report: dict[str, Any]) -> dict[str, Any]:
    """The plan's own figures for the mission report: coverage per UAV, clearance per ASV, product (planned)."""
    uav = [{"vehicle_id": u.get("vehicle_id"), "coverage": (u.get("metrics") or {}).get("coverage"),
            "swath_width_m": u.get("swath_width_m"), "sorties": u.get("sorties"), "product_kg": u.get("product_kg")}
           for u in report.get("uav") or []]
    asv = [{"vehicle_id": a.get("vehicle_id"), "clearance_min_m": (a.get("metrics") or {}).get("clearance_min_m"),
            "clearance_mean_m": (a.get("metrics") or {}).get("clearance_mean_m"), "entered_oil": a.get("entered_oil"),
            "completed": a.get("completed")} for a in report.get("asv") or []]
    return {"spill_area_m2": report.get("spill_area_m2"), "product_kg": report.get("product_kg"), "uav": uav,
            "asv": asv}


@router.get("")
async def get_operation(request: Request) -> JSONResponse:
    """State of the operation (idle, surveying, mapping, planning, awaiting_approval, running, completed,
    failed; without a pipeline ``pipeline`` is false and ``state`` null), the UAV it surveys with, and once it
    has a plan its mission report (``report``: times, missions, the plan's planned coverage, ASV clearance and
    product; ``final`` once completed)."""
    operation = services(request).pipeline
    if operation is None:   # a state, not an error: the dashboard asks on every load
        return reply({"pipeline": False, "state": None, "report": None,
                      "message": "the operation pipeline is not running in this service"})
    answer = {**operation.describe(), "pipeline": True, "uav_id": operation.settings.uav_id, "report": None}
    if operation.plan_id is not None:
        report = operation.report()
        plan = services(request).store.plans.get(operation.plan_id)
        report["planned"] = planned_figures(plan["report"] or {})
        report["final"] = operation.state.value == "completed"
        answer["report"] = report
    return reply(answer)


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
