"""Anonymous HTTP clients that call every route a viewer may call, as fast as the server answers,
with costly and refused bodies; and an operator who acts every half second and times the answer.

``HostileClients(base, n)``: n asyncio clients (one thread, one event loop: the bench's own CPU
on a 2-core box is the limit, as an attacker's would be on the box next door). Each cycles
through ``REQUESTS`` without honouring Retry-After. ``Operator(base, headers)``: a thread
toggling nothing (it re-sends the gains and the compensation switch as they are) and recording
each answer's latency.
"""
from __future__ import annotations

import asyncio
import threading
import time

import httpx

_DEEP = '{"obs_h": ' + "[" * 3000 + "]" * 3000 + "}"
_DEEP_OBJ = '{"a":' * 3000 + "1" + "}" * 3000
_BIG_INT = '{"altitude_m": ' + "9" * 5000 + "}"
_SURROGATE = '{"\\ud800": 20}'
_SURROGATE_NESTED = '{"gains": {"\\ud800": 1}}'
_DUP = '{"altitude_m": 60, "altitude_m": 2}'
_NAN = '{"altitude_m": NaN}'
_EXP = '{"altitude_m": 1e999999}'
# (method, path, body text or None); viewer GETs, costly previews and refused bodies
REQUESTS = [
    ("GET", "/api/health", None), ("GET", "/api/state", None), ("GET", "/api/params", None),
    ("GET", "/api/gains", None), ("GET", "/api/wind", None), ("GET", "/api/debug/loop", None),
    ("GET", "/api/logs", None), ("GET", "/api/recording", None), ("GET", "/api/replay", None),
    ("GET", "/api/debug/stream", None), ("GET", "/api/auth", None), ("GET", "/api/helping", None),
    ("GET", "/api/vehicle/modes", None), ("GET", "/api/sweep", None), ("GET", "/api/sweep/pictures/x.png", None),
    ("GET", "/api/mission", None), ("GET", "/api/mission/photos", None), ("GET", "/api/survey", None),
    ("GET", "/api/survey/detail/on", None), ("GET", "/api/survey/checkpoints.png?run=on", None),
    ("GET", "/api/logs/gustguard-20250101-000000/telemetry.csv", None),
    ("POST", "/api/survey/plan", '{"altitude_m": 2}'),  # 229887 photos: refused
    ("POST", "/api/survey/plan", '{"altitude_m": 9.5}'),  # 10540 photos: built (costly)
    ("POST", "/api/survey/plan", '{"altitude_m": 60, "area_north_m": 120, "area_east_m": 80}'),
    ("POST", "/api/survey/plan", _DEEP), ("POST", "/api/survey/plan", _DEEP_OBJ),
    ("POST", "/api/survey/plan", _BIG_INT), ("POST", "/api/survey/plan", _SURROGATE),
    ("POST", "/api/survey/plan", _DUP), ("POST", "/api/survey/plan", _NAN), ("POST", "/api/survey/plan", _EXP),
    ("PUT", "/api/gains", _DEEP), ("PUT", "/api/gains", _SURROGATE),  # operator routes: 401 without the token
    ("POST", "/api/margins", _SURROGATE_NESTED), ("POST", "/api/replay", '{"name": "x"}'),
    ("POST", "/api/survey", '{"altitude_m": 2}'),
]


def percentile(values: list[float], p: float) -> float:
    if not values:
        return float("nan")
    s = sorted(values)
    return s[min(len(s) - 1, int(p * len(s)))]


class HostileClients:
    def __init__(self, base: str, n: int) -> None:
        self.base, self.n = base, n
        self.codes: dict[int, int] = {}
        self.errors = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=lambda: asyncio.run(self._main()), name="hostile", daemon=True)

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(30)

    def reset_counts(self) -> None:
        self.codes = {}
        self.errors = 0

    @property
    def requests(self) -> int:
        return sum(self.codes.values())

    async def _client(self, i: int, http: httpx.AsyncClient) -> None:
        k = i * 7  # each client starts elsewhere in the list
        while not self._stop.is_set():
            method, path, body = REQUESTS[k % len(REQUESTS)]
            k += 1
            try:
                r = await http.request(method, path, content=body,
                                       headers={"content-type": "application/json"} if body else None)
                self.codes[r.status_code] = self.codes.get(r.status_code, 0) + 1
            except httpx.HTTPError:
                self.errors += 1
                await asyncio.sleep(0.05)

    async def _main(self) -> None:
        limits = httpx.Limits(max_connections=self.n, max_keepalive_connections=self.n)
        async with httpx.AsyncClient(base_url=self.base, timeout=30.0, limits=limits) as http:
            await asyncio.gather(*(self._client(i, http) for i in range(self.n)))


class Operator:
    """Operator actions every ``period_s``, each answer's latency recorded (s)."""

    def __init__(self, base: str, headers: dict, period_s: float = 0.5) -> None:
        self.base, self.headers, self.period_s = base, headers, period_s
        self.latencies: list[float] = []
        self.by_action: dict[str, list[float]] = {}  # "PUT /api/gains" -> latencies (s)
        self.failures: list[str] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="operator", daemon=True)

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(30)

    def _run(self) -> None:
        with httpx.Client(base_url=self.base, headers=self.headers, timeout=30.0) as http:
            gains = http.get("/api/gains").json()
            actions = [("PUT", "/api/compensation", {"enabled": bool(gains["comp_en"])}),
                       ("PUT", "/api/gains", {"obs_h": gains["obs_h"]}),
                       ("GET", "/api/state", None), ("POST", "/api/margins", {"gains": {"obs_h": gains["obs_h"]}})]
            k = 0
            while not self._stop.wait(self.period_s):
                method, path, body = actions[k % len(actions)]
                k += 1
                t0 = time.perf_counter()
                try:
                    r = http.request(method, path, json=body)
                    if r.status_code >= 400:
                        self.failures.append(f"{method} {path}: {r.status_code} {r.text[:120]}")
                except httpx.HTTPError as exc:
                    self.failures.append(f"{method} {path}: {exc!r}")
                self.latencies.append(time.perf_counter() - t0)
                self.by_action.setdefault(f"{method} {path}", []).append(self.latencies[-1])
