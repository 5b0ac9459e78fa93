"""The wind estimate and the position switch end to end: a real ``gustguard serve --source mavlink``
and a real ``gustguard vehicle`` (subprocesses, UDP on loopback), both hovering in constant wind.

- a gustguard vehicle: its estimate arrives as WIND_COV and is /api/state's ``wind_estimate``
  (origin "onboard"); the position switch set through the server's API is confirmed by the vehicle
  (GG_COMP_POS over PARAM_SET/PARAM_VALUE) and shows as ``position_compensation``; on the page (headless
  Chromium) both switches are named by role and label and the estimate is shown, "on board";
- a stock vehicle (``--stock --autopilot ardupilot``: no GG_ parameters, no WIND_COV): the server's
  ground-side estimate is ``wind_estimate`` (origin "ground"), labelled so on the page.
"""
from __future__ import annotations

import concurrent.futures
import json
import math
import re
import time
from pathlib import Path

import httpx
import pytest

from tests.support.dashboard_proc import ServerProcess, api_state, launched_chromium, wait_api
from tests.support.mavlink_support import VehicleProcess, free_udp_port

pytestmark = [pytest.mark.slow]

CHROMIUM = Path("/usr/bin/chromium")
WIND_M_S, WIND_FROM_DEG = 8.0, 60.0
SPEED_TOL, BEARING_TOL_DEG = 0.15, 15.0


def _bearing_error_deg(a: float, b: float) -> float:
    return (a - b + 180.0) % 360.0 - 180.0


def _fly(*vehicle_args: str, server_args: tuple[str, ...] = ()):
    """A vehicle hovering in the constant wind and a server linked to it."""
    port = free_udp_port()
    vehicle = VehicleProcess(port, "--start", "hover", "--rate", "500", "--takeoff-alt", "5", "--seed", "3",
                             "--turbulence", "constant",
                             "--wind-speed", str(WIND_M_S), "--gust", "0", "--wind-from", str(WIND_FROM_DEG),
                             *vehicle_args).start()
    server = ServerProcess("--source", "mavlink", "--mavlink", f"udpin:127.0.0.1:{port}", *server_args)
    try:
        server.start(timeout_s=120.0)
        s = wait_api(server, lambda s: (s["link"] or {}).get("state") == "connected", 60)
        assert s["link"]["state"] == "connected", (s["link"], vehicle.log())
    except BaseException:
        server.stop()
        vehicle.kill()
        raise
    return vehicle, server


@pytest.fixture(scope="module")
def flights(tmp_path_factory):
    """Both flights, started side by side (each server takes tens of seconds to come up on a loaded box).
    The stock vehicle only hovers, which cannot separate wind from drag, so its operator gives the
    airframe's profile (its drag is the simulator's own: scale 1); without one the ground side shows the
    bearing only (tests/sim/test_ground_wind_calibration.py)."""
    profile = tmp_path_factory.mktemp("airframe") / "airframe.json"
    profile.write_text(json.dumps({"drag_scale": 1.0}))
    with concurrent.futures.ThreadPoolExecutor(2) as pool:
        futures = {"gustguard": pool.submit(_fly),
                   "stock": pool.submit(_fly, "--stock", "--autopilot", "ardupilot", "--prearm-delay", "0",
                                        server_args=("--airframe", str(profile)))}
    done = {}
    try:
        for name, f in futures.items():
            done[name] = f.result()
        yield done
    finally:
        for name, f in futures.items():
            if f.exception() is None:
                vehicle, server = f.result()
                server.stop()
                vehicle.kill()


def _settled_estimate(server, origin: str) -> dict:
    """/api/state once the estimate is valid and the vehicle has flown 15 s (its own clock); the
    estimate's mean over the next 3 s of readings must be right (one reading wanders by several %)."""
    s = wait_api(server, lambda s: (s["wind_estimate"] or {}).get("valid") is True and s["t"] >= 15.0, 120)
    assert (s["wind_estimate"] or {}).get("valid"), s
    t_end, readings = s["t"] + 3.0, []
    while s["t"] < t_end:
        w = s["wind_estimate"]
        assert w is not None and w["valid"] and w["origin"] == origin, w
        readings.append(w)
        time.sleep(0.2)
        s = api_state(server)
    north = sum(-w["speed_m_s"] * math.cos(math.radians(w["from_deg"])) for w in readings) / len(readings)
    east = sum(-w["speed_m_s"] * math.sin(math.radians(w["from_deg"])) for w in readings) / len(readings)
    speed, from_deg = math.hypot(north, east), math.degrees(math.atan2(-east, -north)) % 360.0
    assert abs(speed - WIND_M_S) < SPEED_TOL * WIND_M_S, (speed, readings)
    assert abs(_bearing_error_deg(from_deg, WIND_FROM_DEG)) < BEARING_TOL_DEG, (from_deg, readings)
    return s


