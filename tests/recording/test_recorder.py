"""Flight recorder and replay, without the server: what is written reads back the same."""
import csv
import json
import shutil
import time

import pytest

from app.live.flight import SimFlightLoop
from app.api.schemas import State
from app.api.state_json import state_dict
from app.control.params import default_gains
from app.recording.columns import COLUMNS, snapshot_row
from app.recording.reader import list_sessions, read_events, read_telemetry
from app.recording.recorder import FORMAT_VERSION, Recorder
from app.recording.session_rules import changed_gains
from app.recording.replay import ALERTS_KEPT, RecordedSettings, ReplaySource
from app.live.snapshot import Snapshot
from app.live.source import NotSupported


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
    assert start["t_s"] == start["session_t_s"] == published[0].t_s  # no reset: the session time is the flight time
    assert start["new"] == {"format_version": FORMAT_VERSION, "source": "sim", "gains": dict(published[0].gains),
                            "compensation": True}
    assert set(start["new"]["gains"]) == set(default_gains())  # the full set, not just the changed ones
    changes = [e for e in events if e["what"] == "gains_in_force"]
    first_off = next(s for s in published if s.gains["comp_en"] == 0.0)  # the loop applied the switch here
    assert [(e["t_s"], e["old"], e["new"]) for e in changes] == [(first_off.t_s, {"comp_en": 1.0}, {"comp_en": 0.0})]
    assert sum(e["what"] == "session_start" for e in events) == 1


def test_the_snapshot_a_command_returns_with_is_recorded_too():
    """What an operator is shown right after a command (its effect, at that tick's time) is a snapshot the
    recorder gets as well, so the replay of that moment shows the same (a real server's replay test once saw
    the new gains live at t = 1.19 s and the old ones replayed there)."""
    loop = SimFlightLoop()
    published = []
    loop.add_listener(published.append)
    loop.start()
    try:
        shown = []
        for h in (20.0, 22.0, 18.0):  # the 2nd and 3rd wait for their turn (the gain-change pacing)
            loop.set_gains({"obs_h": h})
            shown.append(loop.snapshot())
    finally:
        loop.stop()
    for snap, h in zip(shown, (20.0, 22.0, 18.0)):
        assert snap.gains["obs_h"] == h and any(p is snap for p in published), snap.t_s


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


# -- what a replay shows besides the CSV: gains and alerts rebuilt from the events -------------------

def test_replayed_gains_are_those_of_every_recorded_snapshot(recorded):
    _, rec, published = recorded
    replay = ReplaySource(rec.session_dir)
    assert replay.settings.complete and replay.settings.note is None and replay.settings.source == "sim"
    frames = replay.frames
    assert len(frames) == len(published)
    for live, frame in zip(published, frames):
        assert dict(replay.settings.gains_at(frame.t_s, frame.compensation)) == dict(live.gains), frame.t_s
    shown = replay.snapshot()  # the first frame, with its gains (before the switch: comp_en 1)
    assert shown.gains["comp_en"] == 1.0 and shown.compensation and dict(shown.gains) == dict(published[0].gains)


def _event(t_s, what, old=None, new=None, who="system"):
    return {"wall_time": 1.7e9 + (t_s or 0.0), "t_s": t_s, "who": who, "what": what, "old": old, "new": new}


START_GAINS = {"comp_en": 1.0, "obs_h": 30.0, "obs_c": 1.0}


def test_gains_and_alerts_are_rebuilt_from_a_hand_written_session():
    events = [
        _event(0.01, "session_start", None, {"format_version": 2, "source": "mavlink", "gains": START_GAINS,
                                            "compensation": True}),
        # the operator's request is journalled just before the snapshot showing it: not used
        _event(1.995, "gains", {"obs_h": 30.0}, {"obs_h": 20.0}, who="operator@10.0.0.7"),
        _event(2.0, "gains_in_force", {"obs_h": 30.0}, {"obs_h": 20.0}),
        _event(3.0, "alert", None, "t=3.00 s: non-finite measurement; compensation off (PID baseline)"),
        _event(3.0, "gains_in_force", {"comp_en": 1.0}, {"comp_en": 0.0}),  # the firmware's fallback
        _event(4.0, "alert", None, "t=4.00 s: second fault"),
        _event(5.0, "gains_in_force", {"obs_c": 1.0, "obs_eps": None}, {"obs_c": None, "obs_eps": 0.004}),
    ]
    s = RecordedSettings(events, source="sim")  # the session_start's source wins over session.json's
    assert s.complete and s.note is None and s.source == "mavlink"
    assert dict(s.gains_at(0.0)) == START_GAINS  # before the first row too: the start's gains
    assert dict(s.gains_at(1.997)) == START_GAINS
    assert dict(s.gains_at(2.0)) == {**START_GAINS, "obs_h": 20.0}
    assert dict(s.gains_at(2.99)) == {**START_GAINS, "obs_h": 20.0}
    assert dict(s.gains_at(3.0, compensation=True)) == {"comp_en": 0.0, "obs_h": 20.0, "obs_c": 1.0}  # no override
    assert dict(s.gains_at(9.0)) == {"comp_en": 0.0, "obs_h": 20.0, "obs_eps": 0.004}  # obs_c no longer reported
    assert s.alerts_at(2.99) == ()
    assert s.alerts_at(3.0) == ("t=3.00 s: non-finite measurement; compensation off (PID baseline)",)
    assert s.alerts_at(3.5) == s.alerts_at(3.0)
    assert s.alerts_at(4.0)[-1] == "t=4.00 s: second fault" and len(s.alerts_at(100.0)) == 2


