"""Long sessions are rotated: telemetry.csv is closed, gzipped and started anew every
``segment_bytes``; the replay, the download and the listing read a rotated session whole, and the
recorder says how much disk a session takes."""
from __future__ import annotations

import csv
import gzip
import io
import time

import pytest

from app.api.log_download import telemetry_snapshot
from app.live.flight import SimFlightLoop
from app.recording.columns import COLUMNS
from app.recording.reader import list_sessions, read_telemetry, telemetry_parts
from app.recording.recorder import Recorder
from app.recording.replay import ReplaySource
from tests.support.dashboard_in_process import in_process_dashboard
from tests.support.dashboard_proc import wait_for

SEGMENT_BYTES = 40_000  # ~0.8 s of the simulator's 100 Hz snapshots


@pytest.fixture(scope="module")
def rotated(tmp_path_factory):
    log_dir = tmp_path_factory.mktemp("logs")
    loop = SimFlightLoop()
    rec = Recorder(log_dir, "sim", segment_bytes=SEGMENT_BYTES)
    published = []
    loop.add_listener(rec.record)
    loop.add_listener(published.append)
    loop.start()
    wait_for(lambda: rec.segments >= 3, timeout_s=60)
    loop.stop()
    rec.close()
    return log_dir, rec, published


def test_a_long_session_is_cut_into_gzipped_segments(rotated):
    _, rec, _ = rotated
    parts = telemetry_parts(rec.session_dir)
    assert [p.name for p in parts[:-1]] == [f"telemetry-{n:04d}.csv.gz" for n in range(1, rec.segments + 1)]
    assert parts[-1].name == "telemetry.csv"
    assert not list(rec.session_dir.glob("*.part")) and not list(rec.session_dir.glob("telemetry-*.csv"))
    for p in parts[:-1]:
        text = gzip.decompress(p.read_bytes()).decode()
        assert text.startswith(",".join(COLUMNS) + "\r\n")  # each segment a whole CSV with its header
        assert SEGMENT_BYTES <= len(text) < SEGMENT_BYTES + 2000  # cut at the size
        assert p.stat().st_size < 0.6 * len(text)  # and compressed (full-precision floats: ~2.2x)


def test_the_rotated_session_reads_back_whole_and_in_order(rotated):
    _, rec, published = rotated
    frames = list(read_telemetry(rec.session_dir))
    assert len(frames) == len(published) > 100
    assert [f.t_s for f in frames] == pytest.approx([s.t_s for s in published])


def test_the_rotated_session_replays_from_its_first_to_its_last_frame(rotated):
    _, rec, published = rotated
    replay = ReplaySource(rec.session_dir)
    assert len(replay.frames) == len(published)
    assert replay.start_s == pytest.approx(published[0].t_s) and replay.end_s == pytest.approx(published[-1].t_s)


def test_the_listing_says_how_much_disk_a_session_takes(rotated):
    log_dir, rec, _ = rotated
    (listed,) = list_sessions(log_dir)
    files = sum(p.stat().st_size for p in rec.session_dir.iterdir())
    assert listed["disk_bytes"] == files
    assert listed["segments"] == rec.segments
    assert listed["telemetry_bytes"] == sum(p.stat().st_size for p in telemetry_parts(rec.session_dir))


def test_the_download_is_one_csv_of_every_segment(rotated):
    _, rec, published = rotated
    size, chunks = telemetry_snapshot(rec.session_dir)
    body = b"".join(chunks)
    assert len(body) == size
    rows = list(csv.reader(io.StringIO(body.decode())))
    assert rows[0] == COLUMNS and COLUMNS not in rows[1:]  # one header
    assert len(rows) - 1 == len(published)
    assert [float(r[0]) for r in rows[1:]] == pytest.approx([s.t_s for s in published])


# -- through the API (the app in process: rotation, listing, download and replay are the routes' work) -----
@pytest.fixture(scope="module")
def http(tmp_path_factory):
    with in_process_dashboard(log_dir=tmp_path_factory.mktemp("served-logs"),
                              log_segment_bytes=int(0.04 * 2**20)) as client:  # ~40 kB segments
        yield client


@pytest.mark.slow
def test_a_live_rotating_session_downloads_and_replays_through_the_api(http):
    name = http.get("/api/recording").json()["session"]
    wait_for(lambda: (http.get("/api/recording").json()["segments"] or 0) >= 2, timeout_s=60)
    status = http.get("/api/recording").json()
    assert status["segment_bytes"] == int(0.04 * 2**20) and status["session_bytes"] > 0
    for _ in range(15):  # while it rotates: complete responses, one header, whole rows
        r = http.get(f"/api/logs/{name}/telemetry.csv")
        assert r.status_code == 200 and int(r.headers["content-length"]) == len(r.content)
        rows = list(csv.reader(io.StringIO(r.text)))
        assert rows[0] == COLUMNS and all(len(row) == len(COLUMNS) for row in rows[1:])
        time.sleep(0.1)
    assert http.put("/api/recording", json={"enabled": False}).json()["recording"] is False
    listed = {s["name"]: s for s in http.get("/api/logs").json()["sessions"]}[name]
    assert listed["segments"] >= 2 and listed["disk_bytes"] >= listed["telemetry_bytes"] > 0
    body = http.get(f"/api/logs/{name}/telemetry.csv").text
    rows = list(csv.reader(io.StringIO(body)))[1:]
    recorded = list(read_telemetry(http.log_dir / name))
    assert len(rows) == len(recorded) and float(rows[-1][0]) == pytest.approx(recorded[-1].t_s)
    r = http.post("/api/replay", json={"name": name, "speed": 1.0})
    assert r.status_code == 200, r.text
    replay = r.json()
    assert replay["active"] and replay["end_s"] == pytest.approx(recorded[-1].session_t_s)
    assert replay["start_s"] == pytest.approx(recorded[0].session_t_s)
    http.post("/api/replay/stop")
    http.put("/api/recording", json={"enabled": True})
