"""One validation for every JSON body, on the dashboard's app in-process (TestClient: the same
middleware and routes as ``gustguard serve --fault-injection``, no socket): NaN / ±Infinity
literals, a bool for a number (or a number for a bool), and an unknown field are refused on every
route with HTTP 422 naming the field — ``{"detail": [{"loc": ["body", field], "msg": "field: …"}]}``
— and nothing changes. (Before: NaN on the wind, compensation, pause, recording and replay
routes was an HTTP 500, and ``{"obs_h": true}`` set obs_h to 1.)"""
from __future__ import annotations

import json
import time

import pytest
from fastapi.testclient import TestClient

from tests.support.dashboard_in_process import in_process_dashboard
from tests.support.dashboard_proc import wait_for

WIND = {"speed_m_s": 3.0, "gust_m_s": 1.0, "from_deg": 90.0, "model": "constant"}
SURVEY = {"area_north_m": 120.0, "area_east_m": 80.0, "altitude_m": 60.0}
SESSION = "{session}"  # filled in with a real recorded session's name

# route -> (a valid body, its number field or None, its bool field or None, its string field or None)
ROUTES = {
    "PUT /api/gains": ({"obs_h": 25.0}, "obs_h", None, None),
    "PUT /api/compensation": ({"enabled": True}, None, "enabled", None),
    "PUT /api/wind": (WIND, "speed_m_s", None, "model"),
    "POST /api/pause": ({"paused": False}, None, "paused", None),
    "PUT /api/recording": ({"enabled": True}, None, "enabled", None),
    "POST /api/replay": ({"name": SESSION, "speed": 1.0}, "speed", None, "name"),
    "PUT /api/replay": ({"speed": 2.0}, "speed", None, None),
    "POST /api/survey/plan": (SURVEY, "altitude_m", None, None),
    "POST /api/survey": (SURVEY, "altitude_m", None, "mount"),
    "POST /api/mission": ({**SURVEY, "end_action": "hold"}, "altitude_m", None, "end_action"),
    "POST /api/debug/inject": ({"sensor": "roll", "value": 1.0, "duration_s": 0.05}, "duration_s", None, "sensor"),
}  # the vehicle routes' bodies: on a MAVLink source (tests/api/test_api_capabilities.py); here they are 409 first


def _cases():
    out = []
    for route, (body, number, flag, text) in ROUTES.items():
        target = number or flag or text
        for literal in ("NaN", "Infinity", "-Infinity"):
            out.append(pytest.param(route, target, literal, id=f"{route}-{target}={literal}"))
        if number:
            out.append(pytest.param(route, number, True, id=f"{route}-{number}=true"))
        if flag:
            out.append(pytest.param(route, flag, 1, id=f"{route}-{flag}=1"))
        if text:
            out.append(pytest.param(route, text, 5, id=f"{route}-{text}=5"))
        out.append(pytest.param(route, "no_such_field", 1.0, id=f"{route}-unknown field"))
    return out


@pytest.fixture(scope="module")
def http(tmp_path_factory):
    """The operator's client (its token) on an app that records from start-up and serves fault injection."""
    with in_process_dashboard(log_dir=tmp_path_factory.mktemp("logs"), fault_injection=True) as client:
        yield client


@pytest.fixture(scope="module")
def session(http):
    name = http.get("/api/recording").json()["session"]
    assert name, "the server records from start-up"
    wait_for(lambda: any(s["name"] == name and s["telemetry_bytes"] > 2000 for s in http.get("/api/logs").json()["sessions"]),
             timeout_s=20)
    return name


def observable(http) -> dict:
    s = http.get("/api/state").json()
    return {"gains": s["gains"], "compensation": s["compensation"], "paused": s["paused"], "source": s["source"],
            "wind": {k: s["wind"][k] for k in ("speed_m_s", "gust_m_s", "from_deg", "model")},
            "replay": http.get("/api/replay").json()["active"], "recording": http.get("/api/recording").json()["session"],
            "survey": http.get("/api/survey").json()["state"]}


