"""A replayed flight shows the gains, the compensation switch and the alerts as they were, against
a real ``gustguard serve --fault-injection``: a session is flown with a gain change, compensation
off and on again and an injected fault at known moments (the live /api/state is polled all along),
then replayed; /api/state during the replay must show, at each recorded time, what the live
dashboard showed at that time. Then the same session rewritten as an old-format record (no
session_start / gains_in_force events), and the page and the 3D panel during a replay. Last, a
session with a reset in it (the flight time goes back to 0 within the session): the replay goes
through the part before the reset and then the part after it, each as it was live.
"""
from __future__ import annotations

import contextlib
import json
import shutil
import threading
import time
from pathlib import Path

import httpx
import pytest

from app.control.observer_registry import OBSERVER_LABELS
from app.control.params import DEFAULT_OBSERVER, default_gains
from app.recording.reader import read_events
from tests.support.dashboard_proc import CHROMIUM_ARGS, ServerProcess, wait_for
from tests.support.viser_client import RawViserClient

DEFAULT_SWITCH_LABEL = f"Compensation ({OBSERVER_LABELS[DEFAULT_OBSERVER]})"  # the simulator flies the default
DEFAULT_H = default_gains()["obs_h"]  # the gains a fresh server flies before NEW_GAINS

pytestmark = [pytest.mark.slow]

NEW_GAINS = {"obs_h": 22.0, "att_kp": 5.0}
OLD_FORMAT_NAME = "gustguard-20000101-000000"



@contextlib.contextmanager
def polling_live_state(server):
    """The live /api/state's gains, switch and alerts, polled as fast as it answers in a thread
    while the ``with`` body runs; yields the list the samples go into."""
    live: list[dict] = []
    refused: list[tuple[int, str]] = []
    stop = threading.Event()

    def poll() -> None:
        # as the operator: a viewer polling this fast is answered 429 past its budget (app/api/admission.py)
        with httpx.Client(base_url=server.base, timeout=5.0, headers=server.auth) as c:
            while not stop.is_set():
                r = c.get("/api/state")
                if r.status_code != 200:
                    refused.append((r.status_code, r.text))
                    return
                s = r.json()
                live.append({"t": s["t"], "gains": s["gains"], "compensation": s["compensation"],
                             "alerts": s["alerts"]})
    thread = threading.Thread(target=poll, daemon=True)
    thread.start()
    try:
        yield live
    finally:
        stop.set()
        thread.join(10)
    assert not refused, f"the live /api/state refused the poll: {refused}"


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    srv = ServerProcess("--fault-injection", log_dir=tmp_path_factory.mktemp("replay-logs")).start()
    yield srv
    srv.stop()


@pytest.fixture(scope="module")
def operator(server):
    with httpx.Client(base_url=server.base, timeout=15.0, headers=server.auth) as client:
        yield client


def switch(samples: list[dict], pred, after: float = -1.0) -> tuple[float, float]:
    """(t of the last sample before ``pred`` starts to hold, t of the first where it holds), past ``after``."""
    for prev, cur in zip(samples, samples[1:]):
        if cur["t"] > after and pred(cur) and not pred(prev):
            return prev["t"], cur["t"]
    raise AssertionError("the live samples never showed that change")


