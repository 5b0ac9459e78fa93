"""A session with a reset in it (POST /api/reset: the flight time goes back to 0, the live alert
list is cleared) records and replays in order: the recorder keeps a session time that only
increases and marks the restart; the replay orders and seeks by it, shows each frame's flight
time as recorded, and starts the alerts afresh where the live list was cleared. Older sessions
(no session time column) get their session time inferred from where the flight time drops.

Hand-built snapshots and events, no server (the end-to-end test is in test_replay_record.py).
"""
from __future__ import annotations

import csv
import json

import pytest

import app.recording.replay
from app.recording.columns import COLUMN_GETTERS, snapshot_row
from app.recording.reader import read_events
from app.recording.recorder import Recorder
from app.recording.replay import ReplaySource
from app.live.snapshot import Snapshot

G0 = {"comp_en": 1.0, "obs_h": 30.0, "att_kp": 6.0}
G1 = {**G0, "obs_h": 22.0}
G1_OFF = {**G1, "comp_en": 0.0}
G2 = {**G1_OFF, "att_kp": 5.0}
ALERT_A = "t=1.50 s: non-finite measurement; compensation off (PID baseline)"
ALERT_B = "t=0.80 s: second fault"
LEGACY_COLUMNS = [name for name, _ in COLUMN_GETTERS if name != "session_t_s"]


class FakeTime:
    """Stands in for the ``time`` module inside app.recording.replay: the replay clock is ours to move.
    ``seek(replay, t)``: the frame a replay started at speed 1 (at ``START``, from its first frame)
    shows once it has played up to session time ``t``."""
    START = 1000.0

    def __init__(self) -> None:
        self.now = self.START

    def start(self, session_dir) -> ReplaySource:
        self.now = self.START
        replay = ReplaySource(session_dir)
        replay.start()
        return replay

    def seek(self, replay: ReplaySource, session_t: float) -> Snapshot:
        self.now = self.START + (session_t - replay.frames[0].t_s)  # the first frame's session time is its t_s
        return replay.snapshot()

    def monotonic(self) -> float:
        return self.now


@pytest.fixture
def clock(monkeypatch) -> FakeTime:
    fake = FakeTime()
    monkeypatch.setattr(app.recording.replay, "time", fake)
    return fake


def frame(t: float, gains: dict, alerts: tuple = (), compensation: bool | None = None) -> Snapshot:
    on = gains["comp_en"] == 1.0 if compensation is None else compensation
    return Snapshot(t_s=round(t, 3), gains=dict(gains), alerts=tuple(alerts), compensation=on)


def flight_with_a_reset() -> list:
    """What the loop publishes and the holder journals, in queue order: 2 s of flight (a gain
    change at 1.0 s, an alert at 1.5 s), the operator's reset (journalled with the flight time it
    read: the last snapshot before the restart), 1 s of the restarted flight (alerts cleared,
    compensation off at 0.505 s, att_kp changed at 0.705 s, a new alert at 0.805 s)."""
    items: list = []
    for i in range(1, 201):  # t 0.01 … 2.00
        t = i * 0.01
        if round(t, 3) == 1.0:
            items.append(("event", "operator@127.0.0.1", "gains", {"obs_h": 30.0}, {"obs_h": 22.0}, 0.995))
        items.append(frame(t, G0 if t < 0.995 else G1, (ALERT_A,) if t > 1.495 else ()))
    items.append(("event", "operator@127.0.0.1", "reset", {"t_s": 2.0}, {"t_s": 0.0}, 2.0))
    for i in range(101):  # t 0.005 … 1.005
        t = 0.005 + i * 0.01
        if round(t, 3) == 0.505:  # the API read the snapshot before the recorder had it
            items.append(("event", "operator@127.0.0.1", "compensation", True, False, 0.505))
        if round(t, 3) == 0.705:
            items.append(("event", "operator@127.0.0.1", "gains", {"att_kp": 6.0}, {"att_kp": 5.0}, 0.705))
        items.append(frame(t, G1 if t < 0.5 else G1_OFF if t < 0.7 else G2, (ALERT_B,) if t > 0.8 else ()))
    return items


