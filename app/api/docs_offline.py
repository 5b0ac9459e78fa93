"""/docs (Swagger UI) from the project's own files, and /favicon.ico: nothing from a CDN.

Swagger UI's JavaScript and CSS come from the ``swagger-ui-bundle`` package (its
``swagger_ui_path`` folder), served under ``/docs/assets``; FastAPI's own /docs would load
them from jsDelivr and show a blank page offline. The ReDoc page (also CDN-only) is not served.
"""
from __future__ import annotations

from pathlib import Path

from fastapi import FastAPI
from fastapi.openapi.docs import get_swagger_ui_html, get_swagger_ui_oauth2_redirect_html
from fastapi.responses import FileResponse, HTMLResponse
from fastapi.staticfiles import StaticFiles
from swagger_ui_bundle import swagger_ui_path

ASSETS = "/docs/assets"


def install_offline_docs(app: FastAPI, favicon: Path) -> None:
    """Add GET /docs, its assets and OAuth2 redirect page, and GET /favicon.ico (``favicon``) to
    ``app``, which must have been made with ``docs_url=None`` (FastAPI's CDN page)."""
    title = f"{app.title} — API"

    @app.get("/docs", include_in_schema=False)
    def docs() -> HTMLResponse:
        return get_swagger_ui_html(openapi_url=app.openapi_url, title=title,
                                   swagger_js_url=f"{ASSETS}/swagger-ui-bundle.js",
                                   swagger_css_url=f"{ASSETS}/swagger-ui.css",
                                   swagger_favicon_url="/favicon.ico",
                                   oauth2_redirect_url="/docs/oauth2-redirect")

    @app.get("/docs/oauth2-redirect", include_in_schema=False)
    def oauth2_redirect() -> HTMLResponse:
        return get_swagger_ui_oauth2_redirect_html()

    @app.get("/favicon.ico", include_in_schema=False)
    def favicon_ico() -> FileResponse:
        return FileResponse(favicon, media_type="image/x-icon")

    app.mount(ASSETS, StaticFiles(directory=swagger_ui_path), name="docs-assets")
