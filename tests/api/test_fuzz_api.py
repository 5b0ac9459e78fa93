"""Property-based fuzzing of the HTTP API from its own OpenAPI document (schemathesis), against
a real ``gustguard serve``: schema-conforming and schema-violating requests (with the operator
token, so they get past access control) for every operation.

``test_fuzz_hostile_bodies_on_every_body_route`` adds what no schema generates: deep nesting, huge
integers and exponents, lone surrogates, duplicate keys, non-finite literals.

Properties: no 5xx, ever; and a rejected request (4xx) changes nothing — the gains, the
compensation switch, the wind settings, pause, replay and recording are the same after it as
before. (An accepted request may change them: that is what it is for.)
"""
from __future__ import annotations

import json
import time

import httpx
import pytest
import schemathesis
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis.errors import Unsatisfiable
from schemathesis import GenerationMode

from tests.support.dashboard_proc import ServerProcess

pytestmark = [pytest.mark.slow]

MAX_EXAMPLES = 40  # per operation and generation mode; the whole file takes well under 2 min


@pytest.fixture(scope="module")
def fuzz_server():
    srv = ServerProcess().start()
    yield srv
    srv.stop()


@pytest.fixture(scope="module")
def viewer(fuzz_server):
    """Reads the state before and after each case. With the token: the fuzzer's pace (several reads per
    case, hundreds of cases) is over a viewer's rate budget (app/api/admission.py), never the operator's."""
    with httpx.Client(base_url=fuzz_server.base, timeout=15.0, headers=fuzz_server.auth) as client:
        yield client


def operations() -> list[str]:
    """The operations to fuzz, by label; the list is checked against the live document below."""
    return ["GET /api/health", "GET /api/state", "GET /api/params", "GET /api/gains", "PUT /api/gains",
            "PUT /api/compensation", "GET /api/wind", "PUT /api/wind", "POST /api/reset", "POST /api/pause",
            "GET /api/debug/loop", "GET /api/logs", "GET /api/logs/{name}/{file}", "GET /api/recording",
            "PUT /api/recording", "GET /api/replay", "PUT /api/replay", "POST /api/replay", "POST /api/replay/stop",
            "GET /api/debug/stream", "GET /api/auth",
            "POST /api/survey/plan", "POST /api/survey", "GET /api/survey", "GET /api/survey/detail/{mode}",
            "POST /api/vehicle/arm", "PUT /api/vehicle/mode", "POST /api/vehicle/takeoff", "POST /api/vehicle/land",
            "POST /api/vehicle/rtl", "GET /api/vehicle/modes"]


# An accepted POST /api/survey flies a survey in a worker process (up to minutes for a big area):
# only its refusals are fuzzed here; tests/survey/test_survey_server.py flies one.
POSITIVE_SKIPPED = {"POST /api/survey"}


def cases() -> list:
    return [pytest.param(label, mode, id=f"{label}-{mode}")
            for label in operations() for mode in (GenerationMode.POSITIVE, GenerationMode.NEGATIVE)
            if not (mode is GenerationMode.POSITIVE and label in POSITIVE_SKIPPED)]


@pytest.fixture(scope="module")
def api_schema(fuzz_server):
    # (schemathesis.pytest.from_fixture does not work with pytest 9.2: it reads request.node._nodeid,
    # which is gone; so the operations' strategies are driven with hypothesis directly.)
    loaded = schemathesis.openapi.from_url(fuzz_server.base + "/openapi.json")
    labels = {r.ok().label for r in loaded.get_all_operations()}
    assert set(operations()) <= labels, set(operations()) - labels
    return loaded


def observable(client) -> dict:
    # gains, compensation and alerts from one snapshot: a fault (from an earlier accepted gain set)
    # turns compensation off and raises its alert in the same tick; read from two requests, the
    # fault can fall between them and look like a change made by the refused request
    s = client.get("/api/state").json()
    return {"gains": s["gains"], "compensation": s["compensation"], "paused": s["paused"],
            "source": s["source"], "wind": {k: s["wind"][k] for k in ("speed_m_s", "gust_m_s", "from_deg", "model")},
            "alerts": s["alerts"], "replay": client.get("/api/replay").json(),
            "recording": client.get("/api/recording").json()["session"],
            "survey": client.get("/api/survey").json()["state"]}


