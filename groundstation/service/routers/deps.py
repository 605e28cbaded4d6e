"""Dependencies shared by the routers: the wired services, the authenticated operator, bounded ids,
and the error body (its responses are declared on every operation by the app's OpenAPI)."""

from __future__ import annotations

import asyncio
from collections.abc import Awaitable
from typing import Annotated, Any, TypeVar

from fastapi import Depends, HTTPException, Path, Request
from fastapi.responses import JSONResponse
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer
from pydantic import BaseModel

from groundstation.service.codec import dumps
from groundstation.service.security import Operator

T = TypeVar("T")

#: Record ids are SQLite INTEGERs: signed 64-bit (a larger one was an OverflowError, a 500).
MAX_ID = 2**63 - 1
SpillId = Annotated[int, Path(ge=1, le=MAX_ID, description="a spill's id")]
PlanId = Annotated[int, Path(ge=1, le=MAX_ID, description="a plan's id")]
MissionId = Annotated[int, Path(ge=1, le=MAX_ID, description="a mission's id")]

#: Declares the bearer scheme in OpenAPI; the check itself is :class:`~groundstation.service.security.AuthGate`.
bearer = HTTPBearer(auto_error=False, scheme_name="bearerToken",
                    description="the service token (printed on first start, or in its data directory's "
                                "token file) or a named operator token of the configuration")


def services(request: Request):  # type: ignore[no-untyped-def]
    """The :class:`~groundstation.service.app.Services` of this app."""
    return request.app.state.services


async def operator(request: Request, _: Annotated[HTTPAuthorizationCredentials | None, Depends(bearer)]) -> Operator:
    """401 without a bearer token, 403 with a wrong one; else who is asking (named by the token)."""
    return await request.app.state.auth(request)  # type: ignore[no-any-return]


OperatorDep = Annotated[Operator, Depends(operator)]


class ErrorBody(BaseModel):
    """Every error: a short code and a sentence that says what was wrong and what to do."""

    error: str
    message: str
    result: str | None = None


class _Reply(JSONResponse):
    def render(self, content: Any) -> bytes:
        return dumps(content).encode("utf-8")


def reply(data: Any, status_code: int = 200) -> JSONResponse:
    """The JSON answer, encoded once (stored GeoJSON copied as text; no per-field validation)."""
    return _Reply(data, status_code=status_code)


async def unless_client_leaves(request: Request, work: Awaitable[T], every_s: float = 0.25) -> T:
    """``await work``, cancelled when the client disconnects first (its result would reach no one).

    Work already handed to a thread runs to its end there (bounded by the planning budget); what
    follows it in ``work`` (storing, publishing) is not done.
    """
    task = asyncio.ensure_future(work)
    try:
        while True:
            done, _ = await asyncio.wait({task}, timeout=every_s)
            if done:
                return task.result()
            if await request.is_disconnected():
                task.cancel()
                # 499 (nginx's "client closed request"): no one reads it, the access log does
                raise HTTPException(499, "the client went away before the answer; nothing was stored")
    finally:
        if not task.done():
            task.cancel()
