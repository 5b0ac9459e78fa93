"""The simulator flown in its own process (app/live/loop_process.py, app/live/loop_child.py), as the server
uses it: it flies and holds its hover point, commands come back with the snapshot that shows them and
with the in-process loop's errors (a ParamError keeps its reasons), the live survey's photos and
track reach the server's mirror, and the process never outlives its server or lingers as a zombie
source: killed, it is said; its server gone, it goes; Ctrl-C is the server's."""
from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest

from app.control.gain_change import take_outcome
from app.control.params import ParamError
from app.live.capabilities import LOOP_TIMING, MISSIONS, SIMULATED, SNAPSHOT_LISTENERS, Capabilities
from app.live.loop_process import ProcessFlightLoop
from app.live.source import SourceUnavailable
from tests.support.dashboard_proc import wait_for

START_TIMEOUT_S = 240.0  # a first start after a flight-code change compiles it


@pytest.fixture
def loop():
    lp = ProcessFlightLoop()
    lp.start()
    wait_for(lambda: lp.ready and lp.snapshot().t_s > 0.2, START_TIMEOUT_S)
    yield lp
    lp.stop()


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    with open(f"/proc/{pid}/stat") as f:  # a zombie is gone for our purpose
        return f.read().rsplit(")", 1)[1].split()[0] != "Z"


def test_it_is_the_same_source_as_the_in_process_loop():
    caps = Capabilities.of(ProcessFlightLoop(), (SIMULATED, MISSIONS, LOOP_TIMING, SNAPSHOT_LISTENERS))
    for cap in (SIMULATED, MISSIONS, LOOP_TIMING, SNAPSHOT_LISTENERS):
        assert caps.get(cap) is not None, cap


def test_it_flies_in_its_own_process_and_holds_its_hover_point(loop):
    assert loop.child_pid != os.getpid() and _alive(loop.child_pid)
    seen = []
    loop.add_listener(seen.append)
    t0, ticks0 = loop.snapshot().t_s, loop.ticks
    time.sleep(3.0)
    s = loop.snapshot()
    assert s.t_s > t0 + 1.0 and loop.ticks > ticks0 + 1000  # it flies on, in real time or close
    assert len(seen) > 50 and seen[-1].t_s >= seen[0].t_s  # the listeners get the published snapshots
    assert len(loop.lateness_s) >= min(loop.ticks, 20000) - 20  # each tick's lateness reaches the server
    n, e, d = s.true_position_ned_m
    assert math.hypot(n, e) < 1.0 and abs(d + 10.0) < 1.0, s.true_position_ned_m  # closed loop: it holds
    assert any("SCHED_FIFO" in line or "normal policy" in line for line in loop.scheduling), loop.scheduling


def test_a_command_returns_with_the_snapshot_that_shows_it(loop):
    take_outcome()
    gains = loop.set_gains({"obs_h": 33.0})
    assert gains["obs_h"] == 33.0 and loop.snapshot().gains["obs_h"] == 33.0
    assert take_outcome() is not None  # applied / queued / merged, for the Gain-Change header
    with pytest.raises(ParamError) as err:
        loop.set_gains({"obs_h": -5.0, "kp_att": "x"})
    assert len(err.value.reasons) == 2 and "obs_h" in err.value.reasons[0]
    assert loop.snapshot().gains["obs_h"] == 33.0  # nothing changed
    loop.set_paused(True)
    t = loop.snapshot().t_s
    time.sleep(0.3)
    assert loop.snapshot().paused and abs(loop.snapshot().t_s - t) < 0.02
    loop.set_paused(False)
    loop.reset()
    assert loop.snapshot().t_s < 0.05


def test_bad_requests_are_the_in_process_loops_errors(loop):
    with pytest.raises(ValueError, match="unknown sensor field"):
        loop.inject_sensor_fault("nope", 1.0)
    with pytest.raises(ValueError):
        loop.set_speedup(50.0)
    loop.inject_sensor_fault("roll_rad", float("nan"))
    wait_for(lambda: any("non-finite" in a for a in loop.snapshot().alerts), 5.0)
    assert not loop.snapshot().compensation  # the firmware fell back to the PID baseline


