"""Map refusals onto HTTP: bad request 422, not for this source 409, too many costly requests 429, busy 503.

Every 422 has FastAPI's shape, ``{"detail": [{"loc": ["body", field, ...], "msg": ..., "type": ...}]}``,
one item per problem, and each ``msg`` starts with the field's name and, for a number, gives the
limit in the unit the caller used (``speed_m_s: 30 m/s is above the limit 25 m/s (90 km/h)``):
the page shows ``msg`` beside the field named by the last element of ``loc``. The pieces:

* ``app/api/body_guard.py`` (ASGI middleware): what JSON cannot carry safely (NaN/Infinity,
  deep nesting, huge numbers, lone surrogates, duplicate keys, malformed text) is refused for
  every route alike, before any route sees it, naming where it was.
* ``validation_detail``: pydantic's errors (a bool for a number, an unknown field, a value out of
  range — see ``app/limits.py``) as JSON-safe items; the input value itself is not echoed (a
  non-finite one would make the error response unserialisable: HTTP 500).
* ``ParamError`` (the parameter spec's refusals) the same way, one item per reason.
"""
from __future__ import annotations

import json
import math
from typing import Any, Iterable

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse, Response
from fastapi.utils import is_body_allowed_for_status_code
from starlette.exceptions import HTTPException as StarletteHTTPException

from app.api.costly import WorkBusy
from app.control.params import ParamError
from app.live.source import NotSupported, SourceUnavailable



def param_error_detail(exc: ParamError, where: str = "body") -> list[dict]:
    """FastAPI-shaped 422 details, one per reason (reasons start with the parameter's name)."""
    detail = []
    for reason in exc.reasons:
        name = reason.split(":", 1)[0]
        detail.append({"loc": [where, name], "msg": reason, "type": "value_error"})
    return detail


def _loc_text(loc: Iterable[Any]) -> str:
    """``body.wind.speed`` → ``wind.speed`` (the field path the caller wrote)."""
    parts = [str(p) for p in loc]
    if parts and parts[0] in ("body", "query", "path", "header", "cookie"):
        parts = parts[1:]
    return ".".join(parts)


def _message(error: dict) -> str:
    field = _loc_text(error.get("loc", ()))
    msg = str(error.get("msg", "invalid"))
    kind = error.get("type", "")
    if not field:
        return msg
    if msg.startswith(f"{field.rsplit('.', 1)[-1]}:"):  # already says which field (app/limits.py)
        return msg
    if kind == "extra_forbidden":
        return f"{field}: unknown field (not part of this request's body)"
    if kind == "missing":
        return f"{field}: required"
    return f"{field}: {msg[0].lower() + msg[1:] if msg else msg}"


def validation_detail(errors: Iterable[dict]) -> list[dict]:
    """pydantic/FastAPI validation errors as the API's 422 items (no input echoed)."""
    out = []
    for e in errors:
        loc = [p if isinstance(p, (str, int)) else str(p) for p in e.get("loc", ())]
        out.append({"loc": loc, "msg": _message(e), "type": str(e.get("type", "value_error"))})
    return out


class SafeJSONResponse(JSONResponse):
    """A JSON answer that can always be encoded: a lone surrogate in a message (a field name the
    caller sent) is written as its ``\\udXXX`` escape instead of failing the answer (HTTP 500)."""

    def render(self, content: Any) -> bytes:
        text = json.dumps(content, ensure_ascii=False, allow_nan=False, indent=None, separators=(",", ":"))
        return text.encode("utf-8", "backslashreplace")


def install_error_handlers(app: FastAPI) -> None:
    @app.exception_handler(StarletteHTTPException)
    async def _http(request: Request, exc: StarletteHTTPException) -> Response:
        headers = exc.headers
        if not is_body_allowed_for_status_code(exc.status_code):
            return Response(status_code=exc.status_code, headers=headers)
        return SafeJSONResponse(status_code=exc.status_code, content={"detail": exc.detail}, headers=headers)

    @app.exception_handler(RequestValidationError)
    async def _invalid(request: Request, exc: RequestValidationError) -> JSONResponse:
        return SafeJSONResponse(status_code=422, content={"detail": validation_detail(exc.errors())})

    @app.exception_handler(ParamError)
    async def _param_error(request: Request, exc: ParamError) -> JSONResponse:
        return SafeJSONResponse(status_code=422, content={"detail": param_error_detail(exc)})

    @app.exception_handler(NotSupported)
    async def _not_supported(request: Request, exc: NotSupported) -> JSONResponse:
        return SafeJSONResponse(status_code=409, content={"detail": str(exc) or "not supported by this source"})

    @app.exception_handler(SourceUnavailable)
    async def _unavailable(request: Request, exc: SourceUnavailable) -> JSONResponse:
        return SafeJSONResponse(status_code=503, content={"detail": str(exc) or "the source is unavailable"})

    @app.exception_handler(WorkBusy)
    async def _busy(request: Request, exc: WorkBusy) -> JSONResponse:
        return SafeJSONResponse(status_code=429, content={"detail": str(exc)},
                                headers={"Retry-After": str(max(1, math.ceil(exc.retry_after_s)))})

    @app.exception_handler(TimeoutError)
    async def _timeout(request: Request, exc: TimeoutError) -> JSONResponse:
        return SafeJSONResponse(status_code=503, content={"detail": str(exc) or "the source did not answer in time"})