def test_an_old_format_session_shows_only_what_was_journalled_and_says_so():
    events = [  # format 1: no session_start, no gains_in_force; garbage and a torn line's leftovers skipped
        _event(1.0, "compensation", True, False, who="operator@127.0.0.1"),
        _event(2.0, "gains", {"obs_h": 30.0, "obs_c": 1.0}, {"obs_h": 20.0, "obs_c": 1.2}, who="operator@127.0.0.1"),
        _event(3.0, "alert", None, "t=3.00 s: non-finite measurement"),
        _event(None, "gains", None, {"obs_h": 55.0}), 7, "text", {"what": "gains", "t_s": "x", "new": {"obs_h": 1}},
    ]
    s = RecordedSettings(events, source="sim")
    assert not s.complete and "format 1" in s.note and s.source == "sim"
    # before its first change a gain is unknown: left out, never the default shown as recorded
    assert dict(s.gains_at(0.5, compensation=True)) == {"comp_en": 1.0}  # the sim's comp_en is the CSV column
    assert dict(s.gains_at(1.5, compensation=False)) == {"comp_en": 0.0}
    assert dict(s.gains_at(2.0, compensation=False)) == {"comp_en": 0.0, "obs_h": 20.0, "obs_c": 1.2}
    assert dict(s.gains_at(50.0, compensation=False)) == {"comp_en": 0.0, "obs_h": 20.0, "obs_c": 1.2}
    assert s.alerts_at(2.9) == () and s.alerts_at(3.0) == ("t=3.00 s: non-finite measurement",)
    # on a MAVLink link compensation off does not say what comp_en was: nothing is made up
    m = RecordedSettings(events, source="mavlink")
    assert dict(m.gains_at(0.5, compensation=False)) == {}
    assert dict(m.gains_at(2.5, compensation=False)) == {"obs_h": 20.0, "obs_c": 1.2}
    assert RecordedSettings([], source=None).gains_at(1.0, True) == {} and RecordedSettings([]).source is None


def test_alerts_are_kept_as_live_the_latest_twenty():
    events = [_event(float(i), "alert", None, f"alert {i}") for i in range(25)]
    s = RecordedSettings(events)
    assert s.alerts_at(24.0) == tuple(f"alert {i}" for i in range(5, 25)) and len(s.alerts_at(24.0)) == ALERTS_KEPT
    assert s.alerts_at(1.5) == ("alert 0", "alert 1")


def test_a_session_recorded_before_the_start_event_still_replays(recorded, tmp_path):
    _, rec, published = recorded
    old = tmp_path / rec.session_dir.name
    shutil.copytree(rec.session_dir, old)
    meta = json.loads((old / "session.json").read_text())
    (old / "session.json").write_text(json.dumps({**meta, "format_version": 1}))
    lines = (old / "events.jsonl").read_text().splitlines()
    kept = [ln for ln in lines if json.loads(ln)["what"] not in ("session_start", "gains_in_force")]
    assert len(kept) == len(lines) - 2  # what format 1 wrote: the operator's event only
    (old / "events.jsonl").write_text("\n".join(kept) + "\n")
    replay = ReplaySource(old)
    assert not replay.settings.complete and replay.settings.note
    shown = replay.snapshot()
    assert dict(shown.gains) == {"comp_en": 1.0} and shown.compensation  # not the defaults
    last = replay.frames[-1]
    assert dict(replay.settings.gains_at(last.t_s, last.compensation)) == {"comp_en": 0.0}
    (old / "events.jsonl").unlink()  # no events at all: it replays, with no gains
    assert dict(ReplaySource(old).snapshot().gains) == {"comp_en": 1.0}


def test_a_row_with_a_non_finite_sensor_value_reads_back_as_live_showed_it(tmp_path):
    """A NaN roll (a broken sensor, or serve --fault-injection) is an empty cell; read back it is
    NaN in its place (null in /api/state, as live), not the whole attitude gone (which made the
    replay's /api/state answer 500: the state schema requires the attitude and position objects)."""
    nan = float("nan")
    snap = Snapshot(t_s=1.23, attitude_rad=(nan, 0.01, 0.02), position_ned_m=(0.1, nan, -10.0),
                    disturbance=(0.5, nan, 0.0), estimate=None, true_position_ned_m=None)
    path = tmp_path / "telemetry.csv"
    with open(path, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(COLUMNS)
        w.writerow(snapshot_row(snap))
    (back,) = read_telemetry(path)
    shown, live = state_dict(back), state_dict(snap)
    for key in ("attitude_deg", "position_m", "disturbance", "estimate", "true_position_m", "position_error_m"):
        assert shown[key] == live[key], key
    assert shown["attitude_deg"]["roll"] is None and shown["attitude_deg"]["pitch"] == pytest.approx(0.573, abs=1e-3)
    assert shown["estimate"] is None  # not reported: still None
    State.model_validate(shown)  # what GET /api/state checks its answer against
