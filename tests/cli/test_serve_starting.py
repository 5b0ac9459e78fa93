"""A first start, as a new user has it: ``gustguard serve`` with an empty compiled-code cache
(NUMBA_CACHE_DIR pointed at an empty folder), so the flight code compiles for tens of seconds.

Within 3 s of the command, GET /api/health answers ``"starting"`` with what it is doing; while it
starts, the state says so too and an operator's action is refused with that reason (never a
silent timeout); once the loop runs, health is ``"ok"`` and the same action is applied."""
from __future__ import annotations

import time

import httpx
import pytest

from tests.support.dashboard_proc import ServerProcess

pytestmark = pytest.mark.slow
FIRST_ANSWER_S = 3.0
COMPILE_TIMEOUT_S = 900.0  # the whole flight code compiled from nothing on a shared 2-core box


def test_a_first_start_says_starting_at_once_and_acts_once_the_loop_runs(tmp_path):
    srv = ServerProcess(env={"NUMBA_CACHE_DIR": str(tmp_path / "numba-cache")})
    t0 = time.monotonic()
    srv.start(timeout_s=60, ready=lambda health: True)  # the first answer, whatever it says
    first_s = time.monotonic() - t0
    try:
        health = srv.get("/api/health")
        assert first_s < FIRST_ANSWER_S, first_s
        assert health["status"] == "starting" and health["starting_reason"], health

        # the API proper answers while the flight code compiles: the state and a refused action say why
        def api_up_and_starting():
            try:
                s = httpx.get(srv.base + "/api/state", timeout=10)
            except httpx.HTTPError:
                return None
            return s.status_code == 200 and s.json()
        deadline = time.monotonic() + 120
        state = None
        while time.monotonic() < deadline and not state:
            state = api_up_and_starting()
            time.sleep(0.2)
        assert state, "the API did not come up"
        if state["status"] == "starting":  # (a very fast box may be through already)
            assert "compiling" in state["starting_reason"], state
            r = httpx.put(srv.base + "/api/compensation", json={"enabled": False}, headers=srv.auth, timeout=30)
            if srv.get("/api/health")["status"] == "starting":
                assert r.status_code == 503 and "starting" in r.json()["detail"], r.text

        deadline = time.monotonic() + COMPILE_TIMEOUT_S
        while time.monotonic() < deadline and srv.get("/api/health")["status"] != "ok":
            time.sleep(1.0)
        health = srv.get("/api/health")
        assert health["status"] == "ok" and health["starting_reason"] is None, health
        r = httpx.put(srv.base + "/api/compensation", json={"enabled": False}, headers=srv.auth, timeout=30)
        assert r.status_code == 200 and r.json() == {"enabled": False}, r.text
        s = httpx.get(srv.base + "/api/state", timeout=10).json()
        assert s["status"] == "ok" and s["compensation"] is False
        time.sleep(2.0)
        assert srv.get("/api/health")["loop_hz"] > 0
    finally:
        srv.stop()
