"""The FastAPI application factory: wiring only.

:func:`build_services` makes the store, bus, executor, fleet and the thin application
layer from a :class:`~groundstation.service.config.ServiceConfig`; :func:`create_app`
mounts one router per resource over them, the error translation, the body limit and
the dashboard. Nothing here decides anything about spills, plans or vehicles.
"""

from __future__ import annotations

import asyncio
import contextlib
import html
import logging
import os
import threading
import time
from collections.abc import AsyncIterator, Callable, Mapping
from concurrent.futures import Executor, ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Any

import shapely
from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import HTMLResponse, JSONResponse
from fastapi.staticfiles import StaticFiles
from starlette.exceptions import HTTPException as StarletteHTTPException

from groundstation import VERSION
from groundstation import errors as E
from groundstation.geo import LocalFrame
from groundstation.service.camera import CameraFeed
from groundstation.service.config import ServiceConfig
from groundstation.service.detections import Detections
from groundstation.service.events import EventBus
from groundstation.service.fleet import Fleet, LinkFactory
from groundstation.service.history import History
from groundstation.service.plans import PlanService
from groundstation.service.security import (
    AuthGate, BodyLimit, HostCheck, JsonGuard, TokenCheck, Tokens, allowed_hosts, error_body, load_or_create_token,
)
from groundstation.service.spills import SpillService
from groundstation.service.stopping import cancel_and_wait
from groundstation.service.store import Store

log = logging.getLogger(__name__)


@dataclass(eq=False)
class Services:
    """The wired parts of one running service (no behaviour of its own)."""

    config: ServiceConfig
    store: Store
    bus: EventBus
    executor: Executor
    fleet: Fleet
    spills: SpillService
    plans: PlanService
    history: History
    camera: CameraFeed
    token: str
    token_created: bool
    env: Mapping[str, str] = field(default_factory=dict)
    detections: Any = None
    pipeline: Any = None
    background: list[Callable[[Services], Any]] = field(default_factory=list)


def default_link_factory(vehicle: Any) -> Any:
    """Px4Link for a UAV, AsvLink for an ASV, at the configured URL."""
    from groundstation.service.wiring import make_link

    return make_link(vehicle)


def build_services(config: ServiceConfig, link_factory: LinkFactory | None = None,
                   env: Mapping[str, str] | None = None, clock: Callable[[], float] | None = None) -> Services:
    """``clock``: the time the slick's drift runs on (default the wall clock; the demo passes its simulator's)."""
    env = dict(os.environ if env is None else env)
    store = Store(config.db_path)
    bus = EventBus()
    executor = ThreadPoolExecutor(max_workers=2, thread_name_prefix="gs-work")
    fleet = Fleet(config, store, bus, link_factory or default_link_factory, clock or time.time)
    token, created = load_or_create_token(config.token_path, config.token)
    spills = SpillService(store, bus, executor, LocalFrame(config.origin_lat_deg, config.origin_lon_deg))
    return Services(config=config, store=store, bus=bus, executor=executor, fleet=fleet, spills=spills,
                    detections=Detections(spills, bus),
                    plans=PlanService(store, bus, executor, fleet, config.safety),
                    history=History(store), camera=CameraFeed(configured=bool(config.camera.url)), token=token, token_created=created, env=env)


# ------------------------------------------------------------------ errors -> JSON

_STATUS: tuple[tuple[type[Exception], int, str], ...] = (
    (E.NotFoundError, 404, "not_found"),
    (E.SafetyError, 422, "unsafe"),
    (E.SpacingError, 422, "unsafe"),
    (E.InputError, 400, "invalid_input"),
    (E.StateError, 409, "conflict"),
    (E.PlanningError, 422, "cannot_plan"),
    (E.PerceptionError, 422, "perception"),
    (E.VideoError, 503, "video"),
    (E.LinkTimeout, 504, "vehicle_timeout"),
    (E.MissionRejected, 502, "vehicle_refused"),
    (E.CommandDenied, 502, "vehicle_refused"),
    (E.LinkError, 502, "vehicle_error"),
    (E.GroundStationError, 500, "error"),
)

