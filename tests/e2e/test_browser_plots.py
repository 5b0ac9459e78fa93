"""The page's plots, the "Is it helping?" card, the Help guide, /docs offline and the favicon, in
headless Debian Chromium against a real ``gustguard serve``, at 1280×800 and 1920×1080.

``GUSTGUARD_UPDATE_SCREENSHOT=1`` copies the plots' screenshot to static/guide/plots.png (the guide's picture).
"""
from __future__ import annotations

import os
import shutil

import httpx
import pytest

from tests.support.dashboard_proc import CHROMIUM, REPO, api_state, launched_chromium

pytestmark = [pytest.mark.browser, pytest.mark.slow,
              pytest.mark.skipif(not CHROMIUM.exists(), reason="Debian chromium is not installed at /usr/bin/chromium")]
ARTIFACTS = REPO / "test-artifacts"
VIEWPORTS = [(1280, 800), (1920, 1080)]
PLOT_IDS = ["att", "pos", "dist-roll", "dist-pitch", "dist-yaw", "wind"]
UNITS = {"att": "deg", "pos": "m", "dist-roll": "rad/s²", "dist-pitch": "rad/s²", "dist-yaw": "rad/s²", "wind": "km/h"}


@pytest.fixture(scope="module")
def browser():
    with launched_chromium() as b:
        yield b


def open_page(browser, server, size, view=False):
    page = browser.new_page(viewport={"width": size[0], "height": size[1]})
    page.set_default_timeout(120_000)
    page.errors = []
    page.on("pageerror", lambda exc: page.errors.append(str(exc)))
    page.goto(server.base + f"/?token={server.token}" + ("" if view else "&view=0"), timeout=60_000)
    page.wait_for_function("() => window.__gustguard && window.__gustguard.streamFrames > 3", timeout=60_000)
    return page


def set_compensation(server, enabled: bool) -> None:
    r = httpx.put(server.base + "/api/compensation", json={"enabled": enabled}, headers=server.auth, timeout=30)
    assert r.status_code == 200 and r.json()["enabled"] is enabled, r.text


def plot_facts(page, plot_id: str) -> dict:
    return page.evaluate("""(id) => {
        const svg = document.querySelector(`#plot-${id} svg`);
        const box = svg.getBoundingClientRect();
        return {
          ylabel: [...svg.querySelectorAll('text.axis-label.y')].map((t) => t.textContent),
          xlabel: [...svg.querySelectorAll('text.axis-label.x')].map((t) => t.textContent),
          yticks: [...svg.querySelectorAll('text.tick.y')].map((t) => t.textContent),
          xticks: [...svg.querySelectorAll('text.tick.x')].map((t) => t.textContent),
          traces: svg.querySelectorAll('path.trace').length,
          on: svg.querySelectorAll('rect.shade-on').length, off: svg.querySelectorAll('rect.shade-off').length,
          legend: [...document.querySelectorAll(`#plot-${id} .legend-item b`)].map((b) => b.textContent),
          title: document.querySelector(`#plot-${id} .plot-title`).textContent,
          box: [box.left, box.top, box.width, box.height],
        };
    }""", plot_id)


