"""POST /api/margins against a real `gustguard serve --plant-motor-tau-ms 45` (uvicorn + the real-time
simulator), and the gain card's margins line and warning in headless Chromium."""
from __future__ import annotations

from pathlib import Path

import httpx
import pytest

from tests.support.dashboard_proc import CHROMIUM_ARGS, ServerProcess, wait_for

from app.control.params import default_gains

pytestmark = [pytest.mark.slow]

CHROMIUM = Path("/usr/bin/chromium")


@pytest.fixture(scope="module")
def server():
    srv = ServerProcess("--plant-motor-tau-ms", "45").start(timeout_s=240)  # motors slower than the 20 ms assumed
    yield srv
    srv.stop()


def test_margins_of_candidates_on_the_airframe_as_flown_change_nothing(http):
    before = http.get("/api/gains").json()
    # the paper's DHGO (h 30) on these motors
    dhgo = http.post("/api/margins", json={"observer": "dhgo", "gains": {"obs_h": 30}}).json()
    assert dhgo.get("plant") == "simulator airframe" and dhgo["compensation"] is True, dhgo
    assert not dhgo["margins"]["worst_roll_pitch"]["stable"] and "UNSTABLE" in dhgo["warning"]
    assert dhgo["min_delay_margin_ms"] == 10.0
    pid = http.post("/api/margins", json={"gains": {"comp_en": 0}}).json()
    assert pid["margins"]["roll"]["stable"] and pid["warning"] is None
    assert pid["margins"]["roll"]["delay_margin_s"] > 0.02
    learnt = http.post("/api/margins", json={}).json()  # the current gains: the default, the lag-learning DHGO
    assert learnt["observer"] == "dhgo-lag" and learnt["margins"]["worst_roll_pitch"]["stable"]
    assert learnt["warning"] is None and learnt["margins"]["position"]["stable"]
    assert http.get("/api/gains").json() == before  # evaluated, not applied


@pytest.mark.parametrize("body,field", [
    ({"gains": {"rate_ki": 9000}}, "rate_ki"),
    ({"gains": {"nosuch": 1}}, "nosuch"),
    ({"gains": {"rate_kd": "fast"}}, "rate_kd"),
    ({"observer": "kalman"}, "observer"),
    ({"compensation": "yes"}, "compensation"),
    ({"extra": 1}, "extra"),
])
def test_bad_candidates_are_422_naming_the_field(http, body, field):
    r = http.post("/api/margins", json=body)
    assert r.status_code == 422
    assert field in r.text


def test_margins_are_for_the_operator(server):
    assert httpx.post(server.base + "/api/margins", json={}, timeout=30).status_code == 401


@pytest.mark.browser
@pytest.mark.slow
@pytest.mark.skipif(not CHROMIUM.exists(), reason="Debian chromium is not installed at /usr/bin/chromium")
def test_gain_card_shows_margins_and_warns_before_applying_a_risky_change(server, http):
    sync_api = pytest.importorskip("playwright.sync_api")
    http.put("/api/gains", json={"comp_en": 0})  # start from the PID: every margin is comfortable
    with sync_api.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_ARGS)
        try:
            page = browser.new_page()
            page.goto(server.base + f"/?view=0&token={server.token}", timeout=120_000)  # no 3D view: the card only
            page.wait_for_function("() => document.querySelector('#gain-rate_ki') !== null", timeout=120_000)
            # before any edit the card shows the margins of the gains in use
            page.wait_for_function("() => document.querySelector('#gains-margins').textContent.includes('now')",
                                   timeout=120_000)
            page.locator("#gain-rate_kd").fill("25")
            page.wait_for_function("() => document.querySelector('#gains-margins').textContent.includes('if applied')",
                                   timeout=120_000)
            assert "WARNING" not in page.locator("#gains-margins").inner_text()
            # with 45 ms motors a stiff angle loop and the strongest integrator in range leave ~3 ms
            page.locator("#gain-att_kp").fill("12")
            page.locator("#gain-rate_ki").fill("150")
            page.wait_for_function("() => document.querySelector('#gains-margins').textContent.includes('WARNING')",
                                   timeout=120_000)
            submit = page.locator("#gains-form button[type=submit]")
            submit.dispatch_event("click")
            page.wait_for_function("() => document.querySelector('#gains-msg').textContent.includes('again')",
                                   timeout=30_000)
            assert http.get("/api/gains").json()["rate_ki"] == 30.0  # warned, not applied
            submit.dispatch_event("click")  # the operator insists
            wait_for(lambda: http.get("/api/gains").json()["rate_ki"] == 150.0, timeout_s=30)
        finally:
            browser.close()
            defaults = default_gains()
            http.put("/api/gains", json={k: defaults[k] for k in ("att_kp", "rate_ki", "rate_kd", "comp_en")})
