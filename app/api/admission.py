"""Admission control for anonymous callers: HTTP 429 with Retry-After before any work is done.

Anyone may watch (app/auth.py), so anyone can send requests; each one costs the server's process
CPU, and the flight loop is a thread of that process. ``Admission`` (ASGI middleware, outermost)
gives every caller without the operator token two token buckets per client address — one for
all its requests, one for the costly routes (``COSTLY``: plans, pictures, downloads; see
app/api/costly.py) — and the anonymous callers together one more of each. A request over any
of them is answered 429 at once, with ``Retry-After`` (whole seconds) and a one-line reason.
The operator (a valid bearer token) is never rate-limited: an operator action is answered
whatever the viewers do. WebSockets (the stream) pass: one connection, the hub's fixed rate.
"""
from __future__ import annotations

import contextvars
import math
import threading
import time
from dataclasses import dataclass, field

from app.auth import AccessPolicy, is_operator_route

# (method, path or path prefix ending in "/"): routes whose request costs more than a cheap read. A sweep's
# pictures are files written by `gustguard sweep --out`, sent as they are (a viewer's sweep card loads three at
# once, again at every reload): the general budgets cover them.
COSTLY = (("POST", "/api/survey/plan"), ("POST", "/api/survey"), ("POST", "/api/margins"), ("POST", "/api/replay"),
          ("POST", "/api/mission"), ("GET", "/api/survey/checkpoints.png"), ("GET", "/api/survey/detail/"),
          ("GET", "/api/logs/"))
MAX_TRACKED_CLIENTS = 10_000
# True while a request with the operator's token is handled (app/api/costly.py gives its jobs the places
# kept for the operator)
operator_request: contextvars.ContextVar[bool] = contextvars.ContextVar("operator_request", default=False)


@dataclass(frozen=True)
class Budget:
    """A token bucket: ``rate_per_s`` sustained, ``burst`` at once."""
    rate_per_s: float
    burst: float


@dataclass(frozen=True)
class AdmissionLimits:
    per_client: Budget = field(default_factory=lambda: Budget(200.0, 400.0))
    anonymous_total: Budget = field(default_factory=lambda: Budget(400.0, 800.0))
    costly_per_client: Budget = field(default_factory=lambda: Budget(1.0, 4.0))
    costly_total: Budget = field(default_factory=lambda: Budget(3.0, 6.0))


class _Bucket:
    __slots__ = ("tokens", "stamp")

    def __init__(self, budget: Budget, now: float) -> None:
        self.tokens = budget.burst
        self.stamp = now

    def wait_s(self, budget: Budget, now: float) -> float:
        """0 if a token was taken now, else how long until one is there."""
        self.tokens = min(budget.burst, self.tokens + (now - self.stamp) * budget.rate_per_s)
        self.stamp = now
        if self.tokens >= 1.0:
            self.tokens -= 1.0
            return 0.0
        return (1.0 - self.tokens) / budget.rate_per_s


def is_costly(method: str, path: str) -> bool:
    for m, p in COSTLY:
        if method == m and (path == p or (p.endswith("/") and path.startswith(p))):
            return True
    return False


class Admission:
    """ASGI middleware (see the module docstring)."""

    def __init__(self, app, policy: AccessPolicy, limits: AdmissionLimits | None = None) -> None:
        self.app = app
        self.policy = policy
        self.limits = limits or AdmissionLimits()
        self._lock = threading.Lock()
        self._clients: dict[str, list[_Bucket]] = {}
        now = time.monotonic()
        self._total = _Bucket(self.limits.anonymous_total, now)
        self._costly_total = _Bucket(self.limits.costly_total, now)
        self.refused = 0

    def _operator(self, scope) -> bool:
        if not self.policy.enabled:
            return True
        for name, value in scope.get("headers", ()):
            if name == b"authorization":
                return self.policy.allows(self.policy.bearer_from(value.decode("latin-1")))
        return False

    def _refusal(self, ip: str, costly: bool) -> tuple[float, str] | None:
        lim = self.limits
        now = time.monotonic()
        with self._lock:
            buckets = self._clients.get(ip)
            if buckets is None:
                if len(self._clients) >= MAX_TRACKED_CLIENTS:
                    self._forget_idle(now)
                buckets = self._clients[ip] = [_Bucket(lim.per_client, now), _Bucket(lim.costly_per_client, now)]
            wait = buckets[0].wait_s(lim.per_client, now)
            if wait:
                return wait, f"too many requests from {ip}: at most {lim.per_client.rate_per_s:g}/s"
            wait = self._total.wait_s(lim.anonymous_total, now)
            if wait:
                return wait, f"too many requests from viewers: at most {lim.anonymous_total.rate_per_s:g}/s in all"
            if not costly:
                return None
            wait = buckets[1].wait_s(lim.costly_per_client, now)
            if wait:
                return wait, (f"too many costly requests from {ip}: at most {lim.costly_per_client.rate_per_s:g}/s "
                              f"(plans, margins, pictures, downloads)")
            wait = self._costly_total.wait_s(lim.costly_total, now)
            if wait:
                return wait, (f"too many costly requests from viewers: at most {lim.costly_total.rate_per_s:g}/s "
                              f"in all (plans, margins, pictures, downloads)")
        return None

    def _forget_idle(self, now: float) -> None:
        """Drop the clients whose buckets have refilled (they would start full again anyway)."""
        lim = self.limits
        refill_s = max(lim.per_client.burst / lim.per_client.rate_per_s,
                       lim.costly_per_client.burst / lim.costly_per_client.rate_per_s)
        for ip in [ip for ip, b in self._clients.items() if now - b[0].stamp > refill_s]:
            del self._clients[ip]
        if len(self._clients) >= MAX_TRACKED_CLIENTS:  # all busy: forget the oldest half
            for ip in sorted(self._clients, key=lambda k: self._clients[k][0].stamp)[:MAX_TRACKED_CLIENTS // 2]:
                del self._clients[ip]

    async def __call__(self, scope, receive, send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        if self._operator(scope):
            token = operator_request.set(True)
            try:
                await self.app(scope, receive, send)
            finally:
                operator_request.reset(token)
            return
        client = scope.get("client")
        ip = client[0] if client else "?"
        # an operator route asked without the token does no work (OperatorOnly answers 401 before the
        # body is read), so it is charged to the general budgets only, never to the costly ones
        method, path = scope["method"], scope["path"]
        costly = is_costly(method, path) and not is_operator_route(method, path)
        refused = self._refusal(ip, costly)
        if refused is None:
            await self.app(scope, receive, send)
            return
        self.refused += 1
        wait_s, reason = refused
        retry = max(1, math.ceil(wait_s))
        body = ('{"detail":"%s; retry after %d s"}' % (reason, retry)).encode()
        await send({"type": "http.response.start", "status": 429, "headers": [
            (b"content-type", b"application/json"), (b"retry-after", str(retry).encode()),
            (b"content-length", str(len(body)).encode())]})
        await send({"type": "http.response.body", "body": body})
