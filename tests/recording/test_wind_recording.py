"""The wind estimate in the flight recorder and the replay: recorded per frame (ours with its origin,
and the autopilot's own), replayed into ``Snapshot.wind_estimate`` / ``vehicle_wind`` as they were,
the position switch replayed from the recorded ``comp_pos``; a session recorded before these columns
existed still replays, with no wind estimate."""
from __future__ import annotations

import csv
from pathlib import Path

import pytest

from app.recording.reader import read_telemetry
from app.recording.recorder import Recorder
from app.recording.replay import ReplaySource
from app.live.snapshot import Snapshot, WindEstimateInfo

OURS = [None, WindEstimateInfo(5.5, 250.0, False, origin="ground"), WindEstimateInfo(6.25, 262.5, True, origin="ground"),
        WindEstimateInfo(7.0, 10.0, True, origin="onboard")]
THEIRS = [None, None, WindEstimateInfo(6.0, 255.0, True, origin="vehicle"), None]


def _frames():
    out = []
    for i in range(40):
        k = min(len(OURS) - 1, i // 10)
        out.append(Snapshot(t_s=0.05 * i, source="mavlink", gains={"comp_pos": 1.0 if i >= 20 else 0.0, "comp_en": 1.0},
                            position_compensation=i >= 20, wind_estimate=OURS[k], vehicle_wind=THEIRS[k]))
    return out


@pytest.fixture()
def session(tmp_path) -> Path:
    rec = Recorder(tmp_path, "mavlink")
    for s in _frames():
        rec.record(s)
    rec.close()
    return rec.session_dir


def test_the_wind_estimates_read_back_frame_by_frame(session):
    back = list(read_telemetry(session))
    assert len(back) == 40
    for live, replayed in zip(_frames(), back):
        assert replayed.wind_estimate == live.wind_estimate
        assert replayed.vehicle_wind == live.vehicle_wind
    assert {b.wind_estimate.origin for b in back if b.wind_estimate} == {"ground", "onboard"}


def test_the_replay_shows_them_and_the_position_switch_as_recorded(session):
    replay = ReplaySource(session)
    replay.set_paused(True)
    frames = _frames()
    for i in (5, 15, 25, 35):
        replay.seek(frames[i].t_s)  # paused: the frame recorded at that time
        s = replay.snapshot()
        assert s.t_s == pytest.approx(frames[i].t_s)
        assert s.wind_estimate == frames[i].wind_estimate and s.vehicle_wind == frames[i].vehicle_wind
        assert s.position_compensation is frames[i].position_compensation
        api = s.to_api()
        assert api["wind_estimate"] == (None if frames[i].wind_estimate is None else frames[i].wind_estimate.to_api())


def test_a_session_recorded_before_the_wind_columns_still_replays(session, tmp_path):
    """Rewrite the telemetry without the wind columns, as the recorder wrote it before them."""
    path = session / "telemetry.csv"
    with open(path, newline="", encoding="utf-8") as f:
        rows = list(csv.reader(f))
    header = rows[0]
    keep = [i for i, name in enumerate(header) if not name.startswith(("wind_estimate_", "vehicle_wind_"))]
    assert len(keep) < len(header)  # there was something to take out
    with open(path, "w", newline="", encoding="utf-8") as f:
        csv.writer(f).writerows([[row[i] for i in keep] for row in rows])
    replay = ReplaySource(session)
    assert len(replay.frames) == 40
    s = replay.snapshot()
    assert s.wind_estimate is None and s.vehicle_wind is None
    assert s.to_api()["wind_estimate"] is None
