"""A MAVLink vehicle's gain changes are paced as the simulator's are: 100 in-range changes from 20
threads at once through ``MavlinkSource.set_gains`` (real ``gustguard vehicle`` over UDP on
loopback) are all answered with what the vehicle confirmed, fewer PARAM_SETs reach the vehicle
than were asked (merged), each answer says queued / merged (or applied, once the interval has passed), and the last change wins."""
from __future__ import annotations

import random
import re
import time

import pytest

from app.control.gain_change import take_outcome
from app.live.source import SourceUnavailable
from app.vehicles.mavlink_link.source import MavlinkSource
from tests.support.thread_support import run_in_threads
from tests.support.mavlink_support import VehicleProcess, free_udp_port, poll

pytestmark = [pytest.mark.slow]  # a vehicle process and its link


def _synchronised(src: MavlinkSource) -> bool:
    try:
        src.set_gains({"obs_h": 20.0})
        return True
    except SourceUnavailable:
        return False


def test_100_changes_from_20_threads_reach_the_vehicle_paced_and_merged():
    port = free_udp_port()
    src = MavlinkSource(f"udpin:127.0.0.1:{port}")
    src.start()
    vehicle = VehicleProcess(port, "--seed", "3").start()
    try:
        assert src.wait_connected(60.0), f"no link; vehicle log:\n{vehicle.log()}"
        assert poll(lambda: _synchronised(src), 60.0, 0.5), vehicle.log()
        before = len(re.findall(r"param GG_(OBS_H|ATT_KP) =", vehicle.log()))
        rng = random.Random(7)
        changes = [{"obs_h": round(rng.uniform(1.0, 60.0), 1), "att_kp": round(rng.uniform(4.0, 12.0), 1)}
                   for _ in range(100)]
        answers, outcomes, errors = [], [], []

        def caller(k: int) -> None:
            for change in changes[k::20]:
                try:
                    answers.append(src.set_gains(change))
                    outcomes.append(take_outcome()[0])
                except Exception as exc:  # noqa: BLE001 — every one is reported below
                    errors.append(repr(exc))

        wall = run_in_threads(caller, 20)
        time.sleep(0.3)  # past the interval: the next change goes at once
        final = src.set_gains({"obs_h": 33.0, "att_kp": 7.0})
        final_outcome = take_outcome()[0]
        time.sleep(0.5)  # the vehicle's log line for the last one
        sets = len(re.findall(r"param GG_(OBS_H|ATT_KP) =", vehicle.log())) - before
    finally:
        src.stop()
        vehicle.kill()
    tally = {k: outcomes.count(k) for k in sorted(set(outcomes))}
    print(f"100 changes from 20 threads in {wall:.2f} s: {tally}; {sets} parameter sets reached the vehicle")
    assert not errors, errors[:3]
    assert len(answers) == 100 and all(1.0 <= a["obs_h"] <= 60.0 for a in answers)
    assert tally.get("merged", 0) > 0 and tally.get("queued", 0) > 0, tally
    assert final_outcome == "applied"
    assert sets < 2 * 100, sets  # two gains per change: merged changes were sent once
    assert final["obs_h"] == 33.0 and final["att_kp"] == 7.0