@pytest.mark.parametrize("size", VIEWPORTS, ids=lambda s: f"{s[0]}x{s[1]}")
def test_plots_have_units_and_shade_a_switch_and_the_card_compares_both_periods(browser, server, size):
    set_compensation(server, True)
    page = open_page(browser, server, size)
    try:
        page.click("#plots-win-10")  # a 10 s window: the switch below is inside it
        assert page.get_attribute("#plots-win-10", "aria-pressed") == "true"
        page.wait_for_function("() => window.__gustguard_plots.ring.size > 30")
        for pid in PLOT_IDS:
            f = plot_facts(page, pid)
            assert f["ylabel"] == [UNITS[pid]], f
            assert f["xlabel"] == ["flight time, s (simulated)"], f
            assert len(f["yticks"]) >= 2 and len(f["xticks"]) >= 2, f
            for text in f["yticks"] + f["xticks"]:
                float(text)  # tick labels are numbers
            assert f["traces"] >= 1 and f["title"].endswith(f"({UNITS[pid]})"), f
            left, top, width, height = f["box"]
            assert left >= 0 and left + width <= size[0] + 1 and width >= 200, (pid, f["box"])
        # the current values in the legend, in the plot's unit
        pos = plot_facts(page, "pos")["legend"]
        assert all(v.endswith(" m") and float(v[:-2]) >= 0 for v in pos), pos
        # the operator flips the switch on the page, after 5 s with compensation on (the card's verdict needs
        # 5 s of each): the plots shade the off period beside the on one
        page.wait_for_function("() => { const d = window.__gustguard_helping.data; return d && d.on.seconds > 5.5; }",
                               timeout=180_000)
        page.click("#comp-switch")
        page.wait_for_function("() => document.querySelector('#comp-switch').getAttribute('aria-checked') === 'false'")
        assert api_state(server)["compensation"] is False
        page.wait_for_function("() => document.querySelector('#plot-att rect.shade-off') && "
                               "document.querySelector('#plot-att rect.shade-on')")
        f = plot_facts(page, "att")
        assert f["on"] >= 1 and f["off"] >= 1, f
        # the bands meet where the switch was: the off band begins where the on band ends
        bands = page.evaluate("() => [...document.querySelectorAll('#plot-att rect')].map((r) => "
                              "[r.getAttribute('class'), +r.dataset.fromT, +r.dataset.toT])")
        on_end = max(b[2] for b in bands if b[0] == "shade-on")
        off_start = min(b[1] for b in bands if b[0] == "shade-off")
        assert off_start == pytest.approx(on_end, abs=0.2), bands
        # "Is it helping?": once there are 5 s of each, a verdict with both periods' numbers
        page.wait_for_function("() => { const d = window.__gustguard_helping.data; "
                               "return d && d.off.seconds > 5.5 && d.on.seconds > 5; }", timeout=180_000)
        page.wait_for_function("() => !document.getElementById('help-verdict').textContent.startsWith('Not known')")
        verdict = page.locator("#help-verdict").inner_text()
        assert "on and" in verdict and "off" in verdict and "° against" in verdict, verdict
        rows, data = page.evaluate("() => [[...document.querySelectorAll('#help-rows tr')].map((r) => "
                                   "[...r.children].map((c) => c.textContent)), window.__gustguard_helping.data]")
        by = {r[0]: r[1:] for r in rows}
        assert set(by) >= {"time flown", "attitude error RMS", "position error RMS", "true position error RMS"}, by
        for label in ("attitude error RMS", "position error RMS"):
            on, off = by[label]
            assert on != "—" and off != "—", by
        assert by["attitude error RMS"][1] == f"{data['off']['tilt_error_rms_deg']:.2f} °"  # the same poll's numbers
        assert data["switches"] >= 1
        if size == (1920, 1080):  # the guide's picture: on, off, and on again
            t_on = api_state(server)["t"]
            page.click("#comp-switch")
            page.click("#plots-win-60")
            page.wait_for_function("(t) => window.__gustguard.state.t > t + 4 && "
                                   "document.querySelectorAll('#plot-att rect').length >= 3", arg=t_on)
            ARTIFACTS.mkdir(exist_ok=True)
            shot = ARTIFACTS / "plots.png"
            page.locator("#plots").screenshot(path=str(shot))
            assert shot.stat().st_size > 20_000
            if os.environ.get("GUSTGUARD_UPDATE_SCREENSHOT") == "1":
                shutil.copyfile(shot, REPO / "static" / "guide" / "plots.png")
        assert not page.errors, page.errors
    finally:
        set_compensation(server, True)
        page.close()


