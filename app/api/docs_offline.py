"""/docs from the project's own installed files, and /favicon.ico: nothing from a CDN.

FastAPI's own page loads Swagger UI from jsDelivr and is blank offline; ``fastapi-offline``
serves the same page with the files it ships (Swagger UI 5, which reads FastAPI's OpenAPI 3.1),
here under ``/docs/assets``. No /redoc: ReDoc still fetches its logo from its CDN.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

from fastapi import FastAPI
from fastapi.responses import FileResponse
from fastapi_offline import FastAPIOffline

ASSETS = "/docs/assets"


def offline_docs_app(**kwargs: Any) -> FastAPI:
    """``FastAPI(**kwargs)`` with /docs served offline (its icon: /favicon.ico)."""
    return FastAPIOffline(redoc_url=None, favicon_url="/favicon.ico", static_url=ASSETS, **kwargs)


def install_favicon(app: FastAPI, favicon: Path) -> None:
    """GET /favicon.ico: ``favicon`` (the page and the API pages share it)."""
    @app.get("/favicon.ico", include_in_schema=False)
    def favicon_ico() -> FileResponse:
        return FileResponse(favicon, media_type="image/x-icon")
