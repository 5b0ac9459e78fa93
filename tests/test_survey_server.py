"""The survey through the real dashboard server: plan, fly both runs in the background, results."""
import time

import httpx
import pytest

from dashboard_proc import ServerProcess

SMALL = {"area_north_m": 120.0, "area_east_m": 80.0, "altitude_m": 60.0, "check_points": 40}


@pytest.fixture(scope="module")
def server():
    proc = ServerProcess().start()
    yield proc
    proc.stop()


def test_plan_is_instant_and_flying_needs_the_operator(server):
    base = server.base
    plan = httpx.post(f"{base}/api/survey/plan", json=SMALL, timeout=10).json()["plan"]
    assert plan["photos"] > 0 and plan["lines"] >= 2 and plan["gsd_cm"] == pytest.approx(60 / 80 * 2.193, rel=0.01)
    assert httpx.post(f"{base}/api/survey", json=SMALL, timeout=10).status_code == 401
    assert httpx.get(f"{base}/api/survey", timeout=10).json()["state"] == "idle"
    bad = httpx.post(f"{base}/api/survey/plan", json={"altitude_m": -5}, timeout=10)
    assert bad.status_code == 422


def test_survey_flies_both_runs_and_reports_the_comparison(server):
    base = server.base
    r = httpx.post(f"{base}/api/survey", json={**SMALL, "compensation": "both"}, headers=server.auth, timeout=10)
    assert r.status_code == 202, r.text
    assert httpx.post(f"{base}/api/survey", json=SMALL, headers=server.auth, timeout=10).status_code == 409
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline:
        st = httpx.get(f"{base}/api/survey", timeout=10).json()
        if st["state"] in ("done", "failed"):
            break
        time.sleep(1.0)
    assert st["state"] == "done", st
    runs = {run["compensation"]: run for run in st["result"]["runs"]}
    assert set(runs) == {True, False}
    for run in runs.values():
        assert run["dem_rmse_m"] > 0 and run["gaps"] >= 0
    assert runs[True]["blur_px_p95"] < runs[False]["blur_px_p95"]  # compensation steadies the camera
    detail = httpx.get(f"{base}/api/survey/detail/on", timeout=10).json()
    assert len(detail["photos"]) == st["result"]["plan"]["photos"]
    assert httpx.get(f"{base}/api/state", timeout=10).json()["loop_hz"] > 900  # the live loop kept its rate
