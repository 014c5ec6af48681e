"""The one place where errors become HTTP answers.

- :class:`~quadavoid_app.errors.NotFound` -> 404 ``{"detail": "scenario 'x' not found"}``
- :class:`~quadavoid_app.errors.InvalidInput` -> 422 ``{"detail": "<field>: <message>", "field": ...}``
- a body that fails the request schema -> 422, the detail naming each field by
  its dotted path (``body.scenario.obstacles[0].radius: ...``)
- :class:`~quadavoid_app.errors.Conflict` -> 409, as 422 (a live edit that would put an
  obstacle onto the vehicle)
- :class:`~quadavoid_app.errors.Busy` -> 429 with ``Retry-After`` (too many batch jobs waiting)
- :class:`~quadavoid_app.errors.NotReady` -> 503 with ``Retry-After`` (the kernel still loading,
  the live process starting again)
- anything unexpected -> 500 with a JSON detail (and a log line); the server
  goes on serving.

413 for oversized bodies comes from :mod:`.middleware`, before any of this.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exception_handlers import http_exception_handler
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse, Response
from starlette.exceptions import HTTPException as StarletteHTTPException
from starlette.routing import compile_path

from ..errors import Busy, Conflict, InvalidInput, NotFound, NotReady, QuadavoidError
from ..validation import error_field, error_message, field_path
from .schemas import ErrorPublic

__all__ = ["install_error_handlers", "field_path", "describe_validation_errors", "ERROR_RESPONSES",
           "CONFLICT_RESPONSE"]

log = logging.getLogger("quadavoid.api")

_MAX_LISTED = 5

ERROR_RESPONSES: dict[int | str, dict[str, Any]] = {
    400: {"model": ErrorPublic, "description": "A host name this server does not answer to"},
    401: {"model": ErrorPublic, "description": "Token missing or wrong (a server started with a token)"},
    403: {"model": ErrorPublic, "description": "A change requested by a page of another origin"},
    404: {"model": ErrorPublic, "description": "Unknown name or id"},
    408: {"model": ErrorPublic, "description": "The body did not arrive in time"},
    413: {"model": ErrorPublic, "description": "Body over the size limit"},
    415: {"model": ErrorPublic, "description": "A body not sent as application/json"},
    422: {"model": ErrorPublic, "description": "Invalid input or malformed JSON: the detail names the field"},
    503: {"model": ErrorPublic, "description": "Not ready yet (the kernel loading, the live process "
                                               "starting again): try again after Retry-After seconds"},
}
"""The error answers every API route documents (for ``APIRouter(responses=...)``)."""

CONFLICT_RESPONSE: dict[int | str, dict[str, Any]] = {
    409: {"model": ErrorPublic, "description": "The edit would put an obstacle onto the vehicle "
                                               "(or the ghost) where it flies now"},
}
"""The answer of the live edits that can meet the vehicle."""


def describe_validation_errors(errors: Sequence[dict[str, Any]]) -> tuple[str, list[dict[str, str]]]:
    """A readable detail naming each field, and the errors as ``{field, message}`` items."""
    items = []
    for err in errors:
        items.append({"field": error_field(err), "message": error_message(err)})
    shown = [f"{i['field']}: {i['message']}" if i["field"] else i["message"] for i in items[:_MAX_LISTED]]
    if len(items) > _MAX_LISTED:
        shown.append(f"and {len(items) - _MAX_LISTED} more")
    return "; ".join(shown) or "invalid request", items


async def _not_found(request: Request, exc: Exception) -> JSONResponse:
    return JSONResponse({"detail": str(exc)}, status_code=404)


async def _invalid_input(request: Request, exc: Exception) -> JSONResponse:
    assert isinstance(exc, InvalidInput)
    return JSONResponse({"detail": str(exc), "field": exc.field}, status_code=422)


async def _conflict(request: Request, exc: Exception) -> JSONResponse:
    assert isinstance(exc, Conflict)
    return JSONResponse({"detail": str(exc), "field": exc.field}, status_code=409)


async def _busy(request: Request, exc: Exception) -> JSONResponse:
    assert isinstance(exc, Busy)
    return JSONResponse({"detail": str(exc)}, status_code=429,
                        headers={"Retry-After": str(exc.retry_after)})


async def _not_ready(request: Request, exc: Exception) -> JSONResponse:
    assert isinstance(exc, NotReady)
    return JSONResponse({"detail": str(exc)}, status_code=503,
                        headers={"Retry-After": str(exc.retry_after)})


async def _other_domain_error(request: Request, exc: Exception) -> JSONResponse:
    return JSONResponse({"detail": str(exc)}, status_code=422)


async def _request_validation(request: Request, exc: Exception) -> JSONResponse:
    assert isinstance(exc, RequestValidationError)
    detail, items = describe_validation_errors(exc.errors())
    return JSONResponse({"detail": detail, "errors": items}, status_code=422)


_HTTP_METHODS = frozenset(("get", "put", "post", "delete", "options", "head", "patch", "trace"))


def allowed_methods(request: Request) -> list[str]:
    """Every method the API's description documents at the request's path (FastAPI makes one
    route per method, and the router's 405 names only the first route's); empty for a path
    it does not describe."""
    path = request.url.path
    methods: set[str] = set()
    for template, operations in request.app.openapi().get("paths", {}).items():
        if compile_path(template)[0].match(path):
            methods |= {m.upper() for m in operations if m in _HTTP_METHODS}
    if "GET" in methods:
        methods.add("HEAD")  # answered wherever GET is
    return sorted(methods)


async def _http_error(request: Request, exc: Exception) -> Response:
    assert isinstance(exc, StarletteHTTPException)
    if exc.status_code == 405:
        allow = ", ".join(allowed_methods(request)) or (exc.headers or {}).get("Allow", "")
        return JSONResponse({"detail": f"method {request.method} is not allowed here (allowed: {allow})"},
                            status_code=405, headers={"Allow": allow})
    return await http_exception_handler(request, exc)


async def _unexpected(request: Request, exc: Exception) -> JSONResponse:
    log.exception("unexpected error in %s %s", request.method, request.url.path, exc_info=exc)
    return JSONResponse({"detail": f"internal error ({type(exc).__name__})"}, status_code=500)


def install_error_handlers(app: FastAPI) -> None:
    """Register the handlers above on ``app``."""
    app.add_exception_handler(NotFound, _not_found)
    app.add_exception_handler(InvalidInput, _invalid_input)
    app.add_exception_handler(Conflict, _conflict)
    app.add_exception_handler(Busy, _busy)
    app.add_exception_handler(NotReady, _not_ready)
    app.add_exception_handler(QuadavoidError, _other_domain_error)
    app.add_exception_handler(RequestValidationError, _request_validation)
    app.add_exception_handler(StarletteHTTPException, _http_error)
    app.add_exception_handler(Exception, _unexpected)
