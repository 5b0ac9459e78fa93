"""The live survey on the simulator (issue 12), against a real ``gustguard serve``.

A small survey (30 m up, 20 m × 10 m: 2 lines, 8 photos, ~60 s of mission time — the loop runs
in real time) is flown from the API: the vehicle follows the planned lines within
``CROSS_TRACK_LIMIT_M`` (TRUE position, sampled from /api/state, over the photographed part of
the lines), takes the planned number of photos ± 1 and is at the end of the last line when
the mission says it is done, after the mission time it announced at the start ± 10 %
(simulated time: the loop slips time rather than racing when the box is loaded).
Compensation is switched off and on again mid-line: the mission goes on, photos record the
switch, and the attitude and position have no bump. Abort holds the position; a second POST
while flying is a 409; bad bodies are 422s naming the field.
"""
from __future__ import annotations

import math
import time

import pytest

from tests.support.dashboard_proc import wait_for

pytestmark = [pytest.mark.slow]

SMALL = {"altitude_m": 30.0, "area_north_m": 20.0, "area_east_m": 10.0}
CROSS_TRACK_LIMIT_M = 2.0  # the simulator's navigation error is ~1 m (GNSS/EKF); the tracking adds little
BUMP_TILT_DEG = 4.0        # largest change of roll/pitch between two 0.1-s samples around a switch
BUMP_POSITION_M = 1.5      # largest tracking error (setpoint vs navigation) around a switch


def _tilt_deg(s: dict) -> tuple[float, float]:
    a = s["attitude_deg"]
    return a["roll"], a["pitch"]


def _distance_to_lines(n: float, e: float, lines) -> float | None:
    """Horizontal distance to the nearest planned line, if (n, e) is alongside one (else None)."""
    best = None
    for (a, b) in lines:
        dn, de = b[0] - a[0], b[1] - a[1]
        L = math.hypot(dn, de)
        un, ue = dn / L, de / L
        along = (n - a[0]) * un + (e - a[1]) * ue
        if 0.0 <= along <= L:
            d = abs(-(n - a[0]) * ue + (e - a[1]) * un)
            best = d if best is None else min(best, d)
    return best


def test_bad_bodies_are_refused_naming_the_field(http):
    for body, field in (({**SMALL, "altitude_m": 900.0}, "altitude_m"), ({**SMALL, "end_action": "land"}, "end_action"),
                        ({**SMALL, "nope": 1}, "nope"), ({**SMALL, "speed_m_s": "fast"}, "speed_m_s"),
                        ({**SMALL, "front_overlap": 1.5}, "front_overlap")):
        r = http.post("/api/mission", json=body)
        assert r.status_code == 422, (body, r.status_code, r.text)
        named = [d for d in r.json()["detail"] if d["loc"] == ["body", field]]
        assert named and named[0]["msg"].startswith(f"{field}:"), r.json()
    assert http.get("/api/mission").json()["state"] == "idle"


