"""Access control: anyone may watch, only an operator (bearer token) may act.

The token comes from ``--token`` or ``GUSTGUARD_TOKEN``; with neither, a random one is made at
start and the URL carrying it (``?token=…``) is printed, as notebook servers do, so a fresh
``docker run`` is never an open control surface. ``--no-auth`` is accepted only on a loopback
address.
"""
from __future__ import annotations

import hmac
import ipaddress
import logging
import os
import re
import secrets
from dataclasses import dataclass
from typing import Optional

from fastapi import HTTPException, Request, status

TOKEN_ENV = "GUSTGUARD_TOKEN"
MIN_TOKEN_LENGTH = 16


class AuthConfigError(ValueError):
    """The access-control options cannot be used (refused at start-up)."""


def is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


@dataclass(frozen=True)
class AccessPolicy:
    token: Optional[str]  # None = no auth (loopback only)
    generated: bool = False

    @classmethod
    def from_options(cls, host: str, token: Optional[str], no_auth: bool,
                     environ: Optional[dict] = None) -> "AccessPolicy":
        env = os.environ if environ is None else environ
        if no_auth:
            if not is_loopback(host):
                raise AuthConfigError(f"--no-auth is only allowed on a loopback address, not {host!r}: "
                                      "anyone on the network could fly the vehicle")
            return cls(token=None)
        token = token or env.get(TOKEN_ENV) or None
        if token is None:
            return cls(token=secrets.token_urlsafe(24), generated=True)
        if len(token) < MIN_TOKEN_LENGTH:
            raise AuthConfigError(f"the operator token must be at least {MIN_TOKEN_LENGTH} characters")
        return cls(token=token)

    @property
    def enabled(self) -> bool:
        return self.token is not None

    def allows(self, presented: Optional[str]) -> bool:
        if self.token is None:
            return True
        return presented is not None and hmac.compare_digest(presented.encode(), self.token.encode())

    def bearer_from(self, authorization: Optional[str]) -> Optional[str]:
        if not authorization:
            return None
        scheme, _, value = authorization.partition(" ")
        return value.strip() if scheme.lower() == "bearer" and value.strip() else None

    def require_operator(self, request: Request) -> None:
        """FastAPI dependency for every mutating route: 401 unless the bearer token matches."""
        if not self.allows(self.bearer_from(request.headers.get("authorization"))):
            raise HTTPException(status.HTTP_401_UNAUTHORIZED, "operator token required (Authorization: Bearer …)",
                                headers={"WWW-Authenticate": "Bearer"})

    def login_url(self, host: str, port: int) -> str:
        shown = "127.0.0.1" if host in ("0.0.0.0", "::") else host
        suffix = f"/?token={self.token}" if self.token else "/"
        return f"http://{shown}:{port}{suffix}"


# -- enforcement: one rule for every route -----------------------------------------------------
SAFE_METHODS = frozenset({"GET", "HEAD", "OPTIONS"})
# Unsafe-method routes that change nothing and so stay open to viewers (exact paths).
# a survey plan preview: computed and returned, nothing flown; a tab's own 3D-view camera mode
VIEWER_POSTS = frozenset({"/api/survey/plan", "/api/view/camera"})
UNAUTHORIZED_BODY = b'{"detail":"operator token required (Authorization: Bearer ...)"}'


def is_operator_route(method: str, path: str) -> bool:
    """True for every request that may change something: any method but GET/HEAD/OPTIONS."""
    return method.upper() not in SAFE_METHODS and path not in VIEWER_POSTS


class OperatorOnly:
    """ASGI middleware: a request that may change something needs the operator token.

    It is checked before routing and before the body is read, so a refused request changes
    nothing and learns nothing (no 422 detail, no 404 vs 405). Fail-closed: a route added
    later (by any router) is protected unless it is explicitly listed in ``VIEWER_POSTS``.
    ``on_refused(client_ip, method, path)`` is called for each 401 (e.g. to log it).
    WebSockets (the read-only stream) and safe methods pass.
    """

    def __init__(self, app, policy: AccessPolicy, on_refused=None) -> None:
        self.app = app
        self.policy = policy
        self.on_refused = on_refused

    async def __call__(self, scope, receive, send) -> None:
        if scope["type"] != "http" or not is_operator_route(scope["method"], scope["path"]):
            await self.app(scope, receive, send)
            return
        client = scope.get("client")
        ip = client[0] if client else "?"
        if self.policy.enabled:
            authorization = None
            for name, value in scope.get("headers", ()):
                if name == b"authorization":
                    authorization = value.decode("latin-1")
                    break
            if not self.policy.allows(self.policy.bearer_from(authorization)):
                if self.on_refused is not None:
                    try:
                        self.on_refused(ip, scope["method"], scope["path"])
                    except Exception:  # logging a refusal must never turn it into a 500
                        pass
                await send({"type": "http.response.start", "status": 401, "headers": [
                    (b"content-type", b"application/json"), (b"www-authenticate", b"Bearer"),
                    (b"content-length", str(len(UNAUTHORIZED_BODY)).encode())]})
                await send({"type": "http.response.body", "body": UNAUTHORIZED_BODY})
                return
        from app.live.holder import actor  # who the journal names for this request's actions

        token = actor.set(f"operator@{ip}")
        try:
            await self.app(scope, receive, send)
        finally:
            actor.reset(token)


def document_security(app, policy: AccessPolicy) -> None:
    """Mark every operator operation in the OpenAPI document as needing the bearer token
    (and as possibly answering 401), so /docs shows the lock and clients (and fuzzers) know."""
    if not policy.enabled:
        return
    original = app.openapi

    def openapi() -> dict:
        if app.openapi_schema is not None:
            return app.openapi_schema
        schema = original()
        schema.setdefault("components", {}).setdefault("securitySchemes", {})["operatorToken"] = {
            "type": "http", "scheme": "bearer",
            "description": "the operator token (--token / GUSTGUARD_TOKEN, or the generated one printed at start)"}
        for path, item in schema.get("paths", {}).items():
            for method, op in item.items():
                if isinstance(op, dict) and is_operator_route(method, path):
                    op["security"] = [{"operatorToken": []}]
                    op.setdefault("responses", {}).setdefault(
                        "401", {"description": "missing or wrong operator token; nothing changed"})
        app.openapi_schema = schema
        return schema
    app.openapi = openapi


def client_ip(request: Request) -> str:
    return request.client.host if request.client else "?"


_TOKEN_IN_QUERY = re.compile(r"([?&]token=)[^&\s]*")


def redact_token(text: str) -> str:
    """``/?token=abc&x=1`` → ``/?token=[redacted]&x=1``: the login URL must not leave the token in logs."""
    return _TOKEN_IN_QUERY.sub(r"\1[redacted]", text)


class RedactTokenFilter(logging.Filter):
    """For uvicorn's access log, whose records carry the request path (with its query) in ``args``:
    opening the printed login URL would otherwise write the operator token to the log."""

    def filter(self, record: logging.LogRecord) -> bool:
        if isinstance(record.args, tuple):
            record.args = tuple(redact_token(a) if isinstance(a, str) else a for a in record.args)
        elif isinstance(record.msg, str):
            record.msg = redact_token(record.msg)
        return True
