"""The sweep card on the operator page (real `gustguard serve --sweep-dir` + headless Debian
Chromium): no sweep yet, then a `gustguard sweep --out` into that folder while the page is open
shows its pictures (decoded images, served as PNG by GET /api/sweep/pictures/…); unknown picture
names are 404, never a file outside the list."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import httpx
import pytest

from tests.support.dashboard_proc import REPO, ServerProcess, launched_chromium

CHROMIUM = Path("/usr/bin/chromium")
pytestmark = [pytest.mark.browser, pytest.mark.slow,
              pytest.mark.skipif(not CHROMIUM.exists(), reason="Debian chromium is not installed at /usr/bin/chromium")]


@pytest.fixture(scope="module")
def sweep_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("sweep-card") / "latest"  # does not exist yet


@pytest.fixture(scope="module")
def server(sweep_dir):
    srv = ServerProcess("--sweep-dir", str(sweep_dir), "--no-record").start(timeout_s=120)
    yield srv
    srv.stop()


def test_the_card_shows_the_latest_sweep(server, sweep_dir):
    with launched_chromium() as browser:
        page = browser.new_page(viewport={"width": 1400, "height": 2400})
        page.set_default_timeout(120_000)
        errors: list[str] = []
        page.on("pageerror", lambda exc: errors.append(str(exc)))
        page.goto(server.base + "/?view=0", timeout=60_000)
        page.wait_for_function("() => document.getElementById('sweep-summary').textContent.includes('No sweep yet')")
        assert page.locator("#sweep-pictures img").count() == 0

        r = subprocess.run([sys.executable, "-m", "app.cli.main", "sweep", "--wind-speed", "2,5", "--gust", "2",
                            "--turbulence", "sines", "--seeds", "1", "--h", "30", "--c", "1", "--duration", "6",
                            "--workers", "2", "--out", str(sweep_dir)], cwd=REPO, capture_output=True, text=True,
                           timeout=900)
        assert r.returncode == 0, r.stderr
        # the page polls: the pictures appear without a reload, decoded (naturalWidth > 0)
        page.wait_for_function("() => [...document.querySelectorAll('#sweep-pictures img')]"
                               ".filter(i => i.complete && i.naturalWidth > 300).length === 2", timeout=180_000)
        names = page.eval_on_selector_all("#sweep-pictures img", "els => els.map(e => e.dataset.name)")
        assert names == ["envelope.png", "stability_map.png"]  # one PID gain set: no robustness picture
        summary = page.inner_text("#sweep-summary")
        assert "4 cases × 1 seeds" in summary and "0 of 4 runs diverged" in summary
        assert errors == []
        page.close()

    pic = httpx.get(server.base + "/api/sweep/pictures/envelope.png", timeout=30)
    assert pic.status_code == 200 and pic.headers["content-type"] == "image/png"
    assert pic.content == (sweep_dir / "envelope.png").read_bytes()
    for name in ("sweep.json", "..%2Fsweep.json", "nope.png"):
        assert httpx.get(server.base + f"/api/sweep/pictures/{name}", timeout=30).status_code == 404
