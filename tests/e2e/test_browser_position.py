"""The page's position-compensation switch, wind estimate and 3D wind-estimate arrow, in headless
Debian Chromium against a real ``gustguard serve`` (fixtures from browser_page)."""
from __future__ import annotations

import re

import httpx
import pytest

from tests.support.browser_page import SCENE_READY, browser, dashboard, viser_frame  # noqa: F401
from tests.support.browser_page import wait_until as _wait
from tests.support.dashboard_proc import CHROMIUM, api_state

pytestmark = [pytest.mark.browser, pytest.mark.slow,
              pytest.mark.skipif(not CHROMIUM.exists(), reason="Debian chromium is not installed at /usr/bin/chromium")]


def test_position_switch_is_named_for_a_screen_reader_and_flips_comp_pos_live(dashboard, server):
    page = dashboard
    switch = page.get_by_role("switch", name="Position compensation")
    assert switch.count() == 1 and switch.get_attribute("aria-checked") == "false"
    assert api_state(server)["position_compensation"] is False
    try:
        switch.dispatch_event("click")  # the page's own handler; a real click starves behind software WebGL here
        _wait(lambda: api_state(server)["position_compensation"] is True, 30)
        assert api_state(server)["gains"]["comp_pos"] == 1.0 and api_state(server)["compensation"] is True
        # the stream's render (not the click handler) shows it: only then is a second click an "off"
        page.wait_for_function("() => document.querySelector('#comp-pos-switch').textContent.includes('ON') && "
                               "document.querySelector('#comp-pos-switch').getAttribute('aria-checked') === 'true' && "
                               "!document.querySelector('#comp-pos-switch').disabled", timeout=120_000)
        switch.dispatch_event("click")  # as the Pause test does: software WebGL can starve a second real click
        _wait(lambda: api_state(server)["position_compensation"] is False, 60)
    finally:
        httpx.put(server.base + "/api/gains", json={"comp_pos": 0}, timeout=10, headers=server.auth)
    assert not page.errors, page.errors


def test_wind_estimate_shows_in_km_h_beside_the_true_wind_and_in_the_3d_view(dashboard, server):
    page = dashboard
    _wait(lambda: (api_state(server).get("wind_estimate") or {}).get("valid") is True, 60)
    page.wait_for_function("() => /^\\d+$/.test(document.querySelector('#wind-est-now').textContent)",
                           timeout=120_000)
    # the page shows the estimate in km/h: it agrees with the API's m/s × 3.6 (within the gusty wind's change
    # between two reads), not once but soon, as a page behind a loaded box's stream catches up; shown in m/s
    # (÷ 3.6) it would stay off by ~19 km/h at the ~26 km/h estimated here
    seen = []

    def agrees() -> bool:
        shown_kmh = float(page.locator("#wind-est-now").inner_text())
        est_kmh = api_state(server)["wind_estimate"]["speed_m_s"] * 3.6
        seen.append((shown_kmh, round(est_kmh, 1)))
        return abs(shown_kmh - est_kmh) < 8.0

    try:
        _wait(agrees, 60)
    except AssertionError:
        raise AssertionError(f"page km/h against the API's estimate × 3.6, last reads: {seen[-5:]}") from None
    assert re.fullmatch(r"\d{3}°", page.locator("#wind-est-from").inner_text())
    assert page.locator("#wind-now").inner_text() != "—"  # the simulator's true wind stays beside it
    assert "on board" in page.locator("#wind-est-hint").inner_text()
    frame = viser_frame(page, server)
    frame.wait_for_function(SCENE_READY, timeout=90_000)
    nodes = frame.evaluate("() => Object.keys(window.__viserSceneTree.getState())")
    assert "/wind_estimate" in nodes and "/aircraft/wind" in nodes  # the estimate's text: below the aircraft's tag