def body_text(route: str, field: str, value, session: str) -> str:
    body = {k: (session if v == SESSION else v) for k, v in ROUTES[route][0].items()}
    body[field] = "__BAD__"
    text = json.dumps(body)
    return text.replace('"__BAD__"', value if isinstance(value, str) else json.dumps(value))


@pytest.mark.parametrize(("route", "field", "value"), _cases())
def test_a_bad_body_is_refused_naming_the_field_and_changes_nothing(http, session, route, field, value):
    method, path = route.split(" ", 1)
    before = observable(http)
    r = http.request(method, path, content=body_text(route, field, value, session),
                     headers={"content-type": "application/json"})
    assert r.status_code == 422, f"{route} {field}={value}: {r.status_code} {r.text[:300]}"
    detail = r.json()["detail"]
    assert isinstance(detail, list) and detail, detail
    named = [d for d in detail if d["loc"][-1] == field and d["loc"][0] == "body"]
    assert named, detail
    assert all(d["msg"].startswith(f"{field}:") for d in named), detail
    if isinstance(value, str):  # the literal is named as such
        assert value in named[0]["msg"], named
    assert "Traceback" not in r.text
    time.sleep(0.05)
    assert observable(http) == before


def test_the_valid_bodies_of_the_table_are_accepted(http, session):
    """The bodies the bad cases are made from are good ones (so each refusal is the bad field's)."""
    codes = {}
    for route in ("PUT /api/wind", "POST /api/pause", "PUT /api/compensation", "POST /api/survey/plan"):
        method, path = route.split(" ", 1)
        codes[route] = http.request(method, path, json=ROUTES[route][0]).status_code
    assert set(codes.values()) == {200}, codes
    http.put("/api/wind", json={"speed_m_s": 6.1, "gust_m_s": 5.6, "from_deg": 0.0, "model": "sines"})


@pytest.mark.parametrize(("body", "msg"), [
    ({**WIND, "speed_m_s": 30.0}, "speed_m_s: 30 m/s is above the limit 25 m/s (90 km/h)"),
    ({**WIND, "speed_m_s": -1.0}, "speed_m_s: -1 m/s is below the limit 0 m/s"),
    ({**WIND, "gust_m_s": 21.0}, "gust_m_s: 21 m/s is above the limit 20 m/s (72 km/h)"),
    ({**WIND, "from_deg": 720.0}, "from_deg: 720 deg is above the limit 360 deg"),
    ({k: v for k, v in WIND.items() if k != "gust_m_s"}, "gust_m_s: required"),
])
def test_wind_refusals_give_the_limit_in_m_s_and_km_h(http, body, msg):
    before = observable(http)
    r = http.put("/api/wind", json=body)
    assert r.status_code == 422
    assert msg in [d["msg"] for d in r.json()["detail"]], r.json()
    assert observable(http) == before


def test_a_bool_gain_is_refused_as_a_wrong_type(http):
    before = observable(http)
    r = http.put("/api/gains", json={"obs_h": True, "att_kp": 7.0})
    assert r.status_code == 422
    assert r.json()["detail"] == [{"loc": ["body", "obs_h"], "msg": "obs_h: expected a number, got bool True",
                                   "type": "value_error"}]
    assert observable(http) == before


def test_a_nested_non_finite_value_is_located(http):
    r = http.post("/api/survey/plan", content='{"altitude_m": 60, "x": [1, {"y": -Infinity}]}',
                  headers={"content-type": "application/json"})
    assert r.status_code == 422
    assert r.json()["detail"][0]["loc"] == ["body", "x", 1, "y"]


def test_a_viewer_is_refused_for_the_token_before_the_body_is_looked_at(http):
    viewer = TestClient(http.app)  # the same app, no token
    r = viewer.put("/api/wind", content='{"speed_m_s": NaN}', headers={"content-type": "application/json"})
    assert r.status_code == 401