@pytest.fixture(scope="module")
def flown(server, operator):
    """Fly a session with changes at known moments, polling the live /api/state throughout; close it."""
    wait_for(lambda: operator.get("/api/health").json()["loop_hz"] > 0, 20)
    session = operator.get("/api/recording").json()["session"]
    with polling_live_state(server) as live:
        time.sleep(1.0)
        assert operator.put("/api/gains", json=NEW_GAINS).status_code == 200
        time.sleep(1.0)
        assert operator.put("/api/compensation", json={"enabled": False}).json() == {"enabled": False}
        time.sleep(1.0)
        assert operator.put("/api/compensation", json={"enabled": True}).json() == {"enabled": True}
        time.sleep(0.7)
        assert operator.post("/api/debug/inject", json={"sensor": "roll", "value": "nan",
                                                        "duration_s": 0.05}).status_code == 200
        wait_for(lambda: operator.get("/api/state").json()["alerts"])
        time.sleep(1.0)
    operator.put("/api/recording", json={"enabled": False})  # closes (and flushes) the session
    operator.put("/api/recording", json={"enabled": True})
    live.sort(key=lambda s: s["t"])
    moments = {
        "gains": switch(live, lambda s: s["gains"]["obs_h"] == NEW_GAINS["obs_h"]),
        "comp_off": switch(live, lambda s: not s["compensation"]),
    }
    moments["comp_on"] = switch(live, lambda s: s["compensation"], after=moments["comp_off"][1])
    moments["alert"] = switch(live, lambda s: bool(s["alerts"]))
    assert moments["gains"][1] < moments["comp_off"][0] < moments["comp_on"][0] < moments["alert"][0]
    after_fault = [s for s in live if s["t"] >= moments["alert"][1]]
    assert after_fault and all(not s["compensation"] and s["gains"]["comp_en"] == 0.0 for s in after_fault)
    print(f"live: {len(live)} samples over {live[-1]['t'] - live[0]['t']:.1f} s; moments {moments}")
    return {"name": session, "live": live, "moments": moments}


def replay_samples(server, operator, name: str, speed: float) -> tuple[dict, list[dict]]:
    """Replay ``name`` once through, polling /api/state; back to live. (GET /api/replay, samples)."""
    r = operator.post("/api/replay", json={"name": name, "speed": speed})
    assert r.status_code == 200, r.text
    info = r.json()
    samples: list[dict] = []
    try:
        deadline = time.monotonic() + (info["end_s"] - info["start_s"]) / speed + 20
        while time.monotonic() < deadline:
            s = operator.get("/api/state").json()
            assert s["source"] == "replay"
            samples.append(s)
            if s["t"] >= info["end_s"]:
                break
        assert samples[-1]["t"] >= info["end_s"], "the replay did not reach its end in time"
        # read-only, as before: refused, and the recorded values do not move
        assert operator.put("/api/gains", json={"obs_h": 40.0}).status_code == 409
        assert operator.put("/api/compensation", json={"enabled": True}).status_code == 409
        assert operator.get("/api/state").json()["gains"] == samples[-1]["gains"]
    finally:
        operator.post("/api/replay/stop")
    return info, samples


def test_a_replay_shows_the_gains_compensation_and_alerts_of_each_recorded_moment(server, operator, flown):
    info, replayed = replay_samples(server, operator, flown["name"], speed=2.0)
    assert info["gains_complete"] is True and info["record_note"] is None and info["recorded_source"] == "sim"
    m = flown["moments"]
    print(f"replay: {len(replayed)} samples over {replayed[-1]['t'] - replayed[0]['t']:.1f} s")

    def at(lo: float, hi: float) -> list[dict]:
        found = [s for s in replayed if lo <= s["t"] <= hi]
        assert len(found) >= 3, (lo, hi, len(found))  # the replay was sampled on that side of the change
        return found

    # the gain change: old gains up to the last live sample before it, new ones from the first after
    for s in at(m["gains"][0] - 0.8, m["gains"][0]):
        assert s["gains"]["obs_h"] == DEFAULT_H and s["gains"]["att_kp"] == 6.0, s["t"]
    for s in at(m["gains"][1], m["gains"][1] + 0.8):
        assert s["gains"]["obs_h"] == 22.0 and s["gains"]["att_kp"] == 5.0, s["t"]
    # compensation: on, off, on again, then off by the firmware's fault fallback
    for lo, hi, on in ((m["gains"][1], m["comp_off"][0], True), (m["comp_off"][1], m["comp_on"][0], False),
                       (m["comp_on"][1], m["alert"][0], True), (m["alert"][1], m["alert"][1] + 0.8, False)):
        for s in at(lo, hi):
            assert s["compensation"] is on and s["gains"]["comp_en"] == (1.0 if on else 0.0), (s["t"], on)
    # the alert: not before it was raised, there from then on
    assert all(not s["alerts"] for s in replayed if s["t"] <= m["alert"][0])
    alerted = at(m["alert"][1], replayed[-1]["t"])
    assert all(len(s["alerts"]) == 1 and "non-finite" in s["alerts"][0] for s in alerted)
    # and at every recorded time the live dashboard was seen at, the replay shows what it showed
    live = {s["t"]: s for s in flown["live"]}
    same_t = [s for s in replayed if s["t"] in live]
    assert len(same_t) >= 20, len(same_t)
    for s in same_t:
        was = live[s["t"]]
        assert (s["gains"], s["compensation"], s["alerts"]) == (was["gains"], was["compensation"], was["alerts"]), \
            s["t"]


