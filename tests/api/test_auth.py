"""Access control against a real ``gustguard serve``: anyone may watch, only the operator acts.

Every operator route of the OpenAPI document is tried without a token and with a wrong one
(401, and nothing observable changes), then with the token (it works); the viser panel is
driven by a raw websocket client, which can send updates for controls the page shows
disabled — the server must refuse them; ``--no-auth`` off loopback refuses to start; a
generated token is printed in the login URL; the page asks for the token once.
"""
from __future__ import annotations

import re
import subprocess
import time
from pathlib import Path

import httpx
import pytest

from app.control.observer_registry import OBSERVER_LABELS
from app.control.params import DEFAULT_OBSERVER
from app.auth import AccessPolicy, AuthConfigError, is_operator_route
from tests.support.dashboard_proc import CHROMIUM_ARGS, REPO, ServerProcess, free_ports, gustguard_command
from tests.support.viser_client import RawViserClient

DEFAULT_SWITCH_LABEL = f"Compensation ({OBSERVER_LABELS[DEFAULT_OBSERVER]})"  # the simulator flies the default

pytestmark = [pytest.mark.slow]

WIND = {"speed_m_s": 3.0, "gust_m_s": 1.0, "from_deg": 90.0, "model": "constant"}
# One request that succeeds, per operator route. Each is undone by the next or at the end.
VALID = {
    ("PUT", "/api/gains"): {"obs_h": 25.0},
    ("PUT", "/api/compensation"): {"enabled": False},
    ("PUT", "/api/wind"): WIND,
    ("POST", "/api/pause"): {"paused": True},
    ("POST", "/api/reset"): None,
    ("PUT", "/api/recording"): {"enabled": False},
    ("POST", "/api/replay"): "<session>",  # filled in with a real session name
    ("PUT", "/api/replay"): {"speed": 2.0},
    ("POST", "/api/replay/stop"): None,
    ("POST", "/api/debug/inject"): {"sensor": "roll", "value": "nan"},
    ("POST", "/api/view/session"): {"tab": "authtest-tab-0001"},  # the 3D panel shares the page's login
    ("DELETE", "/api/view/session"): {"tab": "authtest-tab-0001"},
    ("POST", "/api/margins"): {"gains": {"obs_h": 20.0}},  # changes nothing, but operator only
    ("POST", "/api/mission/abort"): None,  # no mission flying: answers the (idle) status
    ("PUT", "/api/sim/speedup"): {"speedup": 1.0},  # the pace it has: the other tests' timing stays as it is
}
# Operator routes other features may add; refused without a token like all others, but too
# slow to run here with it (a survey flies for tens of seconds; the live survey's POST is run with
# the token in tests/survey/test_live_mission.py).
# The vehicle actions answer 409 on the simulator; they are run with the token against a MAVLink
# vehicle in tests/api/test_vehicle_routes.py; the airframe profile (for the ground-side wind of a MAVLink
# vehicle) in tests/vehicles/test_vehicle_routes_firmware.py.
NOT_RUN_WITH_TOKEN = {("PUT", "/api/vehicle/airframe"), ("DELETE", "/api/vehicle/airframe"), ("POST", "/api/survey"), ("POST", "/api/mission"), ("POST", "/api/vehicle/arm"), ("PUT", "/api/vehicle/mode"),
                      ("POST", "/api/vehicle/takeoff"), ("POST", "/api/vehicle/land"), ("POST", "/api/vehicle/rtl")}


@pytest.fixture(scope="module")
def server():
    srv = ServerProcess("--fault-injection").start()
    yield srv
    srv.stop()


@pytest.fixture(scope="module")
def viewer(server):
    with httpx.Client(base_url=server.base, timeout=15.0) as client:
        yield client


@pytest.fixture(scope="module")
def operator(server):
    with httpx.Client(base_url=server.base, timeout=15.0, headers=server.auth) as client:
        yield client


def operator_routes(viewer) -> list[tuple[str, str]]:
    spec = viewer.get("/openapi.json").json()
    routes = [(m.upper(), path) for path, item in spec["paths"].items() for m in item
              if is_operator_route(m, path)]
    for method, path in routes:  # the document says so, too
        assert spec["paths"][path][method.lower()]["security"] == [{"operatorToken": []}], (method, path)
    return routes


def observable(client) -> dict:
    """Everything an operator route could change, as a viewer sees it."""
    s = client.get("/api/state").json()
    return {"gains": client.get("/api/gains").json(), "compensation": s["compensation"], "paused": s["paused"],
            "source": s["source"], "wind": {k: s["wind"][k] for k in ("speed_m_s", "gust_m_s", "from_deg", "model")},
            "alerts": s["alerts"], "replay": client.get("/api/replay").json()["active"],
            "recording": client.get("/api/recording").json()["session"], "t": s["t"]}


