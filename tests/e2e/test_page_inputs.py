"""The operator page in headless Debian Chromium: layout, accessible names and its input fields.

* no card overflows horizontally at 1280 and 1920 px (scrollWidth vs clientWidth of each card);
* every control has an accessible name (Chromium's own accessibility tree, and role + name queries);
* a blank number field or "1e" is refused on the page, beside the field, and nothing is sent;
* the server's 422 reason is shown beside the field it names;
* the survey card's 2 s poll does not overwrite a newer plan with the old result.

The page is loaded with ``?view=0`` (no 3D iframe): software WebGL would only slow these down.
The embedded 3D panel's shared login is tested in tests/e2e/test_browser.py.
"""
from __future__ import annotations

import time
from pathlib import Path

import httpx
import pytest

from tests.support.dashboard_proc import REPO, ServerProcess, launched_chromium, state

CHROMIUM = Path("/usr/bin/chromium")
pytestmark = [pytest.mark.browser, pytest.mark.slow,
              pytest.mark.skipif(not CHROMIUM.exists(), reason="Debian chromium is not installed at /usr/bin/chromium "
                                                                 "(apt-get install -y chromium)")]
ARTIFACTS = REPO / "test-artifacts"
READY = "() => window.__gustguard && window.__gustguard.streamFrames > 3 && document.querySelector('#gain-obs_h')"
INTERACTIVE_ROLES = {"button", "switch", "checkbox", "textbox", "spinbutton", "combobox", "listbox", "link", "slider",
                     "radio", "menuitem", "tab", "searchbox", "Iframe", "iframe"}


@pytest.fixture(scope="module")
def server():
    srv = ServerProcess().start()  # recording: the last test replays the session
    yield srv
    srv.stop()


@pytest.fixture(scope="module")
def browser():
    with launched_chromium() as b:
        yield b


def open_page(browser, server, width: int, height: int = 900):
    page = browser.new_page(viewport={"width": width, "height": height})
    page.errors = []
    page.on("pageerror", lambda exc: page.errors.append(str(exc)))
    page.requests = []
    page.on("request", lambda req: page.requests.append((req.method, req.url.split(str(server.port), 1)[-1])))
    page.goto(server.base + f"/?view=0&token={server.token}", timeout=60_000)
    page.wait_for_function(READY, timeout=60_000)
    return page


@pytest.fixture(scope="module")
def page(server, browser):
    ARTIFACTS.mkdir(exist_ok=True)
    pg = open_page(browser, server, 1280)
    yield pg
    pg.close()


def wait_text(page, selector: str, needle: str, timeout_ms: int = 30_000) -> str:
    page.wait_for_function("([sel, needle]) => (document.querySelector(sel).textContent || '').includes(needle)",
                           arg=[selector, needle], timeout=timeout_ms)
    return page.locator(selector).inner_text()


# the replay card (hidden while live; the page re-hides it 10 times a second) drawn as during a replay
SHOW_REPLAY_CARD = "#card-replay[hidden] { display: block !important; }"
OVERFLOW = """() => {
  const out = [];
  const doc = document.documentElement;
  if (doc.scrollWidth > doc.clientWidth) out.push(`page: ${doc.scrollWidth} > ${doc.clientWidth}`);
  const side = document.querySelector('#side');
  if (side.scrollWidth > side.clientWidth) out.push(`#side: ${side.scrollWidth} > ${side.clientWidth}`);
  for (const card of document.querySelectorAll('#side .card')) {
    if (card.hidden || card.offsetParent === null) continue;
    if (card.scrollWidth > card.clientWidth) {
      out.push(`${card.id || card.querySelector('h2').textContent}: ${card.scrollWidth} > ${card.clientWidth}`);
    }
    const box = card.getBoundingClientRect();  // a child drawn outside its card (the old "Back to live")
    for (const el of card.querySelectorAll('button, input, select, label, table, p, span')) {
      const r = el.getBoundingClientRect();
      if (r.width && (r.right > box.right + 0.5 || r.left < box.left - 0.5)) {
        out.push(`${card.id || card.querySelector('h2').textContent}: <${el.tagName.toLowerCase()}`
                 + `${el.id ? ' #' + el.id : ''}> "${(el.textContent || '').trim().slice(0, 30)}" sticks out`);
      }
    }
  }
  return out;
}"""


@pytest.mark.parametrize("width", [1280, 1920])
def test_no_card_overflows_its_column(server, browser, width):
    page = open_page(browser, server, width)
    try:
        page.add_style_tag(content=SHOW_REPLAY_CARD)
        # long messages, as a refused action writes them
        page.evaluate("() => { for (const id of ['gains-msg', 'survey-msg', 'wind-msg']) document.getElementById(id)"
                      ".textContent = 'refused, nothing changed — 422: obs_c: 2 outside [0.05, 1.5] and more words'; }")
        problems = page.evaluate(OVERFLOW)
        page.screenshot(path=str(ARTIFACTS / f"page_{width}.png"), full_page=True)
        assert problems == [], problems
        assert not page.errors, page.errors
    finally:
        page.close()


