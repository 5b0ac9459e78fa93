"""A first start in headless Debian Chromium: with an empty compiled-code cache the server answers
"starting" while the flight code compiles; the page shows the banner with that reason and every
action is disabled with the reason in its tooltip (a click that still reaches one is stopped and
the reason shown); once the loop runs the banner goes and the actions work."""
from __future__ import annotations

import shutil
import tempfile

import httpx
import pytest

from tests.support.dashboard_proc import CHROMIUM, ServerProcess, api_state, launched_chromium

pytestmark = [pytest.mark.browser, pytest.mark.slow,
              pytest.mark.skipif(not CHROMIUM.exists(), reason="Debian chromium is not installed at /usr/bin/chromium")]

ENABLED_ACTIONS = """() => [...document.querySelectorAll('main button, main input, main select, #sim-speed')]
    .filter((c) => !c.closest('[data-view-only]') && !c.disabled && c.offsetParent !== null)
    .map((c) => c.id || c.textContent.trim())"""


@pytest.fixture()
def cold_server():
    cache = tempfile.mkdtemp(prefix="gustguard-numba-")  # nothing compiled yet: a first start
    srv = ServerProcess(env={"NUMBA_CACHE_DIR": cache})
    try:
        srv.start(timeout_s=120, ready=lambda health: True)  # answering at all, not flying yet
        yield srv
    finally:
        srv.stop()
        shutil.rmtree(cache, ignore_errors=True)


@pytest.mark.parametrize("size", [(1280, 800)], ids=["1280x800"])
def test_page_says_starting_disables_actions_with_the_reason_then_enables_them(cold_server, size):
    srv = cold_server
    health = srv.get("/api/health")
    assert health["status"] == "starting" and health["starting_reason"], health
    with launched_chromium() as browser:
        page = browser.new_page(viewport={"width": size[0], "height": size[1]})
        page.set_default_timeout(120_000)
        errors: list[str] = []
        page.on("pageerror", lambda exc: errors.append(str(exc)))
        page.goto(srv.base + f"/?token={srv.token}&view=0", timeout=120_000)
        # (before the app has loaded, the port answers with a small "starting" page that reloads itself)
        page.wait_for_function("() => { const b = document.getElementById('starting-banner'); return b && !b.hidden; }",
                               timeout=300_000)
        health = srv.get("/api/health")
        assert health["status"] == "starting", health  # (the test relies on a slow first compile)
        reason = health["starting_reason"]
        page.wait_for_function("(r) => document.getElementById('starting-reason').textContent === r", arg=reason)
        assert reason in page.locator("#starting-banner").inner_text()
        page.wait_for_function(f"() => ({ENABLED_ACTIONS})().length === 0", timeout=30_000)
        for sel in ("#comp-switch", "#btn-survey-plan", "#btn-mission-fly", "#btn-reset", "#gains-form button[type=submit]"):
            assert page.locator(sel).is_disabled(), sel
            assert reason in (page.get_attribute(sel, "title") or ""), sel
        # a control some other code enabled meanwhile: the click is stopped and the reason shown
        page.evaluate("() => { const b = document.getElementById('comp-switch'); b.disabled = false; b.click(); }")
        assert reason in page.locator("#starting-refused").inner_text()
        assert api_state(srv)["compensation"] is True
        # the loop runs: the banner goes, every action comes back, the switch works
        page.wait_for_function("() => document.getElementById('starting-banner').hidden", timeout=900_000)
        page.wait_for_function("() => !document.getElementById('comp-switch').disabled", timeout=30_000)
        assert page.get_attribute("#comp-switch", "title") in (None, "")
        assert page.locator("#btn-survey-plan").is_enabled()
        page.click("#comp-switch")
        page.wait_for_function("() => document.querySelector('#comp-switch').getAttribute('aria-checked') === 'false'")
        assert api_state(srv)["compensation"] is False
        r = httpx.put(srv.base + "/api/compensation", json={"enabled": True}, headers=srv.auth, timeout=30)
        assert r.status_code == 200
        assert not errors, errors
        page.close()
