"""The compiled survey flight (app/survey/mission_loop.py) is the per-tick flight, to the bit:
the same photos (poses, times, motion windows), exposure records, missed triggers, track and alerts."""
from __future__ import annotations

import numpy as np
import pytest

from sim.simulator import SimConfig
from sim.wind import WindConfig

from app.control.firmware import FlightController
from app.control.params import default_gains, updated_gains
from app.survey.mission import MissionConfig, build_trajectory, fly_mission, start_position_ned
from app.survey.planner import SurveyArea, plan_survey
from app.vehicles.sim_vehicle import SimVehicle


def _fly(plan, mission, wind, compensation, per_tick):
    traj = build_trajectory(plan, mission)
    cfg = SimConfig(wind=wind, rate_hz=1000.0, start_position_ned_m=start_position_ned(plan, mission), seed=2)
    gains = updated_gains(default_gains(), {"comp_en": float(compensation)})
    return fly_mission(plan, SimVehicle(cfg, FlightController(gains=gains)), mission, traj, per_tick=per_tick)


@pytest.fixture
def compiled(monkeypatch) -> list:
    """What each fly_compiled call of the test returned (None: it handed the flight to the per-tick loop)."""
    from app.survey import mission_loop

    results = []
    fly_compiled = mission_loop.fly_compiled

    def recorded(*args):
        results.append(fly_compiled(*args))
        return results[-1]

    monkeypatch.setattr(mission_loop, "fly_compiled", recorded)
    return results


@pytest.mark.parametrize("window_s, wind, compensation", [
    (0.0, WindConfig(model="sines", speed_m_s=6.1, gust_m_s=5.6, seed=2), True),
    (0.03, WindConfig(model="gust", speed_m_s=4.0, gust_m_s=3.0, seed=1), False),
    # the Dryden wind retunes to the altitudes flown (the climb to the survey altitude): stepped in the loop
    (0.02, WindConfig(model="dryden", speed_m_s=9.0, seed=3), False),
])
def test_the_compiled_survey_flight_equals_the_per_tick_flight(window_s, wind, compensation, compiled):
    plan = plan_survey(SurveyArea(-10, 10, -5, 5), altitude_m=40.0)  # 2 lines x 3 photos
    mission = MissionConfig(motion_window_s=window_s, run_in_s=2.0, settle_s=2.0)
    fast = _fly(plan, mission, wind, compensation, per_tick=False)
    assert len(compiled) == 1 and compiled[0] is not None  # flown in the compiled loop, not handed back
    slow = _fly(plan, mission, wind, compensation, per_tick=True)
    assert len(slow.photos) >= 3 and fast.photos == slow.photos  # poses (motion is compare=False)
    if window_s:
        for a, b in zip(fast.photos, slow.photos):
            assert a.motion.shape == b.motion.shape and a.motion.shape[0] > 10
            np.testing.assert_array_equal(a.motion, b.motion)
    assert fast.exposures == slow.exposures
    assert fast.missed_triggers == slow.missed_triggers
    np.testing.assert_array_equal(fast.track, slow.track)
    assert fast.alerts == slow.alerts and fast.ticks == slow.ticks


def test_a_flight_with_more_triggers_than_the_loops_room_is_flown_per_tick(compiled, monkeypatch):
    """The compiled loop has room for TRIGGER_ROOM_VISITS visits of each line's triggers; with none
    (room for 4), the six triggers of this survey stop the loop before it writes past its records,
    and the flight is flown per tick instead: the same photos."""
    from app.survey import mission_loop

    monkeypatch.setattr(mission_loop, "TRIGGER_ROOM_VISITS", 0)
    plan = plan_survey(SurveyArea(-10, 10, -5, 5), altitude_m=40.0)  # 2 lines x 3 photos
    mission = MissionConfig(run_in_s=2.0, settle_s=2.0)
    wind = WindConfig(model="sines", speed_m_s=6.1, gust_m_s=5.6, seed=2)
    got = _fly(plan, mission, wind, True, per_tick=False)
    assert compiled == [None]
    want = _fly(plan, mission, wind, True, per_tick=True)
    assert len(got.photos) == 6 and got.photos == want.photos and got.exposures == want.exposures