def assert_unchanged(before: dict, after: dict) -> None:
    assert after["t"] >= before["t"]  # not reset (and still flying)
    assert {k: v for k, v in after.items() if k != "t"} == {k: v for k, v in before.items() if k != "t"}


def body_for(route, session: str):
    body = VALID[route]
    return {"name": session, "speed": 1.0} if body == "<session>" else body


def call(client, route, body, headers=None):
    method, path = route
    return client.request(method, path, json=body, headers=headers) if body is not None \
        else client.request(method, path, headers=headers)


def test_every_operator_route_refuses_without_or_with_a_wrong_token(server, viewer, operator):
    routes = operator_routes(viewer)
    assert set(VALID) <= set(routes), set(VALID) - set(routes)  # the table is not stale
    unknown = set(routes) - set(VALID) - NOT_RUN_WITH_TOKEN
    assert not unknown, f"new operator routes: add a valid example to VALID for {unknown}"
    session = viewer.get("/api/recording").json()["session"]
    assert session  # recording is on by default
    wrong = {"Authorization": "Bearer " + "x" * 32}
    for route in routes:
        body = body_for(route, session) if route in VALID else {}
        for headers in (None, wrong, {"Authorization": server.token}, {"Authorization": f"Basic {server.token}"}):
            before = observable(operator)  # read with the token: a viewer's reads share its rate budget
            r = call(viewer, route, body, headers)
            assert r.status_code == 401, (route, headers, r.status_code, r.text)
            assert r.headers["www-authenticate"] == "Bearer"
            assert_unchanged(before, observable(operator))
        # a malformed body is refused as unauthorised too, before it is even parsed
        r = viewer.request(route[0], route[1], content=b"{not json", headers={"content-type": "application/json"})
        assert r.status_code == 401, route
    # the refusals are in the flight log, with the address they came from
    time.sleep(0.6)
    events = (server.log_dir / session / "events.jsonl").read_text()
    assert '"who": "viewer@127.0.0.1", "what": "refused"' in events


def test_every_operator_route_works_with_the_token(server, viewer, operator):
    session = viewer.get("/api/recording").json()["session"]
    try:
        for route in VALID:
            if route == ("PUT", "/api/recording"):
                continue  # below, after the replay (which replays this very session)
            r = call(operator, route, body_for(route, session))
            assert r.status_code == 200, (route, r.status_code, r.text)
        assert viewer.get("/api/state").json()["paused"] is True
        assert operator.post("/api/pause", json={"paused": False}).status_code == 200  # the NaN waits for a tick
        assert viewer.get("/api/gains").json()["obs_h"] == 25.0
        s = viewer.get("/api/state").json()
        assert s["compensation"] is False and s["wind"]["model"] == "constant"
        deadline = time.monotonic() + 5
        while not any("non-finite" in a for a in s["alerts"]) and time.monotonic() < deadline:
            s = viewer.get("/api/state").json()
        assert any("non-finite" in a for a in s["alerts"])  # the injected NaN
        time.sleep(0.3)  # the fault lasts 0.05 s; compensation switched on during it would fall back again
        r = operator.put("/api/recording", json={"enabled": False})
        assert r.status_code == 200 and r.json()["recording"] is False
        r = operator.put("/api/recording", json={"enabled": True})
        assert r.status_code == 200 and r.json()["session"] not in (None, session)
    finally:
        operator.post("/api/replay/stop")
        operator.post("/api/pause", json={"paused": False})
        operator.put("/api/gains", json={"obs_h": 30.0})
        operator.put("/api/compensation", json={"enabled": True})
        operator.put("/api/wind", json={"speed_m_s": 6.1, "gust_m_s": 5.6, "from_deg": 0.0, "model": "sines"})
    events = (server.log_dir / session / "events.jsonl").read_text()
    for what in ("gains", "compensation", "wind", "pause", "reset", "replay", "fault_injection", "recording"):
        assert f'"who": "operator@127.0.0.1", "what": "{what}"' in events, what


def test_viewers_keep_every_read(server, viewer):
    for path in ("/api/health", "/api/state", "/api/gains", "/api/params", "/api/wind", "/api/logs", "/api/replay",
                 "/api/recording", "/api/debug/loop", "/api/debug/stream", "/api/auth", "/openapi.json", "/",
                 "/app.js"):
        assert viewer.get(path).status_code == 200, path
    assert viewer.get("/api/auth").json() == {"auth": True, "operator": False}
    assert viewer.get("/api/auth", headers=server.auth).json() == {"auth": True, "operator": True}
    from websockets.sync.client import connect
    with connect(server.ws_base + "/api/stream", open_timeout=10) as ws:  # the stream needs no token
        assert '"attitude_deg"' in ws.recv(timeout=5)