def record(tmp_path, items, source: str = "sim"):
    rec = Recorder(tmp_path, source)
    for item in items:
        if isinstance(item, Snapshot):
            rec.record(item)
        else:
            _, who, what, old, new, t_s = item
            rec.event(who, what, old, new, t_s=t_s)
    rec.close()
    return rec.session_dir


def csv_rows(session_dir) -> tuple[list[str], list[dict]]:
    with open(session_dir / "telemetry.csv", newline="", encoding="utf-8") as f:
        reader = csv.reader(f)
        header = next(reader)
        return header, [dict(zip(header, row)) for row in reader]


# -- the recorder ---------------------------------------------------------------------------------

def test_the_recorder_keeps_a_session_time_that_goes_on_across_a_reset(tmp_path):
    session = record(tmp_path, flight_with_a_reset())
    header, rows = csv_rows(session)
    # appended after the older columns (the wind estimates' come after it: app/recording/recorder.py)
    assert header[:len(LEGACY_COLUMNS)] == LEGACY_COLUMNS and header[len(LEGACY_COLUMNS)] == "session_t_s"
    t = [float(r["t_s"]) for r in rows]
    st = [float(r["session_t_s"]) for r in rows]
    assert len(rows) == 301
    assert st[:200] == pytest.approx(t[:200])  # before the reset: the flight time itself
    assert t[200] == 0.005 and st[200] == pytest.approx(2.005)  # the restart: on from the time recorded
    assert st[200:] == pytest.approx([2.0 + x for x in t[200:]])
    assert all(b > a for a, b in zip(st, st[1:]))
    assert json.loads((session / "session.json").read_text())["format_version"] == 3


def test_every_event_has_the_session_time_and_the_restart_is_marked(tmp_path):
    events = read_events(record(tmp_path, flight_with_a_reset()) / "events.jsonl")
    assert all("session_t_s" in e for e in events)
    by_what = {}
    for e in events:
        by_what.setdefault(e["what"], []).append(e)
    assert by_what["session_start"][0]["new"]["format_version"] == 3
    (restart,) = by_what["flight_restart"]
    assert restart["who"] == "system" and restart["t_s"] == 0.005
    assert restart["session_t_s"] == pytest.approx(2.005)
    assert restart["old"] == pytest.approx({"t_s": 2.0, "session_t_s": 2.0})
    (cleared,) = by_what["alerts_cleared"]
    assert cleared["session_t_s"] == pytest.approx(2.005) and cleared["old"] == [ALERT_A]
    assert [(e["new"], e["session_t_s"]) for e in by_what["alert"]] == [
        (ALERT_A, pytest.approx(1.5)), (ALERT_B, pytest.approx(2.805))]
    assert [(e["new"], e["session_t_s"]) for e in by_what["gains_in_force"]] == [
        ({"obs_h": 22.0}, pytest.approx(1.0)), ({"comp_en": 0.0}, pytest.approx(2.505)),
        ({"att_kp": 5.0}, pytest.approx(2.705))]
    # the operator's events: at the recorded moment they belong to, whatever flight time they read
    (reset,) = by_what["reset"]
    assert reset["t_s"] == 2.0 and reset["session_t_s"] == pytest.approx(2.0)
    (comp,) = by_what["compensation"]
    assert comp["t_s"] == 0.505 and comp["session_t_s"] == pytest.approx(2.505)
    assert [e["session_t_s"] for e in by_what["gains"]] == [pytest.approx(0.995), pytest.approx(2.705)]