def old_format_copy(server, name: str) -> str:
    """The session as format 1 wrote it: no session_start or gains_in_force events."""
    src, dst = server.log_dir / name, server.log_dir / OLD_FORMAT_NAME
    if not dst.exists():
        shutil.copytree(src, dst)
        meta = json.loads((dst / "session.json").read_text())
        (dst / "session.json").write_text(json.dumps({**meta, "format_version": 1}))
        events = [e for e in read_events(dst / "events.jsonl") if e["what"] not in ("session_start", "gains_in_force")]
        (dst / "events.jsonl").write_text("".join(json.dumps(e) + "\n" for e in events))
    return OLD_FORMAT_NAME


def test_an_old_format_session_replays_with_unknown_gains_left_out(server, operator, flown):
    info, replayed = replay_samples(server, operator, old_format_copy(server, flown["name"]), speed=4.0)
    assert info["gains_complete"] is False and "format 1" in info["record_note"]
    m = flown["moments"]
    before = [s for s in replayed if s["t"] < m["gains"][0]]
    after = [s for s in replayed if s["t"] >= m["gains"][1]]
    assert len(before) >= 3 and len(after) >= 3
    # before the journalled change nothing says what the gains were: not shown, and no default is
    assert all(set(s["gains"]) == {"comp_en"} for s in before), before[0]["gains"]
    assert all(s["gains"] == {"comp_en": 1.0 if s["compensation"] else 0.0, **NEW_GAINS} for s in after)
    assert any(not s["compensation"] for s in after) and any(s["compensation"] for s in after)
    assert all(not s["alerts"] for s in replayed if s["t"] <= m["alert"][0])  # alerts were always events
    assert all(s["alerts"] for s in replayed if s["t"] >= m["alert"][1])


@pytest.mark.browser
@pytest.mark.slow
@pytest.mark.skipif(not Path("/usr/bin/chromium").exists(), reason="no /usr/bin/chromium")
def test_the_page_and_the_3d_panel_show_the_replayed_values_not_the_live_ones(server, operator, flown):
    sync_api = pytest.importorskip("playwright.sync_api")
    live = operator.get("/api/state").json()  # after the flight: obs_h 22, compensation off, one alert
    assert live["gains"]["obs_h"] == 22.0 and live["compensation"] is False and live["alerts"]
    tab = RawViserClient(f"ws://127.0.0.1:{server.viser_port}")  # connected to the live flight first
    with sync_api.sync_playwright() as p:
        b = p.chromium.launch(executable_path="/usr/bin/chromium", args=CHROMIUM_ARGS)
        page = b.new_page()
        try:
            slider = tab.find("obs_h [1/s]")
            checkbox = tab.find(DEFAULT_SWITCH_LABEL)
            wait_for(lambda: tab.entry(slider)["value"] == 22.0)
            page.goto(f"{server.base}/?view=0&token={server.token}", timeout=60_000)
            page.wait_for_function("() => document.querySelector('#gain-obs_h') && "
                                   "document.querySelector('#gain-obs_h').value === '22'", timeout=60_000)
            assert page.locator("#card-alerts").is_visible()
            # the recorded flight, held at its start: the gains, switch and alerts of then
            assert operator.post("/api/replay", json={"name": flown["name"], "speed": 0.25}).status_code == 200
            assert operator.post("/api/pause", json={"paused": True}).status_code == 200
            assert operator.get("/api/state").json()["t"] < flown["moments"]["gains"][0]
            page.wait_for_function(f"() => document.querySelector('#gain-obs_h').value === '{DEFAULT_H:g}'",
                                   timeout=20_000)
            assert page.locator("#gain-att_kp").input_value() == "6"
            assert page.locator("#comp-switch").get_attribute("aria-checked") == "true"
            page.wait_for_function("() => document.querySelector('#card-alerts').hidden", timeout=20_000)
            assert page.locator("#replay-note").is_hidden()
            wait_for(lambda: tab.entry(slider)["value"] == DEFAULT_H and tab.entry(checkbox)["value"] is True)
            # an old-format record: the gains it does not hold are blank, and the card says why
            assert operator.post("/api/replay", json={"name": old_format_copy(server, flown["name"]),
                                                      "speed": 0.25}).status_code == 200
            assert operator.post("/api/pause", json={"paused": True}).status_code == 200
            page.wait_for_function("() => document.querySelector('#gain-obs_h').value === ''", timeout=20_000)
            assert page.locator("#gain-obs_h").get_attribute("placeholder") == "not recorded"
            page.wait_for_function("() => !document.querySelector('#replay-note').hidden", timeout=20_000)
            assert "format 1" in page.locator("#replay-note").inner_text()
            # back to live: the live values again
            assert operator.post("/api/replay/stop").status_code == 200
            page.wait_for_function("() => document.querySelector('#gain-obs_h').value === '22'", timeout=20_000)
            assert page.locator("#gain-obs_h").get_attribute("placeholder") == ""
            wait_for(lambda: tab.entry(slider)["value"] == 22.0 and tab.entry(checkbox)["value"] is False)
        finally:
            b.close()
            tab.close()
            operator.post("/api/replay/stop")
            operator.post("/api/pause", json={"paused": False})