@pytest.fixture(scope="module")
def gustguard_flight(flights):
    return flights["gustguard"]


@pytest.fixture(scope="module")
def stock_flight(flights):
    return flights["stock"]


@pytest.fixture(scope="module")
def browser():
    if not CHROMIUM.exists():
        pytest.skip("Debian chromium is not installed at /usr/bin/chromium")
    with launched_chromium() as b:
        yield b


def test_the_onboard_estimate_arrives_as_wind_cov_in_the_state(gustguard_flight):
    vehicle, server = gustguard_flight
    s = _settled_estimate(server, "onboard")
    assert s["link"]["gustguard_onboard"] is True
    assert s["vehicle_wind"] is None  # a gustguard vehicle's WIND_COV is ours, not a second reading


def test_the_position_switch_set_through_the_api_is_confirmed_by_the_vehicle(gustguard_flight):
    vehicle, server = gustguard_flight
    s = wait_api(server, lambda s: "comp_pos" in s["gains"], 30)
    assert s["position_compensation"] is False and s["gains"]["comp_pos"] == 0.0  # read back from the vehicle
    try:
        r = httpx.put(server.base + "/api/gains", json={"comp_pos": 1}, headers=server.auth, timeout=30)
        assert r.status_code == 200, r.text
        assert r.json()["comp_pos"] == 1.0  # what the vehicle confirmed with PARAM_VALUE
        s = wait_api(server, lambda s: s["position_compensation"] is True, 10)
        assert s["position_compensation"] is True and s["gains"]["comp_pos"] == 1.0
        assert "param GG_COMP_POS = 1" in vehicle.log()
        # a viewer may not switch it
        r = httpx.put(server.base + "/api/gains", json={"comp_pos": 0}, timeout=30)
        assert r.status_code in (401, 403)
        assert api_state(server)["position_compensation"] is True
    finally:
        r = httpx.put(server.base + "/api/gains", json={"comp_pos": 0}, headers=server.auth, timeout=30)
    assert r.status_code == 200 and r.json()["comp_pos"] == 0.0
    assert wait_api(server, lambda s: s["position_compensation"] is False, 10)["position_compensation"] is False


def _open_page(browser, server):
    page = browser.new_page(viewport={"width": 1400, "height": 1000})
    page.errors = []
    page.on("pageerror", lambda exc: page.errors.append(str(exc)))
    page.goto(server.base + f"/?view=0&token={server.token}", timeout=60_000)
    page.wait_for_function("() => window.__gustguard && window.__gustguard.streamFrames > 3", timeout=60_000)
    return page


def _estimate_on_page(page) -> None:
    page.wait_for_function("() => /^\\d+$/.test(document.querySelector('#wind-est-now').textContent) && "
                           "/^\\d{3}°$/.test(document.querySelector('#wind-est-from').textContent)", timeout=60_000)
    kmh = float(page.locator("#wind-est-now").inner_text())
    assert abs(kmh - WIND_M_S * 3.6) < SPEED_TOL * WIND_M_S * 3.6 + 1.0, kmh
    assert page.locator("#wind-now").locator("xpath=..").is_hidden()  # no simulator truth on a vehicle: ours alone


@pytest.mark.browser
def test_the_page_names_both_switches_and_shows_the_onboard_estimate(gustguard_flight, browser):
    vehicle, server = gustguard_flight
    _settled_estimate(server, "onboard")
    page = _open_page(browser, server)
    try:
        attitude = page.get_by_role("switch", name="Disturbance compensation")
        position = page.get_by_role("switch", name="Position compensation")
        assert attitude.count() == 1 and position.count() == 1
        position.wait_for(state="visible", timeout=30_000)  # the vehicle has GG_COMP_POS: the switch is shown
        assert attitude.is_visible()
        assert position.get_attribute("aria-checked") == "false"
        _estimate_on_page(page)
        assert "estimated on board" in page.locator("#wind-est-hint").inner_text()
        assert page.errors == []
    finally:
        page.close()


@pytest.mark.browser
def test_a_stock_vehicle_gets_the_ground_side_estimate_labelled_so(stock_flight, browser):
    vehicle, server = stock_flight
    s = _settled_estimate(server, "ground")
    assert s["link"]["gustguard_onboard"] is False and s["vehicle_wind"] is None
    page = _open_page(browser, server)
    try:
        _estimate_on_page(page)
        hint = page.locator("#wind-est-hint").inner_text()
        assert re.search(r"ground-side", hint) and "on board" not in hint, hint
        assert page.get_by_role("switch", name="Position compensation").is_hidden()  # a stock vehicle has no GG_COMP_POS
        assert page.errors == []
    finally:
        page.close()
