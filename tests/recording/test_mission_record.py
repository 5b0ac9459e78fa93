"""The live survey in the flight recorder (issue 12): a mission's status is recorded with every
snapshot and replayed; a recording made before it existed (no mission columns) still replays,
with no mission."""
from __future__ import annotations

import csv
import time

from app.live.flight import SimFlightLoop
from app.recording.columns import COLUMNS, MISSION_GETTERS
from app.recording.reader import read_telemetry
from app.recording.recorder import Recorder
from app.recording.replay import ReplaySource
from app.live.source import NotSupported
from app.survey.config import SurveyConfig

SMALL = SurveyConfig(altitude_m=30.0, area_north_m=20.0, area_east_m=10.0)


def test_a_flown_mission_is_recorded_and_replayed(tmp_path):
    loop = SimFlightLoop()
    rec = Recorder(tmp_path, "sim")
    published = []
    loop.add_listener(rec.record)
    loop.add_listener(published.append)
    loop.start()
    try:
        time.sleep(0.3)
        loop.start_mission(SMALL.plan(), "return", config=SMALL)
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and not (published and published[-1].mission is not None
                                                   and published[-1].mission.progress > 0.01):
            time.sleep(0.1)
        loop.abort_mission()
        time.sleep(0.3)
    finally:
        loop.stop()
        rec.close()
    frames = list(read_telemetry(rec.session_dir))
    states = [f.mission.state if f.mission else None for f in frames]
    assert None in states and "flying" in states and states[-1] == "aborted", sorted(set(states), key=str)
    flying = [f.mission for f in frames if f.mission and f.mission.state == "flying"]
    assert flying[-1].progress > 0.01 and flying[-1].lines == SMALL.plan().line_count
    assert flying[-1].end_action == "return" and flying[-1].photos_planned == SMALL.plan().photo_count
    # the recorded status is the published one, frame for frame (a command's snapshot shares its tick's time)
    assert len(frames) == len(published)
    assert all(f.mission == s.mission and abs(f.t_s - s.t_s) < 1e-6 for f, s in zip(frames, published))
    replay = ReplaySource(rec.session_dir)
    replay.start()
    assert replay.snapshot().source == "replay"
    try:
        replay.start_mission(SMALL.plan())
    except NotSupported:
        pass
    else:
        raise AssertionError("a replay flew a mission")


def test_a_recording_without_mission_columns_replays(tmp_path):
    """Cut the mission columns off a fresh recording: what an older session looks like."""
    loop = SimFlightLoop()
    rec = Recorder(tmp_path, "sim")
    loop.add_listener(rec.record)
    loop.start()
    time.sleep(0.5)
    loop.stop()
    rec.close()
    path = rec.session_dir / "telemetry.csv"
    rows = list(csv.reader(path.open()))
    n = len(COLUMNS) - len(MISSION_GETTERS)
    assert rows[0][n:] == [name for name, _ in MISSION_GETTERS]
    with path.open("w", newline="") as f:
        csv.writer(f).writerows(r[:n] for r in rows)
    frames = list(read_telemetry(path))
    assert len(frames) == len(rows) - 1 > 10
    assert all(fr.mission is None for fr in frames)
    replay = ReplaySource(rec.session_dir)
    replay.start()
    assert replay.snapshot().to_api()["mission"]["state"] == "idle"
