"""Every route that takes a body refuses the same hostile bodies the same way, on the dashboard's
app in-process (TestClient: the same middleware and routes as ``gustguard serve``, no socket): nesting thousands of levels deep (arrays and objects), a 5000-digit integer,
a huge exponent, lone surrogates (as a key, nested, as a value), a duplicate key, NaN, malformed
text → HTTP 422 in the documented shape, its item naming where (``loc``) and why (``type``, and
``msg`` starting with the field); a body over the size limit → 413. Before, the gains route
answered the first three with HTTP 500 (RecursionError, ValueError) and a lone surrogate key
with a 500 from the error handler itself; other routes answered 400 "There was an error parsing
the body". Nothing changes: the flight goes on with the same gains, wind and time."""
from __future__ import annotations

import pytest
from fastapi.testclient import TestClient

from app.api.admission import AdmissionLimits, Budget
from app.api.body_guard import MAX_BODY_BYTES, MAX_DEPTH
from app.auth import is_operator_route
from tests.support.dashboard_in_process import in_process_dashboard

# name -> (body text, the 422 item's type, its loc after "body", a word its msg holds)
HOSTILE = {
    "deep arrays": ('{"obs_h": ' + "[" * 3000 + "]" * 3000 + "}", "json_too_deep", [], f"at most {MAX_DEPTH}"),
    "deep objects": ('{"a":' * 3000 + "1" + "}" * 3000, "json_too_deep", [], "levels"),
    "5000-digit integer": ('{"obs_h": ' + "9" * 5000 + "}", "number_too_large", ["obs_h"], "5000-digit"),
    "huge exponent": ('{"obs_h": 1e999999}', "number_too_large", ["obs_h"], "double-precision"),
    "integer beyond 2^53": ('{"obs_h": 90071992547409930}', "number_too_large", ["obs_h"], "2^53"),
    "lone surrogate key": ('{"\\ud800": 20}', "string_unicode", ["\\ud800"], "surrogate"),
    "nested lone surrogate key": ('{"gains": {"\\ud800": 1}}', "string_unicode", ["gains", "\\ud800"], "surrogate"),
    "lone surrogate value": ('{"name": "x\\udfff"}', "string_unicode", ["name"], "surrogate"),
    "duplicate key": ('{"obs_h": 20, "obs_h": 30}', "duplicate_key", ["obs_h"], "twice"),
    "NaN": ('{"obs_h": NaN}', "finite_number", ["obs_h"], "NaN"),
    "-Infinity nested": ('{"gains": {"obs_h": -Infinity}}', "finite_number", ["gains", "obs_h"], "-Infinity"),
    "malformed": ('{"obs_h": 20,', "json_invalid", [], "malformed JSON"),
}


@pytest.fixture(scope="module")
def http():
    """The operator's client (its token) on the app, in-process; the viewers' budget for costly routes
    is raised so that the plan preview answers each hostile body instead of 429 (tests/api/test_api_admission.py
    tests the budget)."""
    roomy = Budget(100.0, 100.0)
    with in_process_dashboard(limits=AdmissionLimits(costly_per_client=roomy, costly_total=roomy)) as client:
        yield client


@pytest.fixture(scope="module")
def viewer(http) -> TestClient:
    """A caller without the token on the same app."""
    return TestClient(http.app)


@pytest.fixture(scope="module")
def body_routes(http) -> list[tuple[str, str]]:
    """Every operation of the OpenAPI document that may take a body (POST/PUT/PATCH/DELETE),
    path parameters filled in; the survey plan preview is the one anonymous one."""
    spec = http.get("/openapi.json").json()
    routes = [(m.upper(), path) for path, item in spec["paths"].items() for m in item
              if m.upper() in ("POST", "PUT", "PATCH", "DELETE")]
    assert len(routes) >= 20 and ("POST", "/api/survey/plan") in routes and ("PUT", "/api/gains") in routes
    return routes


def observable(client) -> dict:
    s = client.get("/api/state").json()
    return {"gains": s["gains"], "wind": {k: s["wind"][k] for k in ("speed_m_s", "gust_m_s", "from_deg", "model")},
            "paused": s["paused"], "source": s["source"], "t": s["t"]}


@pytest.mark.parametrize("kind", list(HOSTILE))
def test_every_body_route_refuses_a_hostile_body_with_422_naming_it(http, body_routes, kind):
    text, expected_type, loc, word = HOSTILE[kind]
    before = observable(http)
    answers = {}
    for method, path in body_routes:
        r = http.request(method, path, content=text.encode(), headers={"content-type": "application/json"})
        answers[f"{method} {path}"] = r.status_code
        assert r.status_code == 422, f"{kind}: {method} {path}: {r.status_code} {r.text[:300]}"
        detail = r.json()["detail"]
        assert isinstance(detail, list) and len(detail) == 1, detail
        item = detail[0]
        assert item["type"] == expected_type and item["loc"] == ["body", *loc], (method, path, item)
        field = ".".join(loc) or "body"
        assert item["msg"].startswith(f"{field}:") and word in item["msg"], (method, path, item)
    after = observable(http)
    assert after["t"] > before["t"] - 1e-9  # not reset: the flight went on
    after["t"] = before["t"]
    assert after == before
    print(f"{kind}: {len(answers)} routes, all 422")


def test_the_anonymous_plan_preview_refuses_them_too(viewer):
    """The one body route open to viewers answers the same (the access control lets it through)."""
    for kind, (text, expected_type, loc, _) in HOSTILE.items():
        r = viewer.post("/api/survey/plan", content=text.encode(), headers={"content-type": "application/json"})
        if r.status_code == 429:  # the viewers' budget for costly routes: wait as told
            import time
            time.sleep(float(r.headers["retry-after"]))
            r = viewer.post("/api/survey/plan", content=text.encode(), headers={"content-type": "application/json"})
        assert r.status_code == 422 and r.json()["detail"][0]["type"] == expected_type, (kind, r.text[:200])


def test_an_oversized_body_is_413_on_every_body_route(http, body_routes):
    big = b'{"obs_h": 20, "pad": "' + b"x" * (MAX_BODY_BYTES + 10) + b'"}'
    for method, path in body_routes:
        r = http.request(method, path, content=big, headers={"content-type": "application/json"})
        assert r.status_code == 413, (method, path, r.status_code, r.text[:200])
        assert str(MAX_BODY_BYTES) in r.json()["detail"]


def test_a_viewer_is_refused_for_the_token_before_the_body_is_read(viewer, body_routes):
    text = HOSTILE["deep arrays"][0]
    for method, path in body_routes:
        if is_operator_route(method, path):
            r = viewer.request(method, path, content=text, headers={"content-type": "application/json"})
            assert r.status_code in (401, 429), (method, path, r.status_code)
