"""The live survey flown from the operator page (issue 12), in headless Debian Chromium: "Fly it
live" in the survey card starts it, the Live survey card's progress advances, the photos'
footprints appear in the 3D view, the layer checkboxes hide them, and "Abort" holds.

The page is opened with ``?view=0`` (software WebGL on this box would make the page crawl for
the minute the survey flies); the 3D view is checked in the scene the viser server sends to
every client (tests/support/viser_client.py: the nodes by name and their visibility), which is what the
embedded view draws.
"""
from __future__ import annotations

from pathlib import Path

import httpx
import pytest

from tests.support.dashboard_proc import launched_chromium, wait_for
from tests.support.viser_client import RawViserClient

CHROMIUM = Path("/usr/bin/chromium")
pytestmark = [pytest.mark.browser, pytest.mark.slow,
              pytest.mark.skipif(not CHROMIUM.exists(), reason="Debian chromium is not installed at /usr/bin/chromium")]


def test_fly_it_live_from_the_page(server):
    with launched_chromium() as browser:
        page = browser.new_page(viewport={"width": 1280, "height": 950})
        page.set_default_timeout(120_000)
        errors: list[str] = []
        page.on("pageerror", lambda exc: errors.append(str(exc)))
        page.goto(server.base + f"/?view=0&token={server.token}", timeout=60_000)
        page.wait_for_function("() => window.__gustguard && window.__gustguard.streamFrames > 3", timeout=60_000)

        # every control of the live survey has an accessible name
        fly = page.get_by_role("button", name="Fly it live")
        abort = page.get_by_role("button", name="Abort the live survey")
        end = page.get_by_role("combobox", name="what the live survey does at the end")
        bar = page.get_by_role("progressbar", name="live survey progress")
        assert fly.count() == abort.count() == end.count() == bar.count() == 1
        # the mission card has rendered the state (every 200 ms): nothing to abort yet
        page.wait_for_function("() => document.getElementById('ms-state').textContent === 'no live survey yet'")
        assert abort.is_disabled()

        page.fill("#sv-alt", "30")
        page.fill("#sv-n", "20")
        page.fill("#sv-e", "10")
        end.select_option("return")
        fly.click()
        page.wait_for_function("() => document.getElementById('ms-msg').textContent"
                               " || document.getElementById('survey-msg').textContent")
        assert page.locator("#ms-msg").inner_text().startswith("flying 2 lines live"), \
            page.locator("#survey-msg").inner_text()
        page.wait_for_function("() => document.getElementById('ms-state').textContent.startsWith('flying')")
        assert page.locator("#ms-photos").inner_text().endswith("of 8")
        assert not abort.is_disabled()

        # progress advances; photos are counted; the per-line table fills in
        p0 = int(bar.get_attribute("aria-valuenow"))
        page.wait_for_function(f"() => Number(document.getElementById('ms-bar').getAttribute('aria-valuenow')) > {p0 + 5}",
                               timeout=180_000)
        page.wait_for_function("() => /^[1-9]\\d* of 8$/.test(document.getElementById('ms-photos').textContent)",
                               timeout=180_000)
        page.wait_for_function("() => !document.getElementById('ms-lines').hidden", timeout=30_000)
        assert page.locator("#ms-line-rows tr").count() >= 1
        assert page.evaluate("() => { const c = document.getElementById('card-mission');"
                             " return c.scrollWidth <= c.clientWidth; }"), "the per-line table overflows its card"

        # the footprints appear in the 3D view, one per photo; the layer checkbox hides them
        client = RawViserClient(f"ws://127.0.0.1:{server.viser_port}")
        try:
            wait_for(lambda: any(n.startswith("/mission/footprints/ph_") for n in list(client.scene)), timeout_s=60)
            taken = httpx.get(server.base + "/api/mission", timeout=10).json()["photos_taken"]
            shown = [n for n in list(client.scene) if n.startswith("/mission/footprints/ph_")]
            assert 1 <= len(shown) <= taken
            assert {"/mission/plan", "/mission/terrain", "/mission/track", "/mission/check_points"} <= set(client.scene)
            box = client.find("Show footprints")
            client.set_value(box, False)
            names = [n for n in list(client.scene) if n.startswith("/mission/footprints/ph_")]
            wait_for(lambda: all(client.scene_visible.get(n) is False for n in names), timeout_s=20)
            client.set_value(box, True)
            wait_for(lambda: all(client.scene_visible.get(n) is True for n in names), timeout_s=20)
        finally:
            client.close()

        # abort from the page: it holds where it is
        abort.click()
        page.wait_for_function("() => document.getElementById('ms-state').textContent.startsWith('aborted')")
        assert httpx.get(server.base + "/api/mission", timeout=10).json()["state"] == "aborted"
        assert abort.is_disabled()
        assert not errors, errors
        page.close()
