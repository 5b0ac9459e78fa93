"""Anonymous callers are rate-limited before any work is done; the operator never is. On the
dashboard's app in-process (TestClient: the same middleware and routes as ``gustguard serve``): twelve viewers' plan previews sent at once get a few answers and the rest
HTTP 429 with Retry-After (whole seconds) and a one-line reason; the same burst with the operator's
token is answered in full. (The budgets: app/api/admission.py ``AdmissionLimits``.)"""
from __future__ import annotations

import concurrent.futures

import httpx
import pytest
from fastapi.testclient import TestClient

from app.api.admission import AdmissionLimits
from tests.support.dashboard_in_process import in_process_dashboard

REFUSED_PLAN = {"altitude_m": 2.0}  # 229887 photos: refused (422) in closed form, still a costly route


@pytest.fixture(scope="module")
def operator():
    """The operator's client (its token) on the app with the server's default budgets."""
    with in_process_dashboard() as client:
        yield client


def burst(client: TestClient, n: int) -> list[httpx.Response]:
    def one(_):
        return client.post("/api/survey/plan", json=REFUSED_PLAN)
    with concurrent.futures.ThreadPoolExecutor(n) as pool:
        return list(pool.map(one, range(n)))


def test_a_burst_of_viewer_plans_is_cut_to_the_budget_with_retry_after(operator):
    limits = AdmissionLimits()
    answers = burst(TestClient(operator.app), 12)  # the same app, no token
    codes = sorted(r.status_code for r in answers)
    refused = [r for r in answers if r.status_code == 429]
    assert set(codes) <= {422, 429}, codes
    assert len(refused) >= 12 - limits.costly_per_client.burst - 2, codes  # the burst, and a token or two refilled
    for r in refused:
        assert int(r.headers["retry-after"]) >= 1
        assert "costly requests" in r.json()["detail"] and "retry after" in r.json()["detail"]
    ok = [r for r in answers if r.status_code == 422]
    assert ok and "229887 photos" in ok[0].json()["detail"][0]["msg"]


def test_the_operator_is_never_rate_limited(operator):
    answers = burst(operator, 12)
    assert [r.status_code for r in answers] == [422] * 12
