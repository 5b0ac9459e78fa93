"""The operator page loaded in headless Debian Chromium, for the browser tests that share it.

``browser`` (one Chromium per test module) and ``dashboard`` (the page of the module's ``server``,
logged in with its token, the embedded viser view loading) are fixtures: a test module imports them
by name. ``viser_frame`` finds the embedded 3D view; ``wait_until`` polls a condition.
"""
from __future__ import annotations

import time

import pytest

from tests.support.dashboard_proc import REPO, launched_chromium

ARTIFACTS = REPO / "test-artifacts"
SCENE_READY = "() => window.__viserSceneTree && '/quad/body' in window.__viserSceneTree.getState()"
FRAME_COUNT = "() => window.__viserTestpoints.rendererInfo.render.frame"
EXPAND_PANEL = "Expand panel"  # viser's button on its minimised panel (the 3D view starts with the panel minimised)


def open_viser_panel(frame) -> None:
    """Open the 3D view's minimised panel as an operator does, with its 'Expand panel' button."""
    button = frame.get_by_role("button", name=EXPAND_PANEL)
    button.wait_for(timeout=120_000)
    button.click()


@pytest.fixture(scope="module")
def browser():
    with launched_chromium() as b:
        yield b


@pytest.fixture(scope="module")
def dashboard(server, browser):
    """The operator page, with the viser view embedded, loaded once for the module."""
    ARTIFACTS.mkdir(exist_ok=True)
    page = browser.new_page(viewport={"width": 1500, "height": 950})
    page.set_default_timeout(120_000)  # the page shares its main thread with the software-WebGL 3D view
    errors: list[str] = []
    page.on("pageerror", lambda exc: errors.append(str(exc)))
    page.goto(server.base + f"/?token={server.token}", timeout=60_000)  # the login URL serve prints
    page.wait_for_function("() => window.__gustguard && window.__gustguard.streamFrames > 3", timeout=60_000)
    assert "token" not in page.url  # taken into sessionStorage and removed from the address bar
    page.errors = errors
    yield page
    page.close()


def viser_frame(page, server):
    """The embedded 3D view: served behind the page's own port (/viser/t/<tab>/, app/view/proxy.py)."""
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        for frame in page.frames:
            if frame.url.startswith(server.base + "/viser/t/"):
                return frame
        page.wait_for_timeout(200)
    raise AssertionError(f"no viser iframe among {[f.url for f in page.frames]}")


def wait_until(predicate, timeout_s: float) -> None:
    """Poll ``predicate`` every 0.1 s until it is true; AssertionError after ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return
        time.sleep(0.1)
    raise AssertionError("condition not met in time")