# -- a session with a reset in it ----------------------------------------------------------------------
# (last in this module: it resets the live flight, which the tests above read the state of)

SAMPLING_S = 0.5  # flight time a sampled part may miss at its edges (a GET delayed on a loaded machine)


def split_at_reset(samples: list[dict]) -> tuple[list[dict], list[dict]]:
    """(before, after) a single drop of the flight time ``t``."""
    drops = [i + 1 for i, (a, b) in enumerate(zip(samples, samples[1:])) if b["t"] < a["t"] - 1e-9]
    assert len(drops) == 1, [(samples[i - 1]["t"], samples[i]["t"]) for i in drops]
    return samples[:drops[0]], samples[drops[0]:]


@pytest.fixture(scope="module")
def flown_with_reset(server, operator):
    """A fresh session: a gain change, a fault (alert, compensation off by the fallback), a reset,
    compensation on again; the live /api/state polled throughout, in order."""
    assert operator.put("/api/gains", json={"obs_h": 30.0, "att_kp": 6.0, "comp_en": 1.0}).status_code == 200
    operator.post("/api/reset")
    operator.put("/api/recording", json={"enabled": False})
    session = operator.put("/api/recording", json={"enabled": True}).json()["session"]
    wait_for(lambda: operator.get("/api/health").json()["loop_hz"] > 0, 20)
    with polling_live_state(server) as live:
        time.sleep(0.8)
        assert operator.put("/api/gains", json=NEW_GAINS).status_code == 200
        time.sleep(0.8)
        assert operator.post("/api/debug/inject", json={"sensor": "roll", "value": "nan",
                                                        "duration_s": 0.05}).status_code == 200
        wait_for(lambda: operator.get("/api/state").json()["alerts"])
        time.sleep(0.8)
        t_before_reset = operator.get("/api/state").json()["t"]
        assert operator.post("/api/reset").status_code == 200
        time.sleep(0.8)
        assert operator.put("/api/compensation", json={"enabled": True}).json() == {"enabled": True}
        time.sleep(0.8)
    operator.put("/api/recording", json={"enabled": False})
    operator.put("/api/recording", json={"enabled": True})
    before, after = split_at_reset(live)
    # the drop is the reset (the poller's last sample before it may be a little older than t_before_reset)
    assert before[-1]["t"] >= t_before_reset - SAMPLING_S and after[0]["t"] < SAMPLING_S
    moments = {"gains": switch(before, lambda s: s["gains"]["obs_h"] == NEW_GAINS["obs_h"]),
               "alert": switch(before, lambda s: bool(s["alerts"])),
               "comp_on": switch(after, lambda s: s["compensation"])}
    # live: the reset cleared the alerts and kept the gains (compensation stayed off, as the fault left it)
    assert all(not s["alerts"] and s["gains"]["obs_h"] == 22.0 for s in after)
    assert not after[0]["compensation"]
    print(f"live: {len(before)} + {len(after)} samples, {before[-1]['t']:.2f} s + {after[-1]['t']:.2f} s; "
          f"moments {moments}")
    return {"name": session, "before": before, "after": after, "moments": moments}