def test_a_reordered_mavlink_attitude_is_not_a_jump_in_session_time(tmp_path):
    """A UDP link can deliver an older ATTITUDE after a newer one: the flight time steps back a
    little. The session time must not leap forward by the whole flight time there."""
    ts = [500.00, 500.02, 500.04, 500.03, 500.06, 500.08]
    session = record(tmp_path, [frame(t, G0) for t in ts], source="mavlink")
    st = [float(r["session_t_s"]) for r in csv_rows(session)[1]]
    assert st[:3] == pytest.approx(ts[:3])
    assert all(b >= a for a, b in zip(st, st[1:])) and st[-1] - st[0] < 0.2, st


MAV_RESET = [frame(10.0, G0, ("a",)), frame(10.02, G0, ("a", "b")), frame(10.04, G0), frame(10.06, G0, ("c",))]
SIM_ERROR = [frame(3.0, G0, ("a",)), frame(3.01, G0, ("a",)), frame(0.001, G0, ("a", "simulation error")),
             frame(0.011, G0, ("a", "simulation error"))]


def test_alerts_cleared_without_a_restart_and_a_restart_that_keeps_them(tmp_path):
    """A MAVLink reset clears the alerts but not the vehicle's clock; the simulator's own recovery
    from a simulation error restarts the flight time but keeps the alerts (and adds one)."""
    events = read_events(record(tmp_path / "mav", MAV_RESET, source="mavlink") / "events.jsonl")
    assert [e["what"] for e in events if e["what"] in ("alerts_cleared", "flight_restart")] == ["alerts_cleared"]
    events = read_events(record(tmp_path / "sim", SIM_ERROR) / "events.jsonl")
    assert [e["what"] for e in events if e["what"] in ("alerts_cleared", "flight_restart")] == ["flight_restart"]
    assert [e["new"] for e in events if e["what"] == "alert"] == ["a", "simulation error"]


# -- the replay ---------------------------------------------------------------------------------------

def at(replay: ReplaySource, clock: FakeTime, session_t: float) -> Snapshot:
    return clock.seek(replay, session_t)


@pytest.fixture
def replayed(tmp_path, clock):
    return clock.start(record(tmp_path, flight_with_a_reset()))


def test_the_replay_goes_through_both_parts_in_order(replayed, clock):
    assert replayed.duration_s == pytest.approx(3.005 - 0.01)
    seen = [at(replayed, clock, 0.01 + k * 0.005) for k in range(int(3.2 / 0.005))]
    flight_t = [s.t_s for s in seen]
    drops = [i for i, (a, b) in enumerate(zip(flight_t, flight_t[1:])) if b < a]
    assert len(drops) == 1 and flight_t[drops[0]] == 2.0 and flight_t[drops[0] + 1] == 0.005
    assert flight_t[-1] == 1.005  # held at the end: the last frame recorded, not one before the reset
    assert max(flight_t[:drops[0] + 1]) == 2.0 and min(flight_t[drops[0] + 1:]) == 0.005


def test_the_replay_seeks_by_session_time_and_shows_the_recorded_flight_time(replayed, clock):
    s = at(replayed, clock, 0.5)
    assert (s.t_s, dict(s.gains), s.alerts) == (0.5, G0, ())
    s = at(replayed, clock, 1.2)
    assert (s.t_s, dict(s.gains), s.alerts) == (1.2, G1, ())
    s = at(replayed, clock, 1.7)
    assert (s.t_s, s.alerts) == (1.7, (ALERT_A,))
    s = at(replayed, clock, 2.0)
    assert (s.t_s, s.alerts, s.session_t_s) == (2.0, (ALERT_A,), pytest.approx(2.0))
    # after the reset: flight time from 0 again, alerts afresh as live, the gains carried on
    s = at(replayed, clock, 2.3)
    assert s.t_s == 0.295 and s.session_t_s == pytest.approx(2.295)
    assert (dict(s.gains), s.compensation, s.alerts) == (G1, True, ())
    s = at(replayed, clock, 2.6)
    assert (s.t_s, dict(s.gains), s.compensation, s.alerts) == (0.595, G1_OFF, False, ())
    s = at(replayed, clock, 2.9)
    assert (s.t_s, dict(s.gains), s.alerts) == (0.895, G2, (ALERT_B,))
    assert replayed.session_time_inferred is False and replayed.restarts == 1
    assert replayed.settings.note is None


