"""The survey card in headless Debian Chromium: after a finished job it shows both pipelines'
DEM numbers side by side and the check-point error picture, and switches the picture's run."""
from __future__ import annotations

import time

import httpx
import pytest

from tests.support.dashboard_proc import CHROMIUM, ServerProcess, launched_chromium

pytestmark = [pytest.mark.browser, pytest.mark.slow,
              pytest.mark.skipif(not CHROMIUM.exists(), reason="Debian chromium is not installed at /usr/bin/chromium")]

TINY = {"area_north_m": 20, "area_east_m": 10, "altitude_m": 40, "check_points": 30, "seed": 2}


@pytest.fixture(scope="module")
def flown_server():
    srv = ServerProcess().start()
    try:
        r = httpx.post(f"{srv.base}/api/survey", json={**TINY, "compensation": "both"}, headers=srv.auth, timeout=10)
        assert r.status_code == 202, r.text
        deadline = time.monotonic() + 300
        st = {}
        while time.monotonic() < deadline:
            st = httpx.get(f"{srv.base}/api/survey", timeout=10).json()
            if st["state"] in ("done", "failed"):
                break
            time.sleep(1.0)
        assert st["state"] == "done", st
        yield srv, st["result"]
    finally:
        srv.stop()


def test_card_shows_both_pipelines_and_the_checkpoint_picture(flown_server):
    srv, result = flown_server
    with launched_chromium() as browser:
        page = browser.new_page(viewport={"width": 1500, "height": 950})
        page.set_default_timeout(120_000)   # the page shares its main thread with the software-WebGL 3D view
        errors: list[str] = []
        page.on("pageerror", lambda exc: errors.append(str(exc)))
        page.goto(srv.base + "/", timeout=60_000)
        page.wait_for_function("() => !document.getElementById('survey-pipelines').hidden", timeout=120_000)
        rows = page.eval_on_selector_all(
            "#survey-pipeline-rows tr",
            "rows => rows.map(r => [r.dataset.pipeline, ...[...r.children].map(c => c.textContent)])")
        by = {}
        for pipeline, label, off, on, imp in rows:
            by[(pipeline, label.split(" · ")[1])] = (off, on, imp)
        assert {p for p, _ in by} == {"sfm", "direct"}
        pl = result["pipelines"]
        for name in ("sfm", "direct"):
            off, on, imp = by[(name, "vertical RMSE")]
            assert off == f"{pl[name]['off']['dem_vertical_rmse_m']:.3f} m"
            assert on == f"{pl[name]['on']['dem_vertical_rmse_m']:.3f} m"
            assert imp.endswith(" %") and float(imp[:-2]) == pytest.approx(pl[name]["improvement_pct"], abs=0.06)
            off, on, _ = by[(name, "horizontal RMSE")]
            assert off == f"{pl[name]['off']['dem_horizontal_rmse_m']:.3f} m"
            assert by[(name, "relative vertical")][1] == f"{pl[name]['on']['dem_relative_vertical_rmse_m']:.3f} m"
        # the picture: a PNG the browser decoded, of the run the pressed button names
        page.wait_for_function("() => { const i = document.getElementById('survey-checkpoints');"
                               " return i.complete && i.naturalWidth > 200; }")
        assert "run=on" in page.get_attribute("#survey-checkpoints", "src")
        page.click("#btn-survey-cp-off")
        page.wait_for_function("() => { const i = document.getElementById('survey-checkpoints');"
                               " return i.src.includes('run=off') && i.complete && i.naturalWidth > 200; }")
        assert page.get_attribute("#btn-survey-cp-off", "aria-pressed") == "true"
        assert page.get_attribute("#btn-survey-cp-on", "aria-pressed") == "false"
        assert not errors, errors
        page.close()
