"""The operator page and the viser view in headless Debian Chromium (Python playwright with
``executable_path``; no browser download). Software WebGL on a small box is slow: generous timeouts.

Screenshots go to test-artifacts/; one page screenshot is copied to static/guide/dashboard.png for the README.
"""
from __future__ import annotations

import os
import shutil
import time
from pathlib import Path

import httpx
import pytest

from app.control.params import PARAM_SPECS
from tests.support.browser_page import (ARTIFACTS, FRAME_COUNT, SCENE_READY, browser, dashboard,  # noqa: F401
                          open_viser_panel, viser_frame)
from tests.support.browser_page import wait_until as _wait
from tests.support.dashboard_proc import CHROMIUM_ARGS, REPO, api_state

CHROMIUM = Path("/usr/bin/chromium")
pytestmark = [pytest.mark.browser, pytest.mark.slow,
              pytest.mark.skipif(not CHROMIUM.exists(), reason="Debian chromium is not installed at /usr/bin/chromium "
                                                                 "(apt-get install -y chromium)")]
ARGS = CHROMIUM_ARGS

PANEL_UNLOCKED = ("() => { const b = [...document.querySelectorAll('button')]"
                  ".find((x) => x.textContent.trim() === 'Pause'); return b && !b.disabled; }")
PANEL_LOCKED = ("() => { const b = [...document.querySelectorAll('button')]"
                ".find((x) => x.textContent.trim() === 'Pause'); return b && b.disabled; }")


def test_page_shows_live_numbers(dashboard, server):
    page = dashboard
    assert page.locator("#st-source").inner_text() == "SIMULATOR"
    assert page.locator("#st-stream").inner_text() == "live"
    first = {sel: page.locator(sel).inner_text() for sel in ("#st-time", "#att-roll", "#pos-n")}
    page.wait_for_function("([t0, r0]) => document.querySelector('#st-time').textContent !== t0 && "
                           "document.querySelector('#att-roll').textContent !== r0",
                           arg=[first["#st-time"], first["#att-roll"]], timeout=120_000)  # a loaded box
    assert page.locator("#st-loop").inner_text().endswith("Hz")
    wind = page.locator("#wind-set").inner_text()
    assert wind == "22 km/h", wind  # 6.1 m/s, shown in km/h
    assert page.locator("#wind-set-from").inner_text() == "000°"
    float(page.locator("#att-pitch").inner_text())  # a number, degrees
    float(page.locator("#pos-h").inner_text())  # a number, metres
    # gain fields are built from /api/params (all but comp_en and comp_pos, which are the switches)
    assert page.locator("#gain-fields input").count() == len(PARAM_SPECS) - 2
    assert page.locator("#gain-obs_h").get_attribute("max") == "60"
    src = page.locator("#viser").get_attribute("src")
    assert src.startswith("/viser/t/"), src  # same origin: any published port works, no viser port in it
    assert not page.errors, page.errors


def test_viser_view_loads_and_draws(dashboard, server):
    frame = viser_frame(dashboard, server)
    frame.wait_for_function(SCENE_READY, timeout=180_000)  # software WebGL on a loaded box
    nodes = frame.evaluate("() => Object.keys(window.__viserSceneTree.getState())")
    for name in ("/quad", "/quad/body", "/quad/rotor0", "/quad/axes", "/trail", "/ground", "/wind_true",
                 "/disturbance_estimate"):
        assert name in nodes, (name, nodes)
    f0 = frame.evaluate(FRAME_COUNT)
    frame.wait_for_function(f"() => window.__viserTestpoints.rendererInfo.render.frame > {f0 + 2}", timeout=60_000)
    # the quad is posed from the simulation: hovering 10 m up in viser's Z-up world
    z = frame.evaluate("() => window.__viserMutable.nodeRefFromName['/quad'].position.z")
    assert 8.0 < z < 12.0, z
    for close in frame.locator(".mantine-Notification-closeButton").all():  # the "software WebGL" toast
        close.dispatch_event("click")
    time.sleep(2.0)  # let a few more frames land so the screenshot shows the scene
    try:  # the status bar's loop rate dips while this same box software-renders the first frames
        dashboard.wait_for_function("() => parseFloat(document.querySelector('#st-loop').textContent) >= 950",
                                    timeout=20_000)
    except Exception:
        pass  # a screenshot of a busy box is still a screenshot
    shot = ARTIFACTS / "dashboard.png"
    dashboard.screenshot(path=str(shot))
    assert shot.stat().st_size > 20_000  # a rendered page, not a blank one
    if os.environ.get("GUSTGUARD_UPDATE_SCREENSHOT") == "1":  # refresh the README's picture on purpose only
        shutil.copyfile(shot, REPO / "static" / "guide" / "dashboard.png")