def check(case, server, viewer, seen: dict) -> None:
    before = observable(viewer)
    response = case.call(headers=server.auth, timeout=15)
    seen[response.status_code] = seen.get(response.status_code, 0) + 1
    assert response.status_code < 500, f"{case.method} {case.path}: {response.status_code} {response.text[:300]}"
    if 400 <= response.status_code < 500:
        after = observable(viewer)
        if before["replay"].get("active"):  # a replay moves on by itself, through the recorded
            for k in ("t_s", "session_t_s", "paused"):  # gains, compensation and alerts (not the live ones)
                before["replay"][k] = after["replay"].get(k)
            for k in ("gains", "compensation"):
                before[k] = after[k]
        elif after["alerts"] != before["alerts"]:  # a fault (from an earlier accepted gain set) may switch
            before["compensation"] = after["compensation"]  # compensation off by itself: not the request
            before["gains"]["comp_en"] = after["gains"]["comp_en"]
            before["gains"]["comp_pos"] = after["gains"].get("comp_pos")  # and position compensation
        before["alerts"] = after["alerts"]
        assert after == before, (f"{case.method} {case.path} was refused with {response.status_code} "
                                 f"but changed the state: {response.text[:300]}")


@pytest.mark.parametrize(("label", "mode"), cases())
def test_api_fuzz(label, mode, api_schema, fuzz_server, viewer):
    method, path = label.split(" ", 1)
    operation = api_schema[path][method]
    seen: dict[int, int] = {}

    @settings(max_examples=MAX_EXAMPLES, deadline=None, database=None, derandomize=True,
              suppress_health_check=list(HealthCheck), phases=[Phase.explicit, Phase.generate])
    @given(case=operation.as_strategy(generation_mode=mode))
    def run(case):
        check(case, fuzz_server, viewer, seen)

    try:
        run()
    except Unsatisfiable:
        if not (mode is GenerationMode.NEGATIVE and not seen):
            raise
        # nothing to break: the operation must take no body and only unconstrained strings
        spec = httpx.get(fuzz_server.base + "/openapi.json", timeout=10).json()["paths"][path][method.lower()]
        constrained = [p["name"] for p in spec.get("parameters", [])
                       if set(p["schema"]) - {"type", "title"} or p["schema"].get("type") != "string"]
        assert "requestBody" not in spec and not constrained, \
            f"{label}: schemathesis generated no invalid request although the operation takes input"
    finally:
        print(f"{label} [{mode}]: {seen}")


def test_fuzz_during_a_replay(api_schema, fuzz_server, viewer):
    """The same properties while a recorded flight is replayed (real session names, which the
    generator cannot guess), then back to live."""
    session = httpx.put(fuzz_server.base + "/api/recording", json={"enabled": True}, headers=fuzz_server.auth,
                        timeout=10).json()["session"]  # the fuzzing may have left the recorder off
    time.sleep(0.5)  # some rows in it
    start = api_schema["/api/replay"]["POST"].Case(body={"name": session, "speed": 1.5}, media_type="application/json")
    seen: dict[int, int] = {}
    check(start, fuzz_server, viewer, seen)
    assert seen == {200: 1} and viewer.get("/api/state").json()["source"] == "replay"
    try:
        for label in ("PUT /api/gains", "PUT /api/replay", "POST /api/pause", "PUT /api/wind"):
            method, path = label.split(" ", 1)

            @settings(max_examples=15, deadline=None, database=None, derandomize=True,
                      suppress_health_check=list(HealthCheck), phases=[Phase.generate])
            @given(case=api_schema[path][method].as_strategy(generation_mode=GenerationMode.POSITIVE))
            def run(case):
                check(case, fuzz_server, viewer, seen)
            run()
    finally:
        httpx.post(fuzz_server.base + "/api/replay/stop", headers=fuzz_server.auth, timeout=10)
        httpx.post(fuzz_server.base + "/api/pause", json={"paused": False}, headers=fuzz_server.auth, timeout=10)
    print(f"during a replay: {seen}")
    assert seen.get(409, 0) > 0  # gains and wind are read-only in a replay
    assert viewer.get("/api/state").json()["source"] == "sim"