def test_the_replay_clears_the_alerts_where_the_live_list_was_cleared_and_only_there(tmp_path, clock):
    mav = clock.start(record(tmp_path / "mav", MAV_RESET, source="mavlink"))
    assert [at(mav, clock, t).alerts for t in (10.01, 10.03, 10.05, 10.07)] == [("a",), ("a", "b"), (), ("c",)]
    assert mav.restarts == 0
    sim = clock.start(record(tmp_path / "sim", SIM_ERROR))
    assert [(s.t_s, s.alerts) for s in (at(sim, clock, t) for t in (3.005, 3.0105, 3.016, 3.03))] == [
        (3.0, ("a",)), (3.01, ("a",)), (0.001, ("a", "simulation error")), (0.011, ("a", "simulation error"))]
    assert sim.restarts == 1 and sim.duration_s == pytest.approx(0.021)  # the restart: on by its 0.001 s


def test_a_replay_restart_and_a_pause_keep_to_session_time(replayed, clock):
    at(replayed, clock, 2.6)
    replayed.set_paused(True)
    clock.now += 5.0
    assert replayed.snapshot().t_s == 0.595
    replayed.set_paused(False)
    replayed.reset()  # the replay card's Restart: back to the first frame
    assert replayed.snapshot().t_s == 0.01


# -- an older session: no session time column, the flight time drops at the reset ---------------------

