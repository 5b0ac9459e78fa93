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

import app.replay
from app.recorder import COLUMN_GETTERS, Recorder, read_events, snapshot_row
from app.replay import ReplaySource
from app.snapshot import Snapshot

G0 = {"comp_en": 1.0, "obs_h": 30.0, "att_kp": 6.0}
G1 = {**G0, "obs_h": 22.0}
G1_OFF = {**G1, "comp_en": 0.0}
G2 = {**G1_OFF, "att_kp": 5.0}
ALERT_A = "t=1.50 s: non-finite measurement; compensation off (PID baseline)"
ALERT_B = "t=0.80 s: second fault"
LEGACY_COLUMNS = [name for name, _ in COLUMN_GETTERS if name != "session_t_s"]


class FakeTime:
    """Stands in for the ``time`` module inside app.replay: the replay clock is ours to move.
    ``seek(replay, t)``: where the clock of a replay started at speed 1 (at ``START``, from a first
    frame at ``FIRST_S``) is once ``t`` of the session has played."""
    START = 1000.0
    FIRST_S = 0.01

    def __init__(self) -> None:
        self.now = self.START

    def seek(self, replay: ReplaySource, session_t: float) -> Snapshot:
        self.now = self.START + (session_t - self.FIRST_S)
        return replay.snapshot()

    def monotonic(self) -> float:
        return self.now


@pytest.fixture
def clock(monkeypatch) -> FakeTime:
    fake = FakeTime()
    monkeypatch.setattr(app.replay, "time", fake)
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
    assert header[:len(LEGACY_COLUMNS)] == LEGACY_COLUMNS and header[-1] == "session_t_s"  # appended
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


def test_alerts_cleared_without_a_restart_and_a_restart_that_keeps_them(tmp_path):
    """A MAVLink reset clears the alerts but not the vehicle's clock; the simulator's own recovery
    from a simulation error restarts the flight time but keeps the alerts (and adds one)."""
    mav = record(tmp_path / "mav", [frame(10.0, G0, ("a",)), frame(10.02, G0, ("a", "b")), frame(10.04, G0),
                                    frame(10.06, G0, ("c",))], source="mavlink")
    events = read_events(mav / "events.jsonl")
    assert [e["what"] for e in events if e["what"] in ("alerts_cleared", "flight_restart")] == ["alerts_cleared"]
    sim = record(tmp_path / "sim", [frame(3.0, G0, ("a",)), frame(3.01, G0, ("a",)),
                                    frame(0.001, G0, ("a", "simulation error")), frame(0.011, G0, ("a", "simulation error"))])
    events = read_events(sim / "events.jsonl")
    assert [e["what"] for e in events if e["what"] in ("alerts_cleared", "flight_restart")] == ["flight_restart"]
    assert [e["new"] for e in events if e["what"] == "alert"] == ["a", "simulation error"]