# -- the viser panel ------------------------------------------------------------------------------------------

def test_viser_controls_are_read_only_to_a_viewer(server, viewer, operator):
    """A raw viser client sends updates for every control — even the disabled ones, as a
    hostile client would — and nothing changes until it enters the token; unlocking one tab
    leaves another tab locked."""
    url = f"ws://127.0.0.1:{server.viser_port}"
    a, b = RawViserClient(url), RawViserClient(url)
    try:
        slider = a.find("obs_h [1/s]")
        comp = a.find(DEFAULT_SWITCH_LABEL)
        pause, reset = a.find("Pause"), a.find("Reset flight")
        wind = a.find("mean speed [m/s]")
        model = a.find("model")
        for uuid in (slider, comp, pause, reset, wind, model):
            assert a.entry(uuid)["props"]["disabled"] is True, a.entry(uuid)
        time.sleep(1.0)  # well into the flight: a reset would show as t going back
        before = observable(viewer)
        a.set_value(slider, 45.0)
        a.set_value(comp, False)
        a.click(pause)
        a.click(reset)
        a.set_value(wind, 15.0)
        a.set_value(model, "constant")
        for uuid in list(a.gui):  # and every other input it was sent
            if a.entry(uuid)["type"] in ("GuiSliderMessage", "GuiCheckboxMessage", "GuiNumberMessage"):
                a.set_value(uuid, a.entry(uuid)["props"].get("max", 1.0) or 1.0)
        time.sleep(1.5)
        assert_unchanged(before, observable(viewer))
        assert a.entry(slider)["value"] == 30.0  # the tab was put back to the real value
        # a wrong token keeps it locked
        field, unlock = a.find("operator token"), a.find("Unlock controls")
        a.set_value(field, "y" * 32)
        a.click(unlock)
        time.sleep(1.2)
        a.set_value(slider, 44.0)
        time.sleep(1.0)
        assert viewer.get("/api/gains").json()["obs_h"] == 30.0
        # the token unlocks this tab only
        a.set_value(field, server.token)
        deadline = time.monotonic() + 10
        while a.entry(slider)["props"]["disabled"] and time.monotonic() < deadline:
            time.sleep(0.1)
        assert a.entry(slider)["props"]["disabled"] is False
        a.set_value(slider, 35.0)
        deadline = time.monotonic() + 10
        while viewer.get("/api/gains").json()["obs_h"] != 35.0 and time.monotonic() < deadline:
            time.sleep(0.1)
        assert viewer.get("/api/gains").json()["obs_h"] == 35.0
        b_slider = b.find("obs_h [1/s]")
        assert b.entry(b_slider)["props"]["disabled"] is True
        b.set_value(b_slider, 12.0)
        time.sleep(1.0)
        assert viewer.get("/api/gains").json()["obs_h"] == 35.0
    finally:
        a.close()
        b.close()
        operator.put("/api/gains", json={"obs_h": 30.0})
    session = viewer.get("/api/recording").json()["session"]
    time.sleep(0.6)
    events = (server.log_dir / session / "events.jsonl").read_text()
    assert '"who": "operator@viser:127.0.0.1", "what": "gains", "old": {"obs_h": 30.0}, "new": {"obs_h": 35.0}' \
        in events


# -- start-up ---------------------------------------------------------------------------------------------------------

def run_serve(*args: str, timeout_s: float = 60) -> subprocess.CompletedProcess:
    port, viser_port = free_ports(2)
    return subprocess.run([*gustguard_command(), "serve", "--port", str(port), "--viser-port",
                           str(viser_port), *args], cwd=REPO, capture_output=True, text=True, timeout=timeout_s)


@pytest.mark.parametrize("host", ["0.0.0.0", "192.168.1.20", "::"])
def test_no_auth_off_loopback_refuses_to_start(host, tmp_path):
    t0 = time.monotonic()
    r = run_serve("--no-auth", "--host", host, "--log-dir", str(tmp_path))
    assert r.returncode == 2, r
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "--no-auth" in lines[0] and "loopback" in lines[0], r.stderr
    assert time.monotonic() - t0 < 30  # refused before anything starts


def test_a_short_token_is_refused(tmp_path):
    r = run_serve("--token", "short", "--log-dir", str(tmp_path))
    assert r.returncode == 2 and "at least 16" in r.stderr, r