# -- the classes of body a schema never generates ---------------------------------------------------
# Deep nesting, huge integers and exponents, lone surrogates, duplicate keys and non-finite literals
# are not in any OpenAPI schema, so schemathesis never sends them; each once gave HTTP 500 (issue 25).
FIELDS = ["obs_h", "gains", "altitude_m", "name", "speed", "enabled", "speed_m_s", "sensor", "x"]
REFUSED_TYPES = {"json_too_deep", "number_too_large", "number_too_long", "string_unicode", "duplicate_key",
                 "finite_number", "json_invalid"}


def _nested(opener: str, depth: int) -> str:
    closer = {"[": "]", '{"a":': "}"}[opener]
    return opener * depth + "1" + closer * depth


def hostile_values():
    from hypothesis import strategies as st
    return st.one_of(
        st.tuples(st.sampled_from(["[", '{"a":']), st.integers(33, 3000)).map(lambda od: _nested(*od)),
        st.integers(17, 6000).map(lambda n: "9" * n),  # beyond 2^53 .. past Python's int-string limit
        st.tuples(st.sampled_from(["1e", "-2.5E+", "7e"]), st.integers(309, 10 ** 7)).map(lambda pe: f"{pe[0]}{pe[1]}"),
        st.sampled_from(["NaN", "Infinity", "-Infinity"]),
        st.sampled_from(["\\ud800", "\\udfff", "\\udbff", "x\\ud83d"]).map(lambda s: f'"{s}"'),
    )


def hostile_bodies():
    """A JSON object text with ordinary fields and one hostile part: a value above, a key with a
    lone surrogate, or a key given twice; optionally wrapped one level down."""
    from hypothesis import strategies as st
    ordinary = st.dictionaries(st.sampled_from(FIELDS), st.one_of(st.integers(-5, 100), st.booleans(),
                                                                   st.floats(0, 100), st.text(max_size=4)), max_size=3)

    def build(parts) -> str:
        base, name, value, how, wrap = parts
        items = [f"{json.dumps(k)}: {json.dumps(v)}" for k, v in base.items() if k != name]
        if how == "value":
            items.append(f"{json.dumps(name)}: {value}")
        elif how == "key":
            items.append(f'"{name}\\udc80": 1')
        else:  # a duplicate key
            items += [f"{json.dumps(name)}: 1", f"{json.dumps(name)}: 2"]
        text = "{" + ", ".join(items) + "}"
        return f'{{"gains": {text}}}' if wrap else text
    return st.tuples(ordinary, st.sampled_from(FIELDS), hostile_values(), st.sampled_from(["value", "value", "key", "dup"]),
                     st.booleans()).map(build)


def test_fuzz_hostile_bodies_on_every_body_route(api_schema, fuzz_server, viewer):
    """Every body route, with the operator token: a hostile body is a 422 whose item's type names
    the class (or 413 when it is over the size limit), never a 5xx, and changes nothing."""
    from hypothesis import strategies as st

    spec = httpx.get(fuzz_server.base + "/openapi.json", timeout=10).json()
    routes = [(m.upper(), p) for p, item in spec["paths"].items() for m in item if m.upper() in ("POST", "PUT", "DELETE")]
    seen: dict[str, int] = {}

    @settings(max_examples=60, deadline=None, database=None, derandomize=True,
              suppress_health_check=list(HealthCheck), phases=[Phase.generate])
    @given(route=st.sampled_from(routes), body=hostile_bodies())
    def run(route, body):
        method, path = route
        before = observable(viewer)
        r = httpx.request(method, fuzz_server.base + path, content=body.encode(), timeout=30,
                          headers={**fuzz_server.auth, "content-type": "application/json"})
        assert r.status_code < 500, f"{method} {path} {body[:120]!r}: {r.status_code} {r.text[:300]}"
        assert r.status_code in (413, 422), f"{method} {path} {body[:120]!r}: {r.status_code} {r.text[:300]}"
        if r.status_code == 422:
            kind = r.json()["detail"][0]["type"]
            assert kind in REFUSED_TYPES, r.text[:300]
            seen[kind] = seen.get(kind, 0) + 1
        after = observable(viewer)
        before["alerts"] = after["alerts"]
        assert after == before, f"{method} {path} refused but changed the state"
    run()
    print(f"hostile bodies: {seen}")
    assert len(seen) >= 5, seen  # the strategies reach (nearly) every class