_HTTP_CODES = {400: "bad_request", 401: "unauthorized", 403: "forbidden", 404: "not_found",
               405: "method_not_allowed", 409: "conflict", 413: "too_large", 415: "unsupported_media_type",
               422: "invalid_input", 499: "client_gone", 503: "unavailable"}


def status_of(exc: Exception) -> tuple[int, str]:
    for cls, status, code in _STATUS:
        if isinstance(exc, cls):
            return status, code
    return 500, "internal"


def _validation_message(exc: RequestValidationError) -> str:
    parts = []
    for err in exc.errors()[:5]:
        loc = ".".join(str(p) for p in err.get("loc", ()) if p not in ("body", "query", "path"))
        if err.get("type") == "json_invalid":
            parts.append("the body is not valid JSON")
        else:
            parts.append(f"{loc or 'body'}: {err.get('msg', 'invalid')}")
    return "the request is not valid: " + "; ".join(parts)


def install_error_handlers(app: FastAPI) -> None:
    @app.exception_handler(E.GroundStationError)
    async def _ours(_: Request, exc: E.GroundStationError) -> JSONResponse:
        status, code = status_of(exc)
        body = error_body(code, str(exc))
        if getattr(exc, "result", None):
            body["result"] = exc.result  # type: ignore[attr-defined]
        return JSONResponse(body, status_code=status)

    @app.exception_handler(RequestValidationError)
    async def _invalid(_: Request, exc: RequestValidationError) -> JSONResponse:
        return JSONResponse(error_body("invalid_input", _validation_message(exc)), status_code=422)

    @app.exception_handler(StarletteHTTPException)
    async def _http(_: Request, exc: StarletteHTTPException) -> JSONResponse:
        code = _HTTP_CODES.get(exc.status_code, "error")
        message = exc.detail if isinstance(exc.detail, str) else str(exc.detail)
        if exc.status_code == 404 and message == "Not Found":
            message = "there is no such resource; see /docs for the API"
        return JSONResponse(error_body(code, message), status_code=exc.status_code, headers=exc.headers)

    @app.exception_handler(OverflowError)
    async def _overflow(_: Request, exc: Exception) -> JSONResponse:
        # a number past what SQLite or numpy hold, on a route whose schema does not bound it yet
        return JSONResponse(error_body("invalid_input", f"a number in the request is out of range ({exc}); ids and "
                                                        "counts are 64-bit integers"), status_code=422)

    @app.exception_handler(shapely.errors.GEOSException)
    async def _geometry(_: Request, exc: Exception) -> JSONResponse:
        # the geometry library refused an input the checks let through: the input's fault, said so
        log.warning("GEOS refused a geometry: %s", exc)
        return JSONResponse(error_body("cannot_plan", f"the geometry library could not work on this input ({exc}); "
                                                      "check the outline and the distances given"), status_code=422)

    @app.exception_handler(Exception)
    async def _bug(_: Request, exc: Exception) -> JSONResponse:
        log.exception("unhandled error")
        return JSONResponse(error_body("internal", f"internal error ({type(exc).__name__}); see the service log"),
                            status_code=500)


# ------------------------------------------------------------------ the app

#: How long stopping waits for the background tasks (the operation, the camera watcher) to end.
BACKGROUND_STOP_S = 10.0


async def stop_services(services: Services, started: list[Any]) -> None:
    """Stop in order, each part awaited before what it writes to goes: the background tasks (the operation and
    its camera watcher), the fleet's supervisors and links, the executor, and only then the store."""
    await cancel_and_wait([t for s in started for t in _tasks_of(s)], BACKGROUND_STOP_S)
    for s in started:                      # a starter's result that holds no task of ours: its own cancel
        if not _tasks_of(s) and hasattr(s, "cancel"):
            s.cancel()
    await services.fleet.stop()
    await _drain(services.executor, EXECUTOR_STOP_S)
    services.store.close()


#: How long stopping waits for the work already running in the executor (queued work is cancelled).
EXECUTOR_STOP_S = 5.0


async def _drain(executor: Executor, timeout_s: float) -> None:
    """Cancel the executor's queued work and wait, without blocking the event loop, for what runs (it may
    write to the store); a job still running after ``timeout_s`` is left to its daemon thread."""
    executor.shutdown(wait=False, cancel_futures=True)
    done = threading.Event()
    threading.Thread(target=lambda: (executor.shutdown(wait=True), done.set()), name="gs-drain", daemon=True).start()
    deadline = time.monotonic() + timeout_s
    while not done.is_set():
        if time.monotonic() > deadline:
            log.warning("work still running in the executor after %.0f s; closing the store anyway", timeout_s)
            return
        await asyncio.sleep(0.05)


