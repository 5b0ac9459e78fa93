"""The compensation card names the PID baseline the switch flies when off (``serve --gains FILE``),
in headless Debian Chromium against a real ``gustguard serve``."""
from __future__ import annotations

import json

import httpx
import pytest

from app.tune.gains_file import gains_document
from tests.support.dashboard_proc import CHROMIUM, ServerProcess, launched_chromium

pytestmark = [pytest.mark.browser, pytest.mark.slow,
              pytest.mark.skipif(not CHROMIUM.exists(), reason="Debian chromium is not installed at /usr/bin/chromium")]


def test_the_card_says_off_is_the_tuned_pid(tmp_path):
    f = tmp_path / "tuned.json"
    f.write_text(json.dumps(gains_document(pid={"rate_ki": 120.0, "att_kp": 7.0},
                                           tuned_for={"margin_floor_ms": 25.0})))
    server = ServerProcess("--gains", str(f)).start()
    try:
        with launched_chromium() as browser:
            page = browser.new_page()
            page.goto(server.base + "/?view=0", timeout=60_000)
            page.wait_for_function("() => document.querySelector('#comp-baseline').textContent.startsWith("
                                   "'off = PID (tuned at equal margin) (tuned.json at ≥ 25 ms')", timeout=60_000)
            r = httpx.put(server.base + "/api/compensation", json={"enabled": False}, headers=server.auth, timeout=10)
            assert r.status_code == 200, r.text
            page.wait_for_function("() => document.querySelector('#comp-switch').textContent === "
                                   "'OFF — PID (tuned at equal margin)'", timeout=60_000)
    finally:
        server.stop()
