"""Map refusals onto HTTP: bad request 422, not for this source 409, busy 503.

Every 422 has FastAPI's shape, ``{"detail": [{"loc": ["body", field, ...], "msg": ..., "type": ...}]}``,
one item per problem, and each ``msg`` starts with the field's name and, for a number, gives the
limit in the unit the caller used (``speed_m_s: 30 m/s is above the limit 25 m/s (90 km/h)``):
the page shows ``msg`` beside the field named by the last element of ``loc``. The pieces:

* ``RejectNonFiniteJson`` (ASGI middleware): JSON has no NaN/Infinity, but Python's parser
  accepts the literals ``NaN``, ``Infinity`` and ``-Infinity``; every request body with one is
  refused here, before any route sees it, naming where it was.
* ``validation_detail``: pydantic's errors (a bool for a number, an unknown field, a value out of
  range — see ``app/limits.py``) as JSON-safe items; the input value itself is not echoed (a
  non-finite one would make the error response unserialisable: HTTP 500).
* ``ParamError`` (the parameter spec's refusals) the same way, one item per reason.
"""
from __future__ import annotations

import json
from typing import Any, Iterable

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse

from app.control.params import ParamError
from app.live.source import NotSupported, SourceUnavailable

BODY_METHODS = frozenset({"POST", "PUT", "PATCH", "DELETE"})
MAX_BODY_BYTES = 1 << 20  # no request body of this API is near 1 MiB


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


# -- NaN / Infinity -------------------------------------------------------------------------------------
class _NonFinite:
    def __init__(self, literal: str) -> None:
        self.literal = literal


def _first_non_finite(value: Any, path: list) -> tuple[list, str] | None:
    if isinstance(value, _NonFinite):
        return path, value.literal
    if isinstance(value, dict):
        items: Iterable = value.items()
    elif isinstance(value, list):
        items = enumerate(value)
    else:
        return None
    for key, item in items:
        found = _first_non_finite(item, [*path, key])
        if found is not None:
            return found
    return None


def non_finite_detail(body: bytes) -> list[dict] | None:
    """The 422 detail for a JSON body holding NaN/Infinity/-Infinity, else None (also for a body
    that is not JSON at all: the route says what is wrong with it)."""
    if b"NaN" not in body and b"Infinity" not in body:
        return None  # the literals cannot be there: skip the second parse
    try:
        doc = json.loads(body, parse_constant=_NonFinite)
    except (ValueError, UnicodeDecodeError):
        return None
    found = _first_non_finite(doc, [])
    if found is None:
        return None
    path, literal = found
    where = ".".join(str(p) for p in path)
    msg = f"{where}: {literal} is not a number JSON allows; send a finite number" if where else \
        f"{literal} is not a number JSON allows; send a finite number"
    return [{"loc": ["body", *path], "msg": msg, "type": "finite_number"}]


def _is_json(headers: list[tuple[bytes, bytes]]) -> bool:
    for key, value in headers:
        if key.lower() == b"content-type":
            return b"json" in value.lower()
    return True  # no content type: FastAPI reads the body as JSON


class RejectNonFiniteJson:
    """ASGI middleware: a request body with NaN/±Infinity never reaches a route (422, naming the field).

    Add it inside the access control (``app.add_middleware`` before ``OperatorOnly``), so a
    viewer's request is refused for its token first."""

    def __init__(self, app) -> None:
        self.app = app

    async def __call__(self, scope, receive, send) -> None:
        if scope["type"] != "http" or scope["method"] not in BODY_METHODS or not _is_json(scope["headers"]):
            await self.app(scope, receive, send)
            return
        messages = []
        chunks = []
        size = 0
        while True:
            message = await receive()
            messages.append(message)
            if message["type"] != "http.request":
                break  # a disconnect: let the app see it
            chunks.append(message.get("body", b""))
            size += len(chunks[-1])
            if size > MAX_BODY_BYTES:
                response = JSONResponse(status_code=413, content={"detail": f"request body over {MAX_BODY_BYTES} bytes"})
                await response(scope, receive, send)
                return
            if not message.get("more_body", False):
                break
        detail = non_finite_detail(b"".join(chunks)) if messages[-1]["type"] == "http.request" else None
        if detail is not None:
            response = JSONResponse(status_code=422, content={"detail": detail})
            await response(scope, receive, send)
            return
        pending = list(messages)

        async def replay():
            if pending:
                return pending.pop(0)
            return await receive()
        await self.app(scope, replay, send)


def install_error_handlers(app: FastAPI) -> None:
    @app.exception_handler(RequestValidationError)
    async def _invalid(request: Request, exc: RequestValidationError) -> JSONResponse:
        return JSONResponse(status_code=422, content={"detail": validation_detail(exc.errors())})

    @app.exception_handler(ParamError)
    async def _param_error(request: Request, exc: ParamError) -> JSONResponse:
        return JSONResponse(status_code=422, content={"detail": param_error_detail(exc)})

    @app.exception_handler(NotSupported)
    async def _not_supported(request: Request, exc: NotSupported) -> JSONResponse:
        return JSONResponse(status_code=409, content={"detail": str(exc) or "not supported by this source"})

    @app.exception_handler(SourceUnavailable)
    async def _unavailable(request: Request, exc: SourceUnavailable) -> JSONResponse:
        return JSONResponse(status_code=503, content={"detail": str(exc) or "the source is unavailable"})

    @app.exception_handler(TimeoutError)
    async def _timeout(request: Request, exc: TimeoutError) -> JSONResponse:
        return JSONResponse(status_code=503, content={"detail": str(exc) or "the source did not answer in time"})
