"""Downloading a log the recorder is still appending to: a consistent prefix, never a broken response."""
import threading

import httpx
import pytest

from app.api.log_download import CHUNK_BYTES, log_snapshot
from tests.support.dashboard_proc import wait_for


def test_the_snapshot_ignores_what_is_appended_while_it_is_read(tmp_path):
    path = tmp_path / "events.jsonl"
    lines = [b'{"n": %d, "pad": "%s"}\n' % (i, b"x" * 50) for i in range(3000)]  # ~200 kB: several chunks
    path.write_bytes(b"".join(lines) + b'{"n": "half a li')  # the writer is mid-line
    size, chunks = log_snapshot(path, whole_lines=True)
    first = next(chunks)
    with path.open("ab") as f:  # the recorder goes on writing during the download
        f.write(b'ne"}\n' + b"".join(lines))
    body = first + b"".join(chunks)
    assert body == b"".join(lines) and len(body) == size  # whole lines, as they were at the request
    assert size > 2 * CHUNK_BYTES


def test_binary_logs_are_cut_at_their_size_not_at_a_newline(tmp_path):
    path = tmp_path / "mavlink.tlog"
    path.write_bytes(b"\xfd\x09\n\x00\x01\x02")
    size, chunks = log_snapshot(path, whole_lines=False)
    with path.open("ab") as f:
        f.write(b"more")
    assert size == 6 and b"".join(chunks) == b"\xfd\x09\n\x00\x01\x02"


@pytest.mark.slow
def test_live_logs_download_whole_while_the_recorder_writes(server):
    """Many downloads of the live session's files while gains change (each one an event): every
    response is complete (no aborted body) and every text download ends on a whole line. Downloaded with the
    token: a viewer's downloads are rate-limited (app/api/admission.py), the operator's never."""
    name = httpx.get(server.base + "/api/recording", timeout=10).json()["session"]
    for file in ("events.jsonl", "telemetry.csv"):  # the recorder's first flush (within 0.25 s)
        wait_for(lambda: httpx.get(f"{server.base}/api/logs/{name}/{file}", headers=server.auth, timeout=10).content)
    stop = threading.Event()

    def churn():
        h = 20.0
        while not stop.is_set():
            h = 50.0 - h  # 20 <-> 30
            httpx.put(server.base + "/api/gains", json={"obs_h": h}, headers=server.auth, timeout=10)
    writer = threading.Thread(target=churn, daemon=True)
    writer.start()
    try:
        for _ in range(40):
            for file in ("events.jsonl", "telemetry.csv"):
                r = httpx.get(f"{server.base}/api/logs/{name}/{file}", headers=server.auth, timeout=10)
                assert r.status_code == 200
                assert int(r.headers["content-length"]) == len(r.content) > 0
                assert r.content.endswith(b"\n")
                assert r.headers["content-disposition"] == f'attachment; filename="{name}-{file}"'
    finally:
        stop.set()
        writer.join(5)