def test_every_control_has_an_accessible_name(page):
    show = page.add_style_tag(content=SHOW_REPLAY_CARD)
    cdp = page.context.new_cdp_session(page)
    try:
        cdp.send("DOM.getDocument", {"depth": -1})
        nodes = cdp.send("Accessibility.getFullAXTree")["nodes"]
        unnamed, seen = [], 0
        for node in nodes:
            role = (node.get("role") or {}).get("value", "")
            if node.get("ignored") or role not in INTERACTIVE_ROLES:
                continue
            seen += 1
            name = str((node.get("name") or {}).get("value", "")).strip()
            if not name:
                dom = cdp.send("DOM.describeNode", {"backendNodeId": node["backendDOMNodeId"]})["node"]
                unnamed.append((role, dom.get("localName"), dom.get("attributes")))
    finally:
        cdp.detach()
    assert seen > 25, seen  # the tree was really read: the page has this many controls
    assert unnamed == [], unnamed
    # the controls an operator reaches for, by role and name
    assert page.get_by_role("switch", name="Disturbance compensation").count() == 1
    assert page.get_by_role("spinbutton", name="Observer gain h (1/s)").count() == 1
    assert page.get_by_role("spinbutton", name="area east (m)").count() == 1
    assert page.get_by_role("spinbutton", name="side overlap (%)").count() == 1
    assert page.get_by_role("spinbutton", name="mean (km/h)").count() == 1
    assert page.get_by_role("button", name="Back to live").count() == 1
    assert page.locator("#card-replay").get_by_role("combobox", name="speed").count() == 1  # the replay speed
    assert page.get_by_role("combobox", name="simulator speed").count() == 1  # the simulator's pace (status bar)
    show.evaluate("(el) => el.remove()")


def test_gain_labels_are_readable_with_units(page):
    label = page.locator("label[for='gain-obs_h']").inner_text()
    assert "Observer gain h" in label and "1/s" in label and "obs_h" in label, label
    assert page.locator("#gain-obs_h-range").inner_text() == "1–60 1/s"
    assert "Roll/pitch rate Ki" in page.locator("label[for='gain-rate_ki']").inner_text()


def _apply_gains(page):
    page.locator("#gains-form button[type=submit]").dispatch_event("click")


def test_a_blank_gain_is_not_sent_as_zero(page, server):
    before = state(server)["gains"]["rate_ki"]
    assert before > 0
    page.requests.clear()
    page.locator("#gain-rate_ki").fill("")  # the integrator would be switched off by a 0
    _apply_gains(page)
    msg = wait_text(page, "#gain-rate_ki-err", "blank")
    assert "required" in msg
    assert page.locator("#gain-rate_ki").get_attribute("aria-invalid") == "true"
    assert "not sent" in page.locator("#gains-msg").inner_text()
    page.wait_for_timeout(1000)  # a request the page might still send lands within this (and events are pumped)
    assert not [r for r in page.requests if r[1].startswith("/api/gains")], page.requests
    assert state(server)["gains"]["rate_ki"] == before
    page.locator("#gains-revert").dispatch_event("click")
    assert page.locator("#gain-rate_ki-err").inner_text() == ""


def test_1e_is_refused_as_not_a_number(page, server):
    before = state(server)["gains"]["obs_h"]
    page.requests.clear()
    page.locator("#gain-obs_h").press_sequentially("1e")  # what a user types; the field reads it as ""
    _apply_gains(page)
    assert wait_text(page, "#gain-obs_h-err", "not a number") == "not a number"
    page.wait_for_timeout(1000)
    assert not [r for r in page.requests if r[1].startswith("/api/gains")], page.requests
    assert state(server)["gains"]["obs_h"] == before
    page.locator("#gains-revert").dispatch_event("click")


def test_the_servers_422_is_shown_beside_the_gain_it_names(page, server):
    before = state(server)["gains"]
    page.locator("#gain-obs_c").fill("2")  # c > 1.5: refused by the server (the observer would diverge)
    _apply_gains(page)
    msg = wait_text(page, "#gain-obs_c-err", "obs_c")
    assert "1.5" in msg, msg
    assert page.locator("#gain-obs_h-err").inner_text() == ""  # only beside the field it names
    assert "refused" in page.locator("#gains-msg").inner_text()
    assert state(server)["gains"] == before
    page.locator("#gains-revert").dispatch_event("click")