def write_old_session(session_dir, items, format_version: int = 2, source: str = "sim") -> None:
    """A session as format 1/2 wrote it: the legacy columns, events without session_t_s."""
    session_dir.mkdir()
    (session_dir / "session.json").write_text(json.dumps(
        {"format_version": format_version, "source": source, "started_utc": "20250101-000000",
         "columns": LEGACY_COLUMNS}))
    first = next(i for i in items if isinstance(i, Snapshot))
    events = [{"wall_time": 1.7e9, "t_s": first.t_s, "who": "system", "what": "session_start", "old": None,
               "new": {"format_version": 2, "source": source, "gains": G0, "compensation": True}}]
    prev = None
    with open(session_dir / "telemetry.csv", "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(LEGACY_COLUMNS)
        for item in items:
            if isinstance(item, Snapshot):
                w.writerow(snapshot_row(item)[:len(LEGACY_COLUMNS)])
                if prev is not None and dict(prev.gains) != dict(item.gains):
                    changed = [k for k in item.gains if prev.gains.get(k) != item.gains[k]]
                    events.append({"wall_time": 1.7e9, "t_s": item.t_s, "who": "system", "what": "gains_in_force",
                                   "old": {k: prev.gains[k] for k in changed},
                                   "new": {k: item.gains[k] for k in changed}})
                if item.alerts and (prev is None or item.alerts[-1] not in prev.alerts):
                    events.append({"wall_time": 1.7e9, "t_s": item.t_s, "who": "system", "what": "alert",
                                   "old": None, "new": item.alerts[-1]})
                prev = item
            else:
                _, who, what, old, new, t_s = item
                events.append({"wall_time": 1.7e9, "t_s": t_s, "who": who, "what": what, "old": old, "new": new})
    if format_version == 1:
        events = [e for e in events if e["what"] not in ("session_start", "gains_in_force")]
    (session_dir / "events.jsonl").write_text("".join(json.dumps(e) + "\n" for e in events))


def test_an_old_session_with_a_reset_replays_in_order_with_an_inferred_session_time(tmp_path, clock):
    old = tmp_path / "gustguard-20250101-000000"
    write_old_session(old, flight_with_a_reset())
    replay = clock.start(old)
    assert replay.duration_s == pytest.approx(3.005 - 0.01)
    s = at(replay, clock, 1.7)
    assert (s.t_s, dict(s.gains), s.alerts) == (1.7, G1, (ALERT_A,))
    s = at(replay, clock, 2.3)  # after the reset: in order, alerts cleared as the live list was
    assert (s.t_s, dict(s.gains), s.alerts) == (0.295, G1, ())
    s = at(replay, clock, 2.6)
    assert (s.t_s, dict(s.gains), s.compensation) == (0.595, G1_OFF, False)
    s = at(replay, clock, 2.9)
    assert (s.t_s, dict(s.gains), s.alerts) == (0.895, G2, (ALERT_B,))
    assert at(replay, clock, 10.0).t_s == 1.005
    assert replay.session_time_inferred is True and replay.restarts == 1
    assert "inferred" in replay.settings.note


def test_a_format_1_session_with_a_reset_replays_too(tmp_path, clock):
    old = tmp_path / "gustguard-20240101-000000"
    late = ("event", "operator@127.0.0.1", "gains", {"obs_c": 1.0}, {"obs_c": 1.5}, 1.015)  # after the last row
    write_old_session(old, flight_with_a_reset() + [late], format_version=1)
    replay = clock.start(old)
    s = at(replay, clock, 0.5)
    assert dict(s.gains) == {"comp_en": 1.0}  # nothing journalled yet: not in the record
    s = at(replay, clock, 2.3)
    assert (s.t_s, dict(s.gains), s.alerts) == (0.295, {"comp_en": 1.0, "obs_h": 22.0}, ())
    s = at(replay, clock, 1.2)  # the att_kp change journalled after the reset is not applied before it
    assert (s.t_s, dict(s.gains)) == (1.2, {"comp_en": 1.0, "obs_h": 22.0})
    s = at(replay, clock, 2.6)
    assert (s.t_s, dict(s.gains)) == (0.595, {"comp_en": 0.0, "obs_h": 22.0})
    s = at(replay, clock, 2.75)
    assert (s.t_s, dict(s.gains)) == (0.745, {"comp_en": 0.0, "obs_h": 22.0, "att_kp": 5.0})
    s = at(replay, clock, 10.0)  # no recorded frame showed the late change
    assert (s.t_s, dict(s.gains)) == (1.005, {"comp_en": 0.0, "obs_h": 22.0, "att_kp": 5.0})
    assert replay.session_time_inferred and "format 1" in replay.settings.note and "inferred" in replay.settings.note


def test_an_old_mavlink_session_with_a_reboot_places_its_events_in_the_right_run(tmp_path, clock):
    """A vehicle reboot: the flight time drops from 501 s to 3 s with no operator reset; later
    the operator's reset (on a MAVLink link: the alerts are cleared, the clock goes on)."""
    items: list = [frame(500.0 + 0.02 * i, G0, ("x",) if i >= 25 else ()) for i in range(51)]
    for i in range(51):
        t = round(3.0 + 0.02 * i, 3)
        if t == 3.52:
            items.append(("event", "operator@127.0.0.1", "reset", {"t_s": 3.5}, {"t_s": 0.0}, 3.5))
        items.append(frame(t, G0, ("x", "vehicle rebooted") if t < 3.51 else ("y",) if t >= 3.8 else ()))
    old = tmp_path / "gustguard-20250101-000001"
    write_old_session(old, items, source="mavlink")
    replay = clock.start(old)
    assert replay.duration_s == pytest.approx(1.0 + 0.02 + 1.0)  # the reboot costs one step, not 3 s
    assert [(s.t_s, s.alerts) for s in (at(replay, clock, t) for t in (500.31, 500.71, 501.03, 501.61, 501.91))] == [
        (500.3, ()), (500.7, ("x",)), (3.0, ("x", "vehicle rebooted")), (3.58, ()), (3.88, ("y",))]
    assert replay.session_time_inferred and replay.restarts == 1 and "inferred" in replay.settings.note
