"""Anonymous callers are rate-limited before any work is done; the operator never is. Against a real
``gustguard serve``: twelve viewers' plan previews sent at once get a few answers and the rest
HTTP 429 with Retry-After (whole seconds) and a one-line reason; the same burst with the operator's
token is answered in full. (The budgets: app/api/admission.py ``AdmissionLimits``.)"""
from __future__ import annotations

import concurrent.futures

import httpx

from app.api.admission import AdmissionLimits

REFUSED_PLAN = {"altitude_m": 2.0}  # 229887 photos: refused (422) in closed form, still a costly route


def burst(base: str, headers: dict, n: int) -> list[httpx.Response]:
    def one(_):
        return httpx.post(base + "/api/survey/plan", json=REFUSED_PLAN, headers=headers, timeout=60)
    with concurrent.futures.ThreadPoolExecutor(n) as pool:
        return list(pool.map(one, range(n)))


def test_a_burst_of_viewer_plans_is_cut_to_the_budget_with_retry_after(server):
    limits = AdmissionLimits()
    answers = burst(server.base, {}, 12)
    codes = sorted(r.status_code for r in answers)
    refused = [r for r in answers if r.status_code == 429]
    assert set(codes) <= {422, 429}, codes
    assert len(refused) >= 12 - limits.costly_per_client.burst - 2, codes  # the burst, and a token or two refilled
    for r in refused:
        assert int(r.headers["retry-after"]) >= 1
        assert "costly requests" in r.json()["detail"] and "retry after" in r.json()["detail"]
    ok = [r for r in answers if r.status_code == 422]
    assert ok and "229887 photos" in ok[0].json()["detail"][0]["msg"]


def test_the_operator_is_never_rate_limited(server):
    answers = burst(server.base, server.auth, 12)
    assert [r.status_code for r in answers] == [422] * 12
