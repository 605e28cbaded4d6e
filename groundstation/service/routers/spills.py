from __future__ import annotations

from fastapi import APIRouter, Request
from fastapi.responses import JSONResponse, Response
from starlette.datastructures import UploadFile

from groundstation.errors import InputError
from groundstation.service.routers.deps import OperatorDep, SpillId, reply, services

router = APIRouter(prefix="/spills", tags=["spills"])


@router.get("")
async def list_spills(request: Request) -> Response:
    return Response(services(request).spills.list_json(), media_type="application/json")


@router.get("/{spill_id}")
async def get_spill(spill_id: SpillId, request: Request) -> JSONResponse:
    return reply(services(request).spills.get(spill_id))


@router.post("", status_code=201, openapi_extra={"requestBody": {"content": {
    "multipart/form-data": {"schema": {"type": "object", "properties": {"file": {"type": "string",
                                                                                  "format": "binary"}}}},
    "application/geo+json": {"schema": {"type": "object"}}, "application/json": {"schema": {"type": "object"}}}}})
async def upload_spill(request: Request, _: OperatorDep) -> JSONResponse:
    """A slick outline: multipart ``file`` (GeoJSON, KML, KMZ, zipped shapefile, GML) or a GeoJSON body.

    A JSON body is limited to ``max_json_bytes`` (413 above); files to ``max_body_bytes``; every
    outline to 100,000 vertices and 64 levels of JSON nesting; archive members to 64 MiB inflated."""
    s = services(request)
    kind = request.headers.get("content-type", "")
    if kind.startswith("multipart/form-data"):
        form = await request.form(max_files=1, max_fields=4)
        upload = form.get("file")
        if not isinstance(upload, UploadFile):
            raise InputError("the form has no 'file' field; send the slick file as multipart field 'file'")
        return reply(await s.spills.upload(await upload.read(), upload.filename), 201)
    if "json" not in kind:
        raise InputError("send the slick as multipart/form-data (field 'file') or as a GeoJSON body "
                         "(Content-Type: application/geo+json)")
    # parsed in the executor with the files (a large body parsed here would stall every other request)
    return reply(await s.spills.upload(await request.body(), "upload.geojson"), 201)


@router.post("/detect", status_code=201)
async def spill_from_detection(request: Request, _: OperatorDep) -> JSONResponse:
    """Store the latest fused detection as a spill."""
    return reply(services(request).detections.spill_from_detection(), 201)
