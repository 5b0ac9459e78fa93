"""Gain changes at the rate an aircraft can take: 200 random in-range changes sent within ~2 s
through ``PUT /api/gains`` of a real ``gustguard serve`` (twenty clients at once, as a dragged
slider and scripts would) leave the vehicle inside issue 9's envelope for a single change
(|roll|, |pitch| < 30°, altitude within 3 m of the hold point, no fault alert). The loop applies
at most one change per 0.1 s of simulated time and merges what arrives meanwhile; each answer
says so (``Gain-Change: applied | queued | merged``). The figures come from the flight recorder's
100 Hz telemetry of that minute, so no peak between two polls is missed."""
from __future__ import annotations

import math
import random
import threading
import time

import httpx
import pytest

from app.control.gain_change import GainChangeGovernor, WallClockGainPacer, take_outcome
from app.control.params import ParamError
from app.control.params import PARAM_SPECS
from app.recording.reader import read_telemetry
from tests.support.dashboard_proc import ServerProcess, wait_for
from tests.support.thread_support import run_in_threads

TILT_BOUND_DEG = 30.0
ALTITUDE_BOUND_M = 3.0
CHANGES = 200
CLIENTS = 20
SPAN_S = 2.0


def random_change(rng: random.Random) -> dict:
    """One to three in-range gains; the range ends half the time (where trouble lives)."""
    out = {}
    for spec in rng.sample(PARAM_SPECS, rng.randint(1, 3)):
        value = rng.choice([spec.min, spec.max, rng.uniform(spec.min, spec.max)])
        out[spec.name] = float(round(value)) if spec.integer else value
    return out


def test_the_governor_merges_what_arrives_within_the_interval():
    g = GainChangeGovernor(interval_s=0.1)
    assert g.offer({"obs_h": 20.0}, 1.00) == ("applied", None)
    kind, batch = g.offer({"obs_h": 25.0}, 1.02)
    assert kind == "queued" and g.due(1.05) is None
    kind2, batch2 = g.offer({"obs_h": 40.0, "att_kp": 5.0}, 1.06)
    assert kind2 == "merged" and batch2 is batch and batch.callers == 2
    assert g.due(1.10) is batch and batch.changes == {"obs_h": 40.0, "att_kp": 5.0}
    assert g.offer({"obs_h": 30.0}, 1.15)[0] == "queued"  # 0.05 s after the merged one was applied
    g.restart()  # a reset: the flight time begins again, and the waiting change may apply at once
    assert g.due(0.0) is not None
    assert g.offer({"obs_h": 20.0}, 0.05)[0] == "queued" and g.offer({"obs_h": 20.0}, 0.5)[0] == "merged"


def test_a_source_without_a_loop_of_its_own_is_paced_alike_on_the_wall_clock():
    """A MAVLink vehicle's changes are sent from the callers' threads (WallClockGainPacer): 200
    changes from 20 threads within ~1 s reach the vehicle at most once per interval, merged, the
    last value of each gain wins, and every caller is answered with what the vehicle confirmed."""
    interval_s = 0.1
    sent: list[tuple[float, dict]] = []
    vehicle: dict = {}

    def send(changes: dict) -> dict:  # the PARAM_SETs and their confirmation take a while
        sent.append((time.monotonic(), changes))
        time.sleep(0.02)
        vehicle.update(changes)
        return dict(vehicle)

    pacer = WallClockGainPacer(send, interval_s=interval_s)
    answers, outcomes = [], []
    lock = threading.Lock()

    def caller(k: int) -> None:
        for i in range(10):
            change = {"obs_h": float(k * 10 + i + 1)}
            got = pacer.set(change)
            with lock:
                answers.append(got)
                outcomes.append(take_outcome()[0])
            time.sleep(0.1 * ((k + i) % 3) / 3)

    wall = run_in_threads(caller, 20)
    gaps = [b[0] - a[0] for a, b in zip(sent, sent[1:])]
    assert len(answers) == 200 and all("obs_h" in a for a in answers)
    assert min(gaps) >= interval_s * 0.999, gaps  # never two sends within the interval
    assert len(sent) <= wall / interval_s + 1, (len(sent), wall)
    assert {"applied", "queued", "merged"} <= set(outcomes), set(outcomes)
    assert sum(len(c) for _, c in sent) < 200  # merged: fewer changes reached the vehicle than were asked
    # a refused merged set is every waiting caller's error; the pacer goes on afterwards
    pacer2 = WallClockGainPacer(lambda c: (_ for _ in ()).throw(ParamError(["obs_h: refused"])), interval_s=0.05)
    for _ in range(3):
        with pytest.raises(ParamError):
            pacer2.set({"obs_h": 1.0})


