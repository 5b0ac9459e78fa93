"""Flying the simulated MAVLink vehicle from the operator page in headless Debian Chromium — no curl:
arm with the hold-to-confirm button, take off to the altitude typed in, switch mode, land. Also:
what a viewer sees (every control disabled, with the reason), simulator-only controls hidden,
routine vehicle INFO messages not shown as alarms."""
from __future__ import annotations

import time
from pathlib import Path

import pytest

from tests.support.dashboard_proc import REPO, ServerProcess, api_state, launched_chromium, wait_api
from tests.support.mavlink_support import VehicleProcess, free_udp_port

CHROMIUM = Path("/usr/bin/chromium")
pytestmark = [pytest.mark.browser, pytest.mark.slow,
              pytest.mark.skipif(not CHROMIUM.exists(), reason="Debian chromium is not installed at /usr/bin/chromium")]
ARTIFACTS = REPO / "test-artifacts"
TAKEOFF_ALT_M = 4.0


@pytest.fixture(scope="module")
def flight():
    port = free_udp_port()
    vehicle = VehicleProcess(port, "--seed", "6").start()
    server = ServerProcess("--source", "mavlink", "--mavlink", f"udpin:127.0.0.1:{port}").start(timeout_s=120.0)
    try:
        s = wait_api(server, lambda s: (s["link"] or {}).get("state") == "connected"
                     and (s["link"] or {}).get("position_estimate"), 40)
        assert s["link"]["state"] == "connected", s["link"]
        yield server
    finally:
        vehicle.kill()
        server.stop()


@pytest.fixture(scope="module")
def browser():
    with launched_chromium() as b:
        yield b


def open_page(browser, url: str):
    page = browser.new_page(viewport={"width": 1400, "height": 1000})
    page.errors = []
    page.on("pageerror", lambda exc: page.errors.append(str(exc)))
    page.goto(url, timeout=60_000)
    page.wait_for_function("() => window.__gustguard && window.__gustguard.streamFrames > 3", timeout=60_000)
    page.wait_for_selector("#card-vehicle:not([hidden])", timeout=30_000)
    return page


def test_a_viewer_sees_the_controls_disabled_with_the_reason(flight, browser):
    page = open_page(browser, flight.base + "/?view=0")
    try:
        page.wait_for_function("() => document.querySelector('#veh-mode-select').options.length > 3", timeout=30_000)
        for sel in ("#veh-arm", "#veh-takeoff", "#veh-land", "#veh-rtl", "#veh-mode-set"):
            assert page.locator(sel).is_disabled(), sel
        assert "viewer" in page.locator("#veh-why").inner_text()
        assert page.locator("#btn-pause").is_hidden() and page.locator("#btn-reset").is_hidden()
        assert "no wind" in page.locator("#wind-source").inner_text()  # says where its numbers (don't) come from
        assert page.errors == []
    finally:
        page.close()


def test_the_operator_flies_the_vehicle_from_the_page(flight, browser):
    ARTIFACTS.mkdir(exist_ok=True)
    page = open_page(browser, flight.base + f"/?view=0&token={flight.token}")
    try:
        page.wait_for_function("() => !document.querySelector('#veh-arm').disabled", timeout=30_000)
        assert page.locator("#veh-takeoff").is_disabled()  # not armed yet: the reason is on the page
        assert "not armed" in page.locator("#veh-why").inner_text()
        arm = page.locator("#veh-arm")
        # a short press does nothing
        arm.hover()
        page.mouse.down()
        time.sleep(0.3)
        page.mouse.up()
        page.wait_for_function("() => document.querySelector('#veh-msg').textContent.includes('too early')",
                               timeout=10_000)
        time.sleep(1.0)
        assert api_state(flight)["armed"] is False
        # hold to arm
        arm.hover()
        page.mouse.down()
        page.wait_for_function("() => document.querySelector('#veh-msg').textContent.startsWith('arm')",
                               timeout=15_000)
        page.mouse.up()
        page.wait_for_function("() => document.querySelector('#veh-armed').textContent === 'ARMED'", timeout=20_000)
        assert api_state(flight)["armed"] is True
        # take off to the altitude typed in
        page.wait_for_function("() => !document.querySelector('#veh-takeoff').disabled", timeout=10_000)
        page.fill("#veh-alt", str(TAKEOFF_ALT_M))
        page.click("#veh-takeoff")
        s = wait_api(flight, lambda s: s["mode"] == "AUTO.LOITER" and -s["position_m"]["d"] > TAKEOFF_ALT_M - 0.6, 60)
        assert -s["position_m"]["d"] > TAKEOFF_ALT_M - 0.6, s["position_m"]
        page.wait_for_function("() => document.querySelector('#veh-landed').textContent === 'in air'", timeout=15_000)
        # switch mode with the selector
        page.select_option("#veh-mode-select", "POSCTL")
        page.click("#veh-mode-set")
        page.wait_for_function("() => document.querySelector('#veh-mode').textContent === 'POSCTL'", timeout=20_000)
        assert api_state(flight)["mode"] == "POSCTL"
        # routine INFO texts ("mode POSCTL", "takeoff to 4 m") are listed, not raised as the alarm badge
        items = page.locator("#alert-list li")
        texts = items.all_inner_texts()
        assert any("vehicle INFO" in t for t in texts), texts
        info_classes = [items.nth(i).get_attribute("class") for i in range(items.count())
                        if "vehicle INFO" in texts[i]]
        assert info_classes and all(c == "sev-info" for c in info_classes)
        badge = page.locator("#st-alert")
        assert badge.is_hidden() or "INFO" not in badge.inner_text()
        page.screenshot(path=str(ARTIFACTS / "vehicle-card-flying.png"))
        # land
        page.click("#veh-land")
        page.wait_for_function("() => document.querySelector('#veh-mode').textContent === 'AUTO.LAND'",
                               timeout=20_000)
        s = wait_api(flight, lambda s: not s["armed"], 90)  # descent + auto-disarm; slower on a loaded box
        assert not s["armed"] and s["link"]["landed_state"] == "on_ground"
        page.wait_for_function("() => document.querySelector('#veh-armed').textContent === 'disarmed'",
                               timeout=10_000)
        assert page.errors == []
    finally:
        page.close()


def test_an_arducopter_shows_its_own_modes_and_why_it_cannot_arm_yet(browser):
    port = free_udp_port()
    vehicle = VehicleProcess(port, "--autopilot", "ardupilot", "--stock", "--prearm-delay", "600").start()
    server = ServerProcess("--source", "mavlink", "--mavlink", f"udpin:127.0.0.1:{port}").start(timeout_s=120.0)
    try:
        page = open_page(browser, server.base + f"/?view=0&token={server.token}")
        try:
            page.wait_for_function("() => [...document.querySelector('#veh-mode-select').options]"
                                   ".some((o) => o.value === 'GUIDED')", timeout=30_000)
            options = page.locator("#veh-mode-select option").all_inner_texts()
            assert "POSCTL" not in options and "STABILIZE" in options
            page.wait_for_function("() => document.querySelector('#veh-mode').textContent === 'STABILIZE'",
                                   timeout=20_000)
            assert "ArduPilot" in page.locator("#veh-autopilot").inner_text()
            # its EKF has no position yet (a pre-arm delay longer than the test): arming is not offered
            page.wait_for_function("() => document.querySelector('#veh-why').textContent.includes('position')",
                                   timeout=20_000)
            assert page.locator("#veh-arm").is_disabled()
            assert page.errors == []
        finally:
            page.close()
    finally:
        vehicle.kill()
        server.stop()
