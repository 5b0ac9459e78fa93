"""Flight recorder and replay, without the server: what is written reads back the same."""
import time

import pytest

from app.flight import SimFlightLoop
from app.control.params import default_gains
from app.recorder import COLUMNS, Recorder, changed_gains, list_sessions, read_events, read_telemetry
from app.replay import ReplaySource
from app.source import NotSupported


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    log_dir = tmp_path_factory.mktemp("logs")
    loop = SimFlightLoop()
    rec = Recorder(log_dir, "sim")
    published = []
    loop.add_listener(rec.record)
    loop.add_listener(published.append)
    loop.start()
    time.sleep(1.0)
    loop.set_compensation(False)
    rec.event("operator", "compensation", True, False, t_s=loop.snapshot().t_s)
    time.sleep(0.5)
    loop.stop()
    rec.close()
    return log_dir, rec, published


def test_every_published_snapshot_is_written_and_reads_back(recorded):
    log_dir, rec, published = recorded
    frames = list(read_telemetry(rec.session_dir / "telemetry.csv"))
    assert len(frames) == len(published) > 100
    for a, b in zip(published[::37], frames[::37]):
        assert b.t_s == pytest.approx(a.t_s)
        assert b.estimate == pytest.approx(a.estimate)
        assert b.attitude_rad == pytest.approx(a.attitude_rad)
        assert b.compensation == a.compensation
    assert frames[0].compensation and not frames[-1].compensation
    assert [s["name"] for s in list_sessions(log_dir)] == [rec.session_dir.name]


def test_events_are_logged_with_old_and_new(recorded):
    _, rec, _ = recorded
    events = read_events(rec.session_dir / "events.jsonl")
    operator = [e for e in events if e["who"] == "operator"]
    assert {"who": "operator", "what": "compensation", "old": True, "new": False}.items() <= operator[0].items()


def test_the_session_starts_with_the_gains_in_force_and_every_change_is_an_event(recorded):
    _, rec, published = recorded
    events = read_events(rec.session_dir / "events.jsonl")
    start = events[0]
    assert start["what"] == "session_start" and start["who"] == "system" and start["old"] is None
    assert start["t_s"] == published[0].t_s
    assert start["new"] == {"format_version": 2, "source": "sim", "gains": dict(published[0].gains),
                            "compensation": True}
    assert set(start["new"]["gains"]) == set(default_gains())  # the full set, not just the changed ones
    changes = [e for e in events if e["what"] == "gains_in_force"]
    first_off = next(s for s in published if s.gains["comp_en"] == 0.0)  # the loop applied the switch here
    assert [(e["t_s"], e["old"], e["new"]) for e in changes] == [(first_off.t_s, {"comp_en": 1.0}, {"comp_en": 0.0})]
    assert sum(e["what"] == "session_start" for e in events) == 1


def test_changed_gains_names_what_differs_appeared_or_went():
    assert changed_gains({"a": 1.0, "b": 2.0}, {"a": 1.0, "b": 2.0}) == ({}, {})
    assert changed_gains({"a": 1.0, "b": 2.0}, {"a": 1.5, "c": 3.0}) == (
        {"a": 1.0, "c": None, "b": 2.0}, {"a": 1.5, "c": 3.0, "b": None})
    nan = float("nan")
    assert changed_gains({"a": nan}, {"a": nan}) == ({}, {})  # a NaN from a vehicle is not a change every row


def test_a_torn_last_line_is_skipped(recorded, tmp_path):
    _, rec, _ = recorded
    text = (rec.session_dir / "telemetry.csv").read_text()
    torn = tmp_path / "telemetry.csv"
    torn.write_text(text + "12.5,1,1,POS")  # what a SIGKILL mid-write leaves
    assert len(list(read_telemetry(torn))) == len(text.strip().splitlines()) - 1
    assert text.splitlines()[0].split(",") == COLUMNS


def test_replay_plays_the_recording_at_speed_and_is_read_only(recorded):
    _, rec, published = recorded
    replay = ReplaySource(rec.session_dir, speed=4.0)
    replay.start()
    time.sleep(0.2)
    t = replay.snapshot().t_s - published[0].t_s
    assert 0.5 < t < 1.3  # ~0.8 s of flight in 0.2 s at 4×
    replay.set_paused(True)
    frozen = replay.snapshot().t_s
    time.sleep(0.1)
    assert replay.snapshot().t_s == frozen
    with pytest.raises(NotSupported):
        replay.set_gains({"obs_h": 20})
    with pytest.raises(ValueError):
        replay.set_speed(0)