@pytest.mark.slow
def test_200_random_gain_changes_in_2_s_keep_the_vehicle_in_its_envelope():
    srv = ServerProcess().start()
    try:
        with httpx.Client(base_url=srv.base, headers=srv.auth, timeout=30.0) as http:
            session = http.get("/api/recording").json()["session"]
            wait_for(lambda: http.get("/api/state").json()["t"] > 3.0, timeout_s=60)  # past the start-up transient
            t_from = http.get("/api/state").json()["t"]
            rng = random.Random(2025)
            changes = [random_change(rng) for _ in range(CHANGES)]
            outcomes: list[str] = []
            codes: list[int] = []

            def client(k: int) -> None:
                with httpx.Client(base_url=srv.base, headers=srv.auth, timeout=30.0) as mine:
                    start = time.monotonic()
                    for i, change in enumerate(changes[k::CLIENTS]):
                        time.sleep(max(0.0, start + i * SPAN_S * CLIENTS / CHANGES - time.monotonic()))
                        r = mine.put("/api/gains", json=change)
                        codes.append(r.status_code)
                        outcomes.append(r.headers.get("gain-change", "?"))

            wall0 = time.monotonic()
            threads = [threading.Thread(target=client, args=(k,)) for k in range(CLIENTS)]
            for t in threads:
                t.start()
            for t in threads:
                t.join(120)
            sent_s = time.monotonic() - wall0
            t_sent = http.get("/api/state").json()["t"]
            wait_for(lambda: http.get("/api/state").json()["t"] > t_sent + 3.0, timeout_s=60)  # 3 s after the last
            alerts = http.get("/api/state").json()["alerts"]
            http.put("/api/recording", json={"enabled": False})  # closes and flushes the session
        frames = [f for f in read_telemetry(srv.log_dir / session) if f.t_s >= t_from]
    finally:
        srv.stop()
    tilt = max(math.degrees(max(abs(f.attitude_rad[0]), abs(f.attitude_rad[1]))) for f in frames)
    altitude = max(abs(f.true_position_ned_m[2] - f.setpoint_ned_m[2]) for f in frames)
    horizontal = max(math.hypot(f.true_position_ned_m[0] - f.setpoint_ned_m[0],
                                f.true_position_ned_m[1] - f.setpoint_ned_m[1]) for f in frames)
    tally = {k: outcomes.count(k) for k in sorted(set(outcomes))}
    print(f"{len(codes)} changes sent in {sent_s:.2f} s from {CLIENTS} clients: {tally}; over "
          f"{frames[-1].t_s - frames[0].t_s:.1f} s of flight: worst tilt {tilt:.1f}°, altitude error {altitude:.2f} m, "
          f"horizontal error {horizontal:.2f} m")
    assert codes == [200] * CHANGES, codes
    assert tally.get("queued", 0) + tally.get("merged", 0) > 0, tally  # the pacing is what was exercised
    assert not alerts, alerts
    assert tilt < TILT_BOUND_DEG, tilt
    assert altitude < ALTITUDE_BOUND_M, altitude