def _tasks_of(started: Any) -> list[asyncio.Task[Any]]:
    """The asyncio tasks a background starter returned (a task, or an object holding ``tasks``)."""
    if isinstance(started, asyncio.Task):
        return [started]
    return [t for t in getattr(started, "tasks", ()) if isinstance(t, asyncio.Task)]


def create_app(services: Services) -> FastAPI:
    from groundstation.service.routers import ROUTERS

    @contextlib.asynccontextmanager
    async def lifespan(_: FastAPI) -> AsyncIterator[None]:
        services.fleet.start()
        started = [starter(services) for starter in services.background]
        try:
            yield
        finally:
            await stop_services(services, started)

    app = FastAPI(title="groundstation", version=VERSION, lifespan=lifespan,
                  description="Ground station for oil-spill response: spills, plans, vehicles, missions, camera.")
    config = services.config
    tokens = Tokens(services.token, config.tokens)
    app.state.services = services
    app.state.tokens = tokens
    app.state.auth = TokenCheck(tokens)
    install_error_handlers(app)
    for router in ROUTERS:
        app.include_router(router, prefix="/api")
    app.openapi = lambda: _openapi_with_errors(app)  # type: ignore[method-assign]
    # outermost last: Host first, then the token (before any body is read), then the body limits
    app.add_middleware(JsonGuard, max_bytes=config.max_json_bytes)
    app.add_middleware(BodyLimit, max_bytes=config.max_body_bytes)
    app.add_middleware(AuthGate, tokens=tokens)
    app.add_middleware(HostCheck, allowed=allowed_hosts(config.host, config.allowed_hosts))
    _mount_web(app, services)
    return app


#: Error answers every operation may give; the secured ones (token, body, vehicle) add theirs.
_ANY_ERRORS = {"400": "invalid input, or a Host header this service does not answer to",
               "404": "a record the request names does not exist", "409": "not allowed in the current state",
               "422": "the request does not match its schema, or no plan can be made",
               "500": "a defect of the service (reported in its log)", "503": "not available (no camera ...)"}
_SECURED_ERRORS = {"401": "no bearer token", "403": "a wrong token", "413": "the body is larger than the limit",
                   "502": "the vehicle refused or its link failed", "504": "the vehicle did not answer in time"}


def _openapi_with_errors(app: FastAPI) -> dict[str, Any]:
    """The generated schema, with the error answers (one ``ErrorBody`` shape) declared on every operation."""
    if app.openapi_schema:
        return app.openapi_schema
    from fastapi.openapi.utils import get_openapi

    from groundstation.service.routers.deps import ErrorBody

    schema = get_openapi(title=app.title, version=app.version, description=app.description, routes=app.routes)
    schema.setdefault("components", {}).setdefault("schemas", {})["ErrorBody"] = ErrorBody.model_json_schema()
    ref = {"content": {"application/json": {"schema": {"$ref": "#/components/schemas/ErrorBody"}}}}
    for ops in schema.get("paths", {}).values():
        for op in ops.values():
            errors = {**_ANY_ERRORS, **(_SECURED_ERRORS if op.get("security") else {})}
            responses = op.setdefault("responses", {})
            for status, description in errors.items():
                responses.setdefault(status, {"description": description, **ref})
    app.openapi_schema = schema
    return schema


def _mount_web(app: FastAPI, services: Services) -> None:
    root = services.config.static_dir
    if root is None:
        try:
            from groundstation.web_assets import web_root

            root = web_root(services.env)
        except (ImportError, E.InputError) as exc:
            message = str(exc)

            @app.get("/", include_in_schema=False)
            async def _no_dashboard() -> HTMLResponse:
                return HTMLResponse(f"<h1>groundstation</h1><p>The API is at <a href='/docs'>/docs</a>. "
                                    f"The dashboard is not installed: {html.escape(message)}</p>")
            return
    app.mount("/", StaticFiles(directory=root, html=True), name="web")
