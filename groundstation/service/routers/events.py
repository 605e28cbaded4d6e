from __future__ import annotations

from fastapi import APIRouter, Query, Request
from fastapi.responses import JSONResponse

from groundstation.service.routers.deps import MAX_ID, reply, services

router = APIRouter(prefix="/events", tags=["events"])


@router.get("")
async def list_events(request: Request, since: int = Query(0, ge=0, le=MAX_ID),
                      limit: int = Query(1000, ge=1, le=10000)) -> JSONResponse:
    """Events with an id above ``since``, oldest first."""
    return reply(services(request).history.events(since, limit))