def test_a_killed_flight_process_is_said_and_refuses_commands(loop):
    os.kill(loop.child_pid, signal.SIGKILL)
    wait_for(lambda: loop.snapshot().loop_hz == 0.0, 10.0)
    with pytest.raises(SourceUnavailable, match="exit code -9"):
        loop.set_gains({"obs_h": 30.0})


def test_ctrl_c_is_the_servers_not_the_flight_process(loop):
    os.kill(loop.child_pid, signal.SIGINT)
    time.sleep(0.5)
    assert _alive(loop.child_pid)
    t = loop.snapshot().t_s
    time.sleep(0.5)
    assert loop.snapshot().t_s > t


def test_the_flight_process_goes_with_its_server():
    code = textwrap.dedent("""
        import os, sys, time
        from app.live.loop_process import ProcessFlightLoop
        if __name__ == "__main__":
            lp = ProcessFlightLoop(); lp.start()
            while not lp.ready: time.sleep(0.05)
            print(lp.child_pid, flush=True)
            os._exit(0)  # as SIGKILL would: no shutdown code runs
    """)
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=START_TIMEOUT_S,
                       cwd=os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))
    assert r.returncode == 0, r.stderr[-2000:]
    child = int(r.stdout.strip().splitlines()[-1])
    wait_for(lambda: not _alive(child), 10.0)


def test_a_live_survey_reaches_the_servers_mirror(loop):
    from app.survey.dashboard import config_from_mapping

    config = config_from_mapping({"altitude_m": 30.0, "area_north_m": 20.0, "area_east_m": 10.0})
    plan = config.plan()
    loop.set_speedup(10.0)
    status = loop.start_mission(plan, "hold", config)
    assert status.state == "flying" and status.photos_planned == plan.photo_count
    wait_for(lambda: loop.live_mission is not None, 5.0)
    m = loop.live_mission
    assert m.plan.lines == plan.lines and m.terrain is not None and len(m.check_points)
    wait_for(lambda: m.state == "done", 60.0)
    assert abs(len(m.photos) - plan.photo_count) <= 1 and len(m.mission_photos) == len(m.photos)
    assert loop.mission_photos(0) == m.mission_photos and loop.mission_status().state == "done"
    assert len(m.track) > 100 and m.track[-1][0] > m.track[0][0]
    wait_for(lambda: loop.mission_detail()["report"] is not None, 120.0)
    assert len(loop.mission_detail()["lines_summary"]) == plan.line_count


@pytest.mark.parametrize("setting, own_process", [(None, True), ("0", False)])
def test_serve_flies_the_simulator_in_its_own_process_unless_told_not_to(setting, own_process):
    from tests.support.dashboard_proc import ServerProcess

    srv = ServerProcess(env={} if setting is None else {"GUSTGUARD_LOOP_PROCESS": setting}).start(timeout_s=240)
    try:
        loop = srv.get("/api/debug/loop")
        assert loop["loop_hz"] > 0 and loop["samples"] > 0
        assert any(line.startswith("flight process: ") for line in loop["scheduling"]) is own_process, loop
        assert (loop["process_id"] != srv.proc.pid) is own_process, loop
        with open(f"/proc/{loop['process_id']}/stat") as f:  # the server's child, or the server itself
            ppid = int(f.read().rsplit(")", 1)[1].split()[1])
        assert (ppid == srv.proc.pid) if own_process else (loop["process_id"] == srv.proc.pid)
    finally:
        srv.stop()


def test_it_starts_at_the_pace_asked_before_and_again_after_a_stop():
    lp = ProcessFlightLoop()
    assert lp.set_speedup(3.0) == 3.0  # before it runs: kept for the start
    lp.start()
    try:
        wait_for(lambda: lp.ready and lp.snapshot().t_s > 0.2, START_TIMEOUT_S)
        assert lp.snapshot().speedup == 3.0
        first = lp.child_pid
        lp.stop()
        with pytest.raises(SourceUnavailable, match="stopped"):
            lp.reset()
        lp.start()
        wait_for(lambda: lp.ready and lp.snapshot().loop_hz > 0 and lp.child_pid != first, START_TIMEOUT_S)
        lp.reset()  # it takes commands again
        assert lp.snapshot().t_s < 0.05
    finally:
        lp.stop()