def test_a_blank_wind_field_is_not_sent_and_a_422_lands_beside_its_field(page, server):
    before = state(server)["wind"]
    page.wait_for_function("() => !document.querySelector('#wind-form').hidden", timeout=30_000)
    page.requests.clear()
    page.locator("#wf-gust").fill("")
    page.locator("#wind-form button[type=submit]").dispatch_event("click")
    wait_text(page, "#wf-gust-err", "required")
    page.wait_for_timeout(1000)
    assert not [r for r in page.requests if r[1].startswith("/api/wind")], page.requests
    assert state(server)["wind"]["gust_m_s"] == before["gust_m_s"]
    # in range on the page's side (a number) but above the API's limit: the server's reason, beside it
    page.locator("#wf-gust").fill("3")
    page.locator("#wf-speed").fill("500")
    page.locator("#wind-form button[type=submit]").dispatch_event("click")
    msg = wait_text(page, "#wf-speed-err", "25")
    assert page.locator("#wf-gust-err").inner_text() == ""
    assert state(server)["wind"]["speed_m_s"] == before["speed_m_s"], msg


def test_a_blank_survey_field_is_refused_beside_it(page, server):
    page.requests.clear()
    page.locator("#sv-e").fill("")
    page.locator("#btn-survey-plan").dispatch_event("click")
    wait_text(page, "#sv-e-err", "required")
    page.wait_for_timeout(1000)
    assert not [r for r in page.requests if r[1].startswith("/api/survey/plan")], page.requests
    page.locator("#sv-e").fill("300")
    # a value the server refuses: its reason beside the field its message names
    page.locator("#sv-alt").fill("-5")
    page.locator("#btn-survey-plan").dispatch_event("click")
    wait_text(page, "#sv-alt-err", "altitude")
    page.locator("#sv-alt").fill("80")


def test_the_survey_poll_does_not_overwrite_a_newer_plan(page, server):
    # a finished survey's result, as GET /api/survey reports it, answered by the page's own poll
    plan = {"gsd_cm": 2.0, "photos": 111, "lines": 7, "trigger_distance_m": 12.0, "line_spacing_m": 30.0,
            "flight_time_s": 600.0}
    done = {"state": "done", "elapsed_s": 42.0, "config": {"altitude_m": 80}, "error": None,
            "result": {"plan": plan, "runs": [], "improvement_pct": 12.5}}
    import json

    page.route("**/api/survey", lambda route: route.fulfill(status=200, content_type="application/json",
                                                            body=json.dumps(done))
               if route.request.method == "GET" else route.continue_())
    try:
        wait_text(page, "#survey-plan", "111 photos")  # the poll showed the old result
        page.locator("#sv-alt").fill("120")
        page.locator("#btn-survey-plan").dispatch_event("click")  # a newer plan (the real server's)
        wait_text(page, "#survey-msg", "planned")
        newer = page.locator("#survey-plan").inner_text()
        assert "111 photos" not in newer, newer
        polls = len([r for r in page.requests if r == ("GET", "/api/survey")])
        deadline = time.monotonic() + 30
        while len([r for r in page.requests if r == ("GET", "/api/survey")]) < polls + 2:  # two more polls
            assert time.monotonic() < deadline, "the survey card stopped polling"
            page.wait_for_timeout(200)
        assert page.locator("#survey-plan").inner_text() == newer
        assert "planned" in page.locator("#survey-msg").inner_text()
    finally:
        page.unroute("**/api/survey")
        page.locator("#sv-alt").fill("80")
    assert not page.errors, page.errors


def test_a_replay_shows_the_recorded_loop_rate(page, server):
    """Last (it switches the page to a replay and back): the status bar names the loop rate as the
    record's, and the replay card (with "Back to live") fits its column."""
    auth = server.auth
    assert page.locator("#st-loop-label").inner_text() == "loop"
    assert httpx.put(server.base + "/api/recording", json={"enabled": False}, headers=auth, timeout=10).status_code == 200
    name = httpx.get(server.base + "/api/logs", timeout=10).json()["sessions"][-1]["name"]
    r = httpx.post(server.base + "/api/replay", json={"name": name, "speed": 1}, headers=auth, timeout=60)
    assert r.status_code == 200, r.text
    try:
        wait_text(page, "#st-loop-label", "recorded loop")
        assert page.locator("#st-loop").inner_text().endswith("Hz")
        page.wait_for_function("() => !document.querySelector('#card-replay').hidden", timeout=30_000)
        assert page.evaluate(OVERFLOW) == []
        page.locator("#card-replay").screenshot(path=str(ARTIFACTS / "replay_card.png"))
    finally:
        httpx.post(server.base + "/api/replay/stop", headers=auth, timeout=30)
    page.wait_for_function("() => document.querySelector('#st-loop-label').textContent === 'loop'", timeout=30_000)  # live
