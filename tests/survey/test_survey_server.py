"""The survey through the real dashboard server: plan, fly both runs in the background, results."""
import os
import signal
import time
from pathlib import Path

import httpx
import pytest

from tests.support.dashboard_proc import ServerProcess, wait_for

pytestmark = [pytest.mark.slow]

SMALL = {"area_north_m": 120.0, "area_east_m": 80.0, "altitude_m": 60.0, "check_points": 40}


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
    deadline = time.monotonic() + 900  # ~1 min on a quiet box; generous for a loaded one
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
    t1 = httpx.get(f"{base}/api/state", timeout=10).json()["t"]  # the live loop kept running (its rate: bench/)
    wait_for(lambda: httpx.get(f"{base}/api/state", timeout=10).json()["t"] > t1 + 0.5, 20)


def children_of(pid: int) -> set[int]:
    """Live processes whose parent is ``pid`` (from /proc)."""
    kids = set()
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid and fields[0] != "Z":
            kids.add(int(stat.parent.name))
    return kids


def alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def start_default_survey(srv) -> set[int]:
    """Start the default survey (400 m x 300 m, both runs: a minute or more) and return the
    server's new child processes (the survey worker)."""
    before = children_of(srv.proc.pid)
    r = httpx.post(f"{srv.base}/api/survey", json={}, headers=srv.auth, timeout=10)
    assert r.status_code == 202, r.text
    deadline = time.monotonic() + 20
    while not (children_of(srv.proc.pid) - before) and time.monotonic() < deadline:
        time.sleep(0.2)
    workers = children_of(srv.proc.pid) - before
    assert workers, "no survey worker process appeared"
    time.sleep(2.0)  # well into the flight
    assert httpx.get(f"{srv.base}/api/survey", timeout=10).json()["state"] == "running"
    return workers


@pytest.mark.parametrize("how", ["sigterm", "sigkill"])
def test_a_survey_in_flight_neither_holds_up_nor_outlives_the_server(how):
    srv = ServerProcess().start()
    workers: set[int] = set()
    try:
        workers = start_default_survey(srv)
        t0 = time.monotonic()
        if how == "sigterm":
            srv.stop(timeout_s=30)
        else:
            srv.kill()
        stopped_s = time.monotonic() - t0
        deadline = time.monotonic() + 10
        while any(alive(pid) for pid in workers) and time.monotonic() < deadline:
            time.sleep(0.2)
        assert not [pid for pid in workers if alive(pid)], f"survey worker outlived the server ({how})"
        assert stopped_s < 15, f"the server took {stopped_s:.1f} s to stop with a survey in flight"
    finally:
        srv.stop()
        for pid in workers:
            if alive(pid):
                os.kill(pid, signal.SIGKILL)
