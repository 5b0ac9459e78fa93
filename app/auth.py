"""Access control: anyone may watch, only an operator (bearer token) may act.

The token comes from ``--token`` or ``GUSTGUARD_TOKEN``; with neither, a random one is made at
start and the URL carrying it (``?token=…``) is printed, as notebook servers do, so a fresh
``docker run`` is never an open control surface. ``--no-auth`` is accepted only on a loopback
address.
"""
from __future__ import annotations

import hmac
import ipaddress
import os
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
