"""The 3D view made for following a flight, in headless Debian Chromium at 1280×800 and 1920×1080,
on a real ``gustguard serve --demo-survey`` (a small survey flown over and over).

* follow mode (the default): at sampled moments of the live survey the aircraft projects inside
  the view the browser renders (its three.js camera and the aircraft as drawn in the same instant,
  read from the page: tests/support/view_projection.py), and the aircraft drawn is where the API said the
  vehicle truly was (software WebGL on a loaded 2-core box draws seconds, even tens of seconds,
  late: the camera and the aircraft are late together, which is what the operator sees);
* map mode (chosen as the page does, ``POST /api/view/camera`` with the page tab's id): every end
  of every planned line is inside the view;
* the viser panel starts minimised (the scene has the space) and its controls stay reachable.

Screenshots of both modes go to test-artifacts/; with GUSTGUARD_UPDATE_SCREENSHOT=1 the
1920×1080 ones are copied to static/guide/ for the README.
"""
from __future__ import annotations

import math
import os
import shutil
import threading
import time
from pathlib import Path

import httpx
import pytest

from tests.support.dashboard_proc import CHROMIUM, REPO, ServerProcess, launched_chromium, wait_for
from tests.support.view_projection import inside, ndc, ned_to_enu, read_camera

pytestmark = [pytest.mark.browser, pytest.mark.slow,
              pytest.mark.skipif(not CHROMIUM.exists(), reason="Debian chromium is not installed at /usr/bin/chromium")]
ARTIFACTS = REPO / "test-artifacts"
SCENE_READY = "() => window.__viserSceneTree && '/quad/body' in window.__viserSceneTree.getState()"
SAMPLES = 6
MARGIN = 0.05  # NDC: the aircraft not merely on the edge
TRUE_WITHIN_M = 2.0  # the aircraft drawn is the vehicle: as near as this to where the API had it


@pytest.fixture(scope="module")
def server():
    srv = ServerProcess("--demo-survey").start(timeout_s=300)
    yield srv
    srv.stop()


class PositionLog:
    """The vehicle's true position from GET /api/state, stamped with this machine's clock, ~10 Hz."""

    def __init__(self, base: str) -> None:
        self.base = base
        self.rows: list[tuple[float, tuple[float, float, float]]] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def __enter__(self) -> "PositionLog":
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self._thread.join(5)

    def _run(self) -> None:
        with httpx.Client(base_url=self.base, timeout=10) as c:
            while not self._stop.is_set():
                t0 = time.time()
                s = c.get("/api/state").json()
                t1 = time.time()
                self.rows.append(((t0 + t1) / 2, ned_to_enu(s["true_position_m"].values())))
                self._stop.wait(0.1)


def demo_plan_ends_enu() -> list[tuple[float, float, float]]:
    from app.live.demo_survey import DEMO_SURVEY
    from app.survey.dashboard import config_from_mapping

    plan = config_from_mapping(dict(DEMO_SURVEY)).plan()
    return [ned_to_enu(p) for line in plan.lines for p in line]


def flying(server) -> bool:
    return httpx.get(server.base + "/api/mission", timeout=10).json()["state"] == "flying"


@pytest.mark.parametrize("width,height", [(1280, 800), (1920, 1080)])
def test_follow_keeps_the_aircraft_in_view_and_map_shows_the_whole_plan(server, width, height):
    tab = f"camtest{width}x{height}"
    ARTIFACTS.mkdir(exist_ok=True)
    with launched_chromium() as browser:
        page = browser.new_page(viewport={"width": width, "height": height})
        page.set_default_timeout(180_000)
        page.goto(f"{server.base}/viser/t/{tab}/", timeout=60_000)
        page.wait_for_function(SCENE_READY, timeout=180_000)
        # the panel starts minimised: the scene has the room, and its button opens the controls
        canvas = page.evaluate("() => { const c = window.__viserMutable.canvas; return [c.clientWidth, c.clientHeight]; }")
        assert canvas[0] >= 0.95 * width, canvas
        assert page.get_by_role("button", name="Pause").count() == 0  # minimised: its controls are not drawn
        assert page.get_by_role("button", name="Expand panel").count() == 1  # and one click brings them back
        wait_for(lambda: httpx.get(server.base + "/api/view/camera", params={"tab": tab}).json()["views"], 60)
        views = httpx.get(server.base + "/api/view/camera", params={"tab": tab}).json()["views"]
        assert [v["mode"] for v in views] == ["follow"]  # the default
        wait_for(lambda: flying(server), 240, 0.5)

        with PositionLog(server.base) as log:
            time.sleep(3.0)  # the follow camera takes over from the initial pose
            seen = []
            for _ in range(SAMPLES):
                time.sleep(2.0)
                cam = read_camera(page)
                drawn = cam["quad_enu"]
                seen.append((ndc(cam, drawn), drawn))
                assert inside(cam, drawn, MARGIN), f"the aircraft drawn at {drawn} left the follow view: {seen}"
                lag = [cam["t_ms"] / 1000.0 - t for t, p in log.rows
                       if math.dist(p, drawn) < TRUE_WITHIN_M]  # when the vehicle was where it is drawn
                assert lag and min(lag, key=abs) > -1.0, (drawn, log.rows[-3:])
        shot(page, ARTIFACTS / f"view_follow_{width}.png")

        r = httpx.post(server.base + "/api/view/camera", json={"tab": tab, "mode": "map"}, timeout=10)
        assert r.status_code == 200 and r.json()["views"] == 1, r.text  # a viewer may point its own view
        assert httpx.post(server.base + "/api/view/camera", json={"tab": tab, "mode": "sideways"},
                          timeout=10).status_code == 422
        ends = demo_plan_ends_enu()

        def whole_plan_in_view():
            cam = read_camera(page)
            return all(inside(cam, p, 0.0) for p in ends) and cam

        cam = wait_for(whole_plan_in_view, 60, 0.5)
        xs = [ndc(cam, p)[0] for p in ends]
        ys = [ndc(cam, p)[1] for p in ends]
        assert max(max(map(abs, xs)), max(map(abs, ys))) > 0.2, (xs, ys)  # framed on it, not a speck
        assert [v["mode"] for v in httpx.get(server.base + "/api/view/camera",
                                             params={"tab": tab}).json()["views"]] == ["map"]
        time.sleep(3.0)
        shot(page, ARTIFACTS / f"view_map_{width}.png")
        page.close()
    if os.environ.get("GUSTGUARD_UPDATE_SCREENSHOT") == "1":  # refresh the guide's pictures on purpose only
        for mode in ("follow", "map"):
            made = ARTIFACTS / f"view_{mode}_{width}.png"
            if made.exists():
                shutil.copyfile(made, REPO / "static" / "guide" / f"survey_{mode}.png")


def shot(page, path: Path) -> None:
    """A screenshot for the record; software WebGL on a loaded box may not give one a frame in
    minutes, and the picture is not what is under test, so a timeout only leaves it out."""
    from playwright.sync_api import TimeoutError as PlaywrightTimeout

    path.unlink(missing_ok=True)
    try:
        page.screenshot(path=str(path), timeout=180_000)
    except PlaywrightTimeout:
        print(f"no screenshot {path.name}: the page gave no frame in time")