def test_a_small_survey_flies_its_lines_photographs_them_and_finishes_on_time(http):
    plan = http.post("/api/survey/plan", json=SMALL).json()
    lines = [(a, b) for a, b in plan["lines"]]
    planned = plan["plan"]["photos"]
    r = http.post("/api/mission", json={**SMALL, "end_action": "hold"})
    assert r.status_code == 202, r.text
    started = r.json()
    assert started["state"] == "flying" and started["photos_planned"] == planned and started["lines"] == len(lines)
    planned_s = started["eta_s"]
    t_start = http.get("/api/state").json()["t"]

    # a second survey while this one flies: refused, and this one goes on
    r2 = http.post("/api/mission", json=SMALL)
    assert r2.status_code == 409, r2.text

    cross, progress, samples = [], [], []
    switched = {}
    deadline = time.monotonic() + 6 * planned_s + 60
    while time.monotonic() < deadline:
        s = http.get("/api/state").json()
        m = s["mission"]
        samples.append(s)
        progress.append(m["progress"])
        p = s["true_position_m"]
        if m["line"] >= 1 and abs(-p["d"] - SMALL["altitude_m"]) < 3.0:
            d = _distance_to_lines(p["n"], p["e"], lines)
            if d is not None:
                cross.append(d)
        # mid-line: compensation off on the first line, on again on the second
        if m["line"] == 1 and m["photos_taken"] >= 2 and "off" not in switched:
            assert http.put("/api/compensation", json={"enabled": False}).json()["enabled"] is False
            switched["off"] = len(samples)
        if m["line"] == 2 and m["photos_taken"] >= planned // 2 + 2 and "on" not in switched:
            assert http.put("/api/compensation", json={"enabled": True}).json()["enabled"] is True
            switched["on"] = len(samples)
        if m["state"] != "flying":
            break
        time.sleep(0.1)
    assert m["state"] == "done", m
    t_done = s["t"]

    # on time (simulated time), at the end of the last line, with the planned photos
    assert abs((t_done - t_start) - planned_s) <= 0.1 * planned_s, (t_done - t_start, planned_s)
    end = lines[-1][1]
    p = s["true_position_m"]
    assert math.hypot(p["n"] - end[0], p["e"] - end[1]) < 40.0  # in the run-out beyond the last trigger
    assert abs(m["photos_taken"] - planned) <= 1, m
    photos = http.get("/api/mission/photos?since=0").json()["photos"]
    assert [ph["index"] for ph in photos] == list(range(len(photos))) and len(photos) == m["photos_taken"]
    assert http.get(f"/api/mission/photos?since={len(photos) - 2}").json()["next"] == len(photos)

    # followed the lines; progress only went forward
    assert len(cross) >= 20, len(cross)  # ~10 Hz polling on a quiet box, fewer on a loaded one
    assert max(cross) < CROSS_TRACK_LIMIT_M, max(cross)
    assert all(b >= a for a, b in zip(progress, progress[1:])) and progress[-1] == 1.0

    print(f"live survey: {m['photos_taken']}/{planned} photos, mission time {t_done - t_start:.1f} s "
          f"(announced {planned_s:.1f} s), cross-track max {max(cross):.2f} m over {len(cross)} samples")

    # the switch: photos record it, and there was no bump
    assert "off" in switched and "on" in switched, switched
    flags = [ph["compensation"] for ph in photos]
    assert True in flags and False in flags, flags
    for name, i in (("off", switched["off"]), ("on", switched["on"])):
        window = samples[max(0, i - 5):i + 15]
        att = [_tilt_deg(x) for x in window]
        jumps = [max(abs(b[0] - a[0]), abs(b[1] - a[1])) for a, b in zip(att, att[1:])]
        err = max(x["position_error_m"]["horizontal"] for x in window)
        print(f"compensation {name} mid-line: largest roll/pitch step {max(jumps):.2f}° per sample, "
              f"largest tracking error {err:.2f} m")
        assert max(jumps) < BUMP_TILT_DEG, jumps
        assert err < BUMP_POSITION_M
        assert all(x["mission"]["state"] == "flying" for x in window[:-1])

    # per-line summary and the report
    detail = wait_for(lambda: (lambda d: d if d["report"] else None)(http.get("/api/mission").json()), timeout_s=60,
                      interval_s=0.5)
    assert [ln["line"] for ln in detail["lines_summary"]] == [1, 2]
    for ln in detail["lines_summary"]:
        assert ln["state"] == "done" and ln["photos"] >= 1
        assert 0 < ln["cross_track_rms_m"] <= ln["cross_track_max_m"] < CROSS_TRACK_LIMIT_M
        assert ln["tilt_rms_deg"] > 0 and ln["body_rate_rms_deg_s"] > 0
    rep = detail["report"]
    print("lines:", detail["lines_summary"])
    print("report:", rep)
    assert rep["photos"] == m["photos_taken"] and rep["compensation"] == "mixed"
    assert rep["dem_rmse_m"] is not None and rep["photo_tilt_rms_deg"] > 0 and rep["pipeline"] == "direct"

    # done, "hold": it stays at the end
    p0 = http.get("/api/state").json()["true_position_m"]
    time.sleep(2.0)
    p1 = http.get("/api/state").json()["true_position_m"]
    assert math.hypot(p1["n"] - p0["n"], p1["e"] - p0["e"]) < 1.0


def test_abort_holds_where_it_is_and_a_new_survey_can_start(server, http):
    r = http.post("/api/mission", json={**SMALL, "end_action": "return"})
    assert r.status_code == 202, r.text
    # moving on the approach
    wait_for(lambda: http.get("/api/state").json()["velocity_m_s"]["n"] < -2.0, timeout_s=60, interval_s=0.1)
    r = http.post("/api/mission/abort")
    assert r.status_code == 200 and r.json()["state"] == "aborted"
    time.sleep(3.0)  # it brakes and settles on the hold point
    s0 = http.get("/api/state").json()
    time.sleep(3.0)
    s1 = http.get("/api/state").json()
    assert s1["mission"]["state"] == "aborted"
    assert s1["setpoint_m"] == s0["setpoint_m"]
    p0, p1 = s0["true_position_m"], s1["true_position_m"]
    assert math.dist((p0["n"], p0["e"], p0["d"]), (p1["n"], p1["e"], p1["d"])) < 1.0
    # the journal says who started and aborted it
    session = http.get("/api/recording").json()["session"]
    events = wait_for(lambda: (lambda t: t if '"mission_abort"' in t else None)(
        (server.log_dir / session / "events.jsonl").read_text()), timeout_s=10)
    assert '"what": "mission_start"' in events and '"what": "mission_abort"' in events
    # aborted is not active: a new one may start, and a reset ends it
    assert http.post("/api/mission", json=SMALL).status_code == 202
    assert http.post("/api/reset").status_code == 200
    assert http.get("/api/mission").json()["state"] == "aborted"