@pytest.mark.parametrize("size", VIEWPORTS, ids=lambda s: f"{s[0]}x{s[1]}")
def test_plots_share_the_view_with_the_3d_scene_and_can_be_hidden(browser, server, size):
    page = open_page(browser, server, size, view=True)
    try:
        frame = page.locator("#viser").bounding_box()
        plots = page.locator("#plots").bounding_box()
        assert frame["height"] >= 200 and plots["y"] >= frame["y"] + frame["height"] - 1, (frame, plots)
        assert plots["y"] + 60 <= size[1], plots  # the plots' bar and first row start inside the window
        page.click("#plots-toggle")
        assert page.locator("#plots-grid").is_hidden()
        bigger = page.locator("#viser").bounding_box()
        assert bigger["height"] > frame["height"] + 100, (frame, bigger)
        page.click("#plots-toggle")
        assert page.locator("#plots-grid").is_visible()
    finally:
        page.close()


def test_the_ring_buffer_keeps_the_newest_samples_within_its_capacity(browser, server):
    page = open_page(browser, server, VIEWPORTS[0])
    try:
        # feed the page's own sample hook more states than it keeps: it keeps the newest, in order
        got = page.evaluate("""() => {
            const p = window.__gustguard_plots, feed = window.__gustguard.onState[0], n = p.capacity + 500;
            const base = 1e6;
            for (let k = 0; k < n; k++) feed({ t: base + k * 0.01, source: 'sim', compensation: k % 2 === 0,
                attitude_deg: { roll: 1, pitch: 0, yaw: 0 }, attitude_ref_deg: { roll: 0, pitch: 0, yaw: 0 } });
            const at = (k) => (p.ring.head - p.ring.size + k + p.capacity) % p.capacity;
            return { size: p.ring.size, capacity: p.capacity, first: p.ring.t[at(0)] - base,
                     last: p.ring.t[at(p.ring.size - 1)] - base, roll: p.ring.v.att_roll[at(5)] };
        }""")
        assert got["size"] == got["capacity"]
        assert got["first"] == pytest.approx(500 * 0.01, abs=1e-6)
        assert got["last"] == pytest.approx((got["capacity"] + 499) * 0.01, abs=1e-6)
        assert got["roll"] == pytest.approx(1.0)
    finally:
        page.close()


def test_help_button_opens_the_operators_guide(browser, server):
    page = open_page(browser, server, VIEWPORTS[0])
    try:
        with page.expect_popup() as popup:
            page.click("#btn-help")
        guide = popup.value
        guide.wait_for_load_state()
        assert guide.url == server.base + "/guide/"
        assert "operator" in guide.title().lower()
        for anchor in ("link", "warning", "refused", "helping", "plots"):
            assert guide.locator(f"#{anchor}").count() == 1, anchor
        assert guide.evaluate("() => { const i = document.querySelector('img[src=\"plots.png\"]');"
                              " return i && i.complete && i.naturalWidth > 100; }")
        guide.close()
    finally:
        page.close()


def test_docs_render_with_the_network_blocked_and_the_favicon_is_served(browser, server):
    r = httpx.get(server.base + "/favicon.ico", timeout=30)
    assert r.status_code == 200 and r.headers["content-type"] == "image/x-icon"
    assert r.content[:4] == b"\x00\x00\x01\x00"  # an ICO file
    page = browser.new_page(viewport={"width": 1280, "height": 800})
    outside: list[str] = []

    def only_this_server(route):
        if route.request.url.startswith(server.base):
            route.continue_()
        else:
            outside.append(route.request.url)
            route.abort()
    page.route("**/*", only_this_server)
    try:
        page.goto(server.base + "/docs", timeout=60_000)
        page.wait_for_selector(".swagger-ui .opblock", timeout=60_000)
        assert page.locator(".swagger-ui .opblock").count() > 20  # the API's operations, listed
        assert "/api/helping" in page.locator(".swagger-ui").inner_text()
        assert not outside, outside
    finally:
        page.close()