def test_page_switch_flips_compensation_in_the_api(dashboard, server):
    page = dashboard
    switch = page.locator("#comp-switch")
    assert api_state(server)["compensation"] is True
    page.wait_for_function("() => document.querySelector('#comp-switch').getAttribute('aria-checked') === 'true'",
                           timeout=30_000)
    try:
        switch.click(timeout=90_000)  # a real click (slow while software WebGL keeps the page busy)
        _wait(lambda: api_state(server)["compensation"] is False, 30)
        page.wait_for_function("() => document.querySelector('#comp-switch').textContent.startsWith('OFF')",
                               timeout=30_000)
        switch.click(timeout=90_000)
        _wait(lambda: api_state(server)["compensation"] is True, 30)
    finally:
        httpx.put(server.base + "/api/compensation", json={"enabled": True}, timeout=10, headers=server.auth)


def test_page_refuses_a_bad_gain_with_the_reason(dashboard, server):
    page = dashboard
    before = api_state(server)["gains"]
    field = page.locator("#gain-obs_c")
    field.fill("2")  # c > 1.5: the observer would diverge
    page.locator("#gains-form button[type=submit]").dispatch_event("click")
    page.wait_for_function("() => document.querySelector('#gains-msg').textContent.includes('refused')",
                           timeout=30_000)
    assert "obs_c" in page.locator("#gains-msg").inner_text()
    assert api_state(server)["gains"] == before
    page.locator("#gains-revert").dispatch_event("click")


def test_viser_panel_and_api_stay_in_sync(server, browser, dashboard):
    """Panel → source → API, and API → source → panel (without the callback echoing back)."""
    dashboard.goto("about:blank")  # one software-WebGL client at a time: the box has 2 cores
    page = browser.new_page(viewport={"width": 1400, "height": 900})
    page.set_default_timeout(120_000)  # the panel is built on a pool thread of a loaded box
    try:
        page.goto(server.viser_url, timeout=60_000)
        page.wait_for_function(SCENE_READY, timeout=90_000)
        open_viser_panel(page)
        # a new tab is a viewer: its controls are disabled until the operator token is entered
        assert page.get_by_role("button", name="Pause").is_disabled(timeout=120_000)
        token_row = page.locator("label", has_text="operator token").locator(
            "xpath=ancestor::div[contains(@class, 'mantine-Flex-root')][1]")
        token_row.locator("input").fill(server.token)  # a pasted token unlocks this tab
        page.get_by_role("button", name="Pause").wait_for(state="visible")
        page.wait_for_function("() => { const b = [...document.querySelectorAll('button')]"
                               ".find((x) => x.textContent.trim() === 'Pause'); return b && !b.disabled; }",
                               timeout=120_000)
        # panel → API: the viser "Pause" button pauses the simulation
        page.get_by_role("button", name="Pause").dispatch_event("click")
        _wait(lambda: api_state(server)["paused"] is True, 30)
        # API → panel: the button turns into "Resume", then back
        page.get_by_role("button", name="Resume").wait_for()
        httpx.post(server.base + "/api/pause", json={"paused": False}, timeout=10, headers=server.auth)
        page.get_by_role("button", name="Pause").wait_for()
        # API → panel: a gain set over HTTP moves its slider; the echo does not change it again
        page.get_by_text("Gains", exact=True).dispatch_event("click")  # the folder starts collapsed
        slider_id = page.locator("label", has_text="obs_h [1/s]").get_attribute("for")
        thumb = page.locator(f"[id='{slider_id}'] [role=slider]")
        assert httpx.put(server.base + "/api/gains", json={"obs_h": 22.5}, timeout=10,
                         headers=server.auth).status_code == 200
        page.wait_for_function("(id) => document.querySelector(`[id='${id}'] [role=slider]`)"
                               ".getAttribute('aria-valuenow') === '22.5'", arg=slider_id)
        # panel → API: keyboard on the slider thumb (one step = 0.5)
        thumb.focus()
        thumb.press("ArrowRight")
        _wait(lambda: api_state(server)["gains"]["obs_h"] == 23.0, 30)
        time.sleep(1.0)
        assert api_state(server)["gains"]["obs_h"] == 23.0  # no echo or fight afterwards
        page.screenshot(path=str(ARTIFACTS / "viser_panel.png"))
    finally:
        httpx.put(server.base + "/api/gains", json={"obs_h": 30.0}, timeout=10, headers=server.auth)
        httpx.post(server.base + "/api/pause", json={"paused": False}, timeout=10, headers=server.auth)
        page.close()


