"""Map the FlightSource's refusals onto HTTP: bad request 422, not for this source 409, busy 503."""
from __future__ import annotations

from fastapi import FastAPI, Request
from fastapi.responses import JSONResponse

from app.control.params import ParamError
from app.source import NotSupported, SourceUnavailable


def param_error_detail(exc: ParamError, where: str = "body") -> list[dict]:
    """FastAPI-shaped 422 details, one per reason (reasons start with the parameter's name)."""
    detail = []
    for reason in exc.reasons:
        name = reason.split(":", 1)[0]
        detail.append({"loc": [where, name], "msg": reason, "type": "value_error"})
    return detail


def install_error_handlers(app: FastAPI) -> None:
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