def test_policy_options():
    assert AccessPolicy.from_options("127.0.0.1", None, True).token is None
    assert AccessPolicy.from_options("::1", None, True).token is None
    assert AccessPolicy.from_options("localhost", None, True).token is None
    with pytest.raises(AuthConfigError):
        AccessPolicy.from_options("10.0.0.1", None, True)
    env = AccessPolicy.from_options("0.0.0.0", None, False, environ={"GUSTGUARD_TOKEN": "e" * 20})
    assert env.token == "e" * 20 and not env.generated
    assert AccessPolicy.from_options("0.0.0.0", "t" * 20, False, environ={"GUSTGUARD_TOKEN": "e" * 20}).token == "t" * 20
    gen = AccessPolicy.from_options("0.0.0.0", None, False, environ={})
    assert gen.generated and len(gen.token) >= 32
    assert gen.login_url("0.0.0.0", 8000) == f"http://127.0.0.1:8000/?token={gen.token}"


def test_generated_token_is_printed_in_the_login_url():
    srv = ServerProcess("--access-log", token=None).start()  # the access log is off by default
    try:
        m = re.search(r"http://127\.0\.0\.1:(\d+)/\?token=(\S+)", srv.log())
        assert m and int(m.group(1)) == srv.port, srv.log()
        token = m.group(2)
        assert len(token) >= 32
        r = httpx.put(srv.base + "/api/compensation", json={"enabled": False}, timeout=10)
        assert r.status_code == 401
        r = httpx.put(srv.base + "/api/compensation", json={"enabled": False}, timeout=10,
                      headers={"Authorization": f"Bearer {token}"})
        assert r.status_code == 200 and r.json() == {"enabled": False}
        assert httpx.get(f"{srv.base}/?token={token}", timeout=10).status_code == 200  # the operator logs in
        deadline = time.monotonic() + 5
        while "token=[redacted]" not in srv.log() and time.monotonic() < deadline:
            time.sleep(0.1)
        assert "GET /?token=[redacted]" in srv.log()  # the access log has the visit, not the token
        assert srv.log().count(token) == 1  # only where it was printed for the operator
    finally:
        srv.stop()


# -- the page --------------------------------------------------------------------------------------------------------------

CHROMIUM = Path("/usr/bin/chromium")


def wait_for_page_message(page, expected: str) -> None:
    """Wait (generously: software rendering on a loaded 2-core box is slow) for the page to report
    the answer to its own request; on a timeout, say what the page showed instead."""
    try:
        page.wait_for_function("(want) => document.querySelector('#comp-msg').textContent === want",
                               arg=expected, timeout=60_000)
    except Exception as exc:
        raise AssertionError(f"page said {page.locator('#comp-msg').inner_text()!r}, "
                             f"not {expected!r}") from exc


@pytest.mark.browser
@pytest.mark.slow
@pytest.mark.skipif(not CHROMIUM.exists(), reason="Debian chromium is not installed at /usr/bin/chromium")
def test_page_asks_for_the_token_once_and_keeps_it_for_the_session(server, viewer, operator):
    sync_api = pytest.importorskip("playwright.sync_api")
    with sync_api.sync_playwright() as p:
        b = p.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_ARGS)
        page = b.new_page()
        prompts: list[str] = []

        def on_dialog(dialog):
            prompts.append(dialog.message)
            dialog.accept(server.token)
        page.on("dialog", on_dialog)
        try:
            page.goto(server.base + "/?view=0", timeout=60_000)  # a viewer: no token in the URL
            page.wait_for_function("() => window.__gustguard && window.__gustguard.streamFrames > 3", timeout=60_000)
            assert page.locator("#st-role").inner_text() == "viewer"
            st = viewer.get("/api/state").json()
            assert st["compensation"] is True, st["alerts"]
            page.locator("#comp-switch").click(timeout=30_000)  # refused → asks → retried with the token
            wait_for_page_message(page, "compensation OFF")
            assert viewer.get("/api/state").json()["compensation"] is False
            assert len(prompts) == 1 and "token" in prompts[0].lower()
            page.wait_for_function("() => document.querySelector('#st-role').textContent === 'operator'",
                                   timeout=20_000)
            page.reload()  # same tab, same session: still the operator, no second question
            page.wait_for_function("() => window.__gustguard && window.__gustguard.streamFrames > 3", timeout=60_000)
            page.locator("#comp-switch").click(timeout=30_000)
            wait_for_page_message(page, "compensation ON")
            assert viewer.get("/api/state").json()["compensation"] is True
            assert len(prompts) == 1
        finally:
            b.close()
            operator.put("/api/compensation", json={"enabled": True})
