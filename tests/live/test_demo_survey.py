"""``serve --demo-survey`` (app/live/demo_survey.py) on the simulator flown in its own process, as the Docker
image runs it: it starts a round once the loop flies, a flight process that dies under it is waited out and
never a traceback, and the server's shutdown stops it before the source, so the last thing it asks is not
asked of a process that is gone (the stop-31 CI failure: a traceback in `docker stop`'s logs)."""
from __future__ import annotations

import os
import signal
import threading
import time

import pytest

from app.live.demo_survey import DemoSurvey
from app.live.holder import SourceHolder
from app.live.loop_process import ProcessFlightLoop
from tests.support.dashboard_proc import wait_for

START_TIMEOUT_S = 240.0  # a first start after a flight-code change compiles it


@pytest.fixture
def thread_errors(monkeypatch):
    """Exceptions that ended a thread, as threading.excepthook saw them."""
    seen: list[BaseException] = []
    monkeypatch.setattr(threading, "excepthook", lambda args: seen.append(args.exc_value))
    return seen


@pytest.fixture
def holder():
    loop = ProcessFlightLoop()
    loop.start()
    wait_for(lambda: loop.ready and loop.snapshot().t_s > 0.2, START_TIMEOUT_S)
    yield SourceHolder(loop)
    loop.stop()


def test_it_flies_a_round_and_waits_out_a_dead_flight_process(holder, thread_errors):
    demo = DemoSurvey(holder, pause_s=0.2).start()
    try:
        wait_for(lambda: demo.rounds >= 1 and holder.mission_status().state == "flying", 60.0)
        os.kill(holder.live.child_pid, signal.SIGKILL)
        wait_for(lambda: holder.live.snapshot().loop_hz == 0, 10.0)
        time.sleep(1.0)  # several polls of a source that refuses every command
        assert demo._thread.is_alive() and not thread_errors
    finally:
        demo.stop()
    assert not demo._thread.is_alive() and not thread_errors


def test_the_servers_shutdown_stops_it_before_the_source(thread_errors):
    from fastapi.testclient import TestClient

    from app.server import create_app

    loop = ProcessFlightLoop()
    app = create_app(loop, viser_port=None)  # its lifespan starts and stops the loop
    demo = DemoSurvey(app.state.source, pause_s=0.2)
    app.state.background.append(demo)
    with TestClient(app):
        demo.start()
        wait_for(lambda: demo.rounds >= 1, START_TIMEOUT_S)
    assert not demo._thread.is_alive()  # ended with the server, not left polling a stopped source
    assert not thread_errors and loop.child_pid is not None