def test_a_session_with_a_reset_replays_both_parts_in_order(server, operator, flown_with_reset):
    r = operator.post("/api/replay", json={"name": flown_with_reset["name"], "speed": 2.0})
    assert r.status_code == 200, r.text
    info = r.json()
    samples: list[dict] = []
    try:
        deadline = time.monotonic() + (info["end_s"] - info["start_s"]) / 2.0 + 20
        while time.monotonic() < deadline:
            s = operator.get("/api/state").json()
            assert s["source"] == "replay"
            samples.append(s)
            if s.get("session_t", s["t"]) >= info["end_s"]:
                break
        end = operator.get("/api/replay").json()
    finally:
        operator.post("/api/replay/stop")
    print(f"replay: {len(samples)} samples; GET /api/replay at the end: {end}")
    live_before, live_after = flown_with_reset["before"], flown_with_reset["after"]
    # the end covers both parts: the flight before the reset and the one after it
    span = info["end_s"] - info["start_s"]
    assert span >= (live_before[-1]["t"] - live_before[0]["t"]) + (live_after[-1]["t"] - live_after[0]["t"]) - 0.1
    assert info["restarts"] == 1 and info["session_time"] == "recorded" and info["record_note"] is None
    assert end["t_s"] == samples[-1]["t"] and end["session_t_s"] == pytest.approx(info["end_s"])
    # /api/state goes through the part before the reset, then the part after it, in order
    before, after = split_at_reset(samples)
    assert len(before) >= 20 and len(after) >= 20, (len(before), len(after))
    assert before[-1]["t"] >= live_before[-1]["t"] - SAMPLING_S and after[-1]["t"] >= live_after[-1]["t"] - 0.1
    assert after[0]["t"] < SAMPLING_S  # the flight time as recorded: from 0 again
    session_t = [s["session_t"] for s in samples]
    assert all(b >= a for a, b in zip(session_t, session_t[1:])) and session_t[-1] == pytest.approx(info["end_s"])
    assert all(s["session_t"] == pytest.approx(s["t"]) for s in before)  # before a reset: the flight time
    m = flown_with_reset["moments"]

    def side(part: list[dict], lo: float, hi: float) -> list[dict]:
        found = [s for s in part if lo <= s["t"] <= hi]
        assert len(found) >= 3, (lo, hi, len(found))
        return found
    # before the reset: the gain change, the alert and the fallback, as live
    for s in side(before, 0.0, m["gains"][0]):
        assert (s["gains"]["obs_h"], s["gains"]["att_kp"], s["compensation"], s["alerts"]) == (30.0, 6.0, True, [])
    for s in side(before, m["gains"][1], m["alert"][0]):
        assert (s["gains"]["obs_h"], s["gains"]["att_kp"], s["compensation"], s["alerts"]) == (22.0, 5.0, True, [])
    for s in side(before, m["alert"][1], before[-1]["t"]):
        assert not s["compensation"] and s["gains"]["comp_en"] == 0.0 and len(s["alerts"]) == 1, s["t"]
        assert "non-finite" in s["alerts"][0]
    # after it: the alerts start afresh, the gains carry on, compensation on again when it was switched
    assert all(not s["alerts"] and s["gains"]["obs_h"] == 22.0 for s in after)
    for s in side(after, 0.0, m["comp_on"][0]):
        assert not s["compensation"] and s["gains"]["comp_en"] == 0.0, s["t"]
    for s in side(after, m["comp_on"][1], after[-1]["t"]):
        assert s["compensation"] and s["gains"]["comp_en"] == 1.0, s["t"]
    # and each part shows what the live dashboard showed at the same flight time of that part
    for replayed, live in ((before, live_before), (after, live_after)):
        seen = {s["t"]: s for s in live}
        same_t = [s for s in replayed if s["t"] in seen]
        assert len(same_t) >= 5, len(same_t)
        for s in same_t:
            was = seen[s["t"]]
            assert (s["gains"], s["compensation"], s["alerts"]) == (was["gains"], was["compensation"],
                                                                     was["alerts"]), s["t"]
