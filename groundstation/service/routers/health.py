from __future__ import annotations

from fastapi import APIRouter, Request
from fastapi.responses import JSONResponse

from groundstation import VERSION
from groundstation.service.routers.deps import reply, services

router = APIRouter(tags=["health"])


@router.get("/health")
async def health(request: Request) -> JSONResponse:
    """Is the service up, and which vehicles are connected."""
    s = services(request)
    return reply({"status": "ok", "version": VERSION, "vehicles": s.fleet.link_summary(),
                  "websocket_clients": s.bus.subscribers,
                  "camera": {"configured": s.camera.configured, "frames": s.camera.frame_count}})
