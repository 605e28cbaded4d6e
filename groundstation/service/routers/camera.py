from __future__ import annotations

from collections.abc import AsyncIterator
from typing import Any

from fastapi import APIRouter, Query, Request
from fastapi.responses import Response, StreamingResponse

from groundstation.service.routers.deps import services

router = APIRouter(prefix="/camera", tags=["camera"])
BOUNDARY = "frame"


@router.get("/latest.jpg", response_class=Response, responses={200: {"content": {"image/jpeg": {}}}})
async def latest_frame(request: Request) -> Response:
    """The latest frame with the detection overlay."""
    return Response(services(request).camera.latest(), media_type="image/jpeg",
                    headers={"Cache-Control": "no-store"})


@router.get("/stream.mjpg", response_class=StreamingResponse,
            responses={200: {"content": {"multipart/x-mixed-replace": {}}}})
async def stream(request: Request, frames: int | None = Query(None, ge=1, le=1_000_000)) -> StreamingResponse:
    """MJPEG (multipart/x-mixed-replace); ``frames`` stops after that many. 503 at once without a camera."""
    feed = services(request).camera
    feed.check_streamable()

    async def parts() -> AsyncIterator[bytes]:
        async for jpeg in feed.frames(frames):
            yield (f"--{BOUNDARY}\r\nContent-Type: image/jpeg\r\nContent-Length: {len(jpeg)}\r\n\r\n".encode()
                   + jpeg + b"\r\n")

    return StreamingResponse(parts(), media_type=f"multipart/x-mixed-replace; boundary={BOUNDARY}")


@router.get("/footprint")
async def footprint(request: Request) -> dict[str, Any]:
    """GeoJSON polygon (Feature) of the image footprint on the sea; an empty FeatureCollection before the first."""
    return services(request).camera.current_footprint()  # type: ignore[no-any-return]
