"""``/api/ws``: vehicle states, progress, detections, plans, events and alerts as JSON messages.

The token comes as the first message ``{"token": "..."}`` (close codes 4401 without one,
4403 when wrong), never in the URL: URLs end up in access logs, proxies and browser history, so
a ``?token=`` is refused before the handshake (400) whatever it holds.
"""

from __future__ import annotations

import asyncio
import contextlib
import json

from fastapi import APIRouter, WebSocket, WebSocketDisconnect
from fastapi.responses import JSONResponse

from groundstation.service.events import encode
from groundstation.service.security import Tokens, error_body

router = APIRouter(tags=["websocket"])
FIRST_MESSAGE_TIMEOUT_S = 5.0


async def _token_from_first_message(ws: WebSocket) -> str | None:
    try:
        text = await asyncio.wait_for(ws.receive_text(), FIRST_MESSAGE_TIMEOUT_S)
        data = json.loads(text[:4096])
    except (asyncio.TimeoutError, ValueError, RecursionError, WebSocketDisconnect, KeyError):
        return None
    token = data.get("token") if isinstance(data, dict) else None
    return token if isinstance(token, str) else None


async def _authenticate(ws: WebSocket, tokens: Tokens) -> bool:
    if "token" in ws.query_params:
        await ws.send_denial_response(JSONResponse(error_body(
            "bad_request", "the token does not go in the URL (URLs are logged): connect to /api/ws without it "
                           "and send {\"token\": \"...\"} as the first message"), status_code=400))
        return False
    await ws.accept()
    token = await _token_from_first_message(ws)
    if token is None:
        await ws.close(code=4401, reason="send the token as the first message: {\"token\": \"...\"}")
        return False
    if tokens.name_of(token) is None:
        await ws.close(code=4403, reason="the token is wrong")
        return False
    return True


async def _drain(ws: WebSocket) -> None:
    """Read (and ignore) client messages until it goes away."""
    with contextlib.suppress(WebSocketDisconnect):
        while True:
            await ws.receive_text()


@router.websocket("/ws")
async def websocket(ws: WebSocket) -> None:
    s = ws.app.state.services
    if not await _authenticate(ws, ws.app.state.tokens):
        return
    async with s.bus.subscribe() as sub:
        await ws.send_text(encode("hello", {"subscribed": True, "vehicles": s.fleet.list()}, 0))
        reader = asyncio.create_task(_drain(ws))
        try:
            while not reader.done():
                getter = asyncio.ensure_future(sub.get())
                done, _ = await asyncio.wait({getter, reader}, return_when=asyncio.FIRST_COMPLETED)
                if getter not in done:
                    getter.cancel()
                    break
                await ws.send_text(getter.result())
        except (WebSocketDisconnect, RuntimeError):
            pass
        finally:
            reader.cancel()