def test_page_says_when_compensation_is_re_engaging_after_an_observer_gain_change(dashboard, server):
    """A change of obs_h fades the compensation in (5/h s); the compensation card says so meanwhile."""
    page = dashboard
    if not page.url.startswith(server.base):  # an earlier test left the tab blank (one WebGL client at a time)
        page.goto(server.base + "/", timeout=60_000)  # the token is still in this tab's sessionStorage
        page.wait_for_function("() => window.__gustguard && window.__gustguard.streamFrames > 3", timeout=60_000)
    hint = "() => !document.querySelector('#comp-settling').hidden"
    no_hint = "() => document.querySelector('#comp-settling').hidden"
    assert page.locator("#comp-settling").is_hidden()
    try:
        seen, deadline, h = False, time.monotonic() + 60, 1.0
        while not seen and time.monotonic() < deadline:  # a busy page may miss one 5 s window: step again
            assert httpx.put(server.base + "/api/gains", json={"obs_h": h}, timeout=10,
                             headers=server.auth).status_code == 200
            h = 1.5 if h == 1.0 else 1.0
            try:
                page.wait_for_function(hint, timeout=4_000)
                seen = True
            except Exception:  # playwright's TimeoutError
                pass
        assert seen, "the page never showed the re-engaging hint"
        assert "re-engaging" in page.locator("#comp-settling").inner_text()
        page.wait_for_function(no_hint, timeout=60_000)  # and takes it away once settled
    finally:
        httpx.put(server.base + "/api/gains", json={"obs_h": 30.0}, timeout=10, headers=server.auth)


def test_embedded_panel_shares_the_page_login(dashboard, server, browser):
    """A logged-in page's 3D panel opens unlocked (no second token); a viewer's stays read-only."""
    if not dashboard.url.startswith(server.base):  # an earlier test left it blank
        dashboard.goto(server.base + "/", timeout=60_000)  # the token is still in this tab's sessionStorage
    frame = viser_frame(dashboard, server)
    open_viser_panel(frame)
    frame.wait_for_function(PANEL_UNLOCKED, timeout=90_000)
    assert frame.get_by_text("logged in on the page").count() >= 1
    assert frame.locator("label", has_text="operator token").count() == 0  # not asked again
    # the operator acts from the embedded panel, with no token typed into it
    frame.get_by_role("button", name="Pause").dispatch_event("click")
    try:
        _wait(lambda: api_state(server)["paused"] is True, 30)
    finally:
        httpx.post(server.base + "/api/pause", json={"paused": False}, timeout=10, headers=server.auth)
    dashboard.goto("about:blank")  # one software-WebGL client at a time
    viewer = browser.new_page(viewport={"width": 1400, "height": 900})
    try:
        viewer.goto(server.base + "/", timeout=60_000)  # no token: a viewer
        vf = viser_frame(viewer, server)
        open_viser_panel(vf)
        vf.wait_for_function(PANEL_LOCKED, timeout=90_000)
        assert vf.locator("label", has_text="operator token").count() == 1
        # the view-session cookie is the tab's alone: a viewer cannot open one without the token
        r = httpx.post(server.base + "/api/view/session", json={"tab": "abcdefgh12345678"}, timeout=10)
        assert r.status_code == 401
    finally:
        viewer.close()
        dashboard.goto(server.base + "/", timeout=60_000)  # the module's page again (token in sessionStorage)
        dashboard.wait_for_function("() => window.__gustguard && window.__gustguard.streamFrames > 3",
                                    timeout=60_000)
