"""The survey's time figures: the plan's ``flight_time_s`` is the live survey's planned time (one
figure for ``gustguard survey``, the survey card and the live survey card), and a run's
``wall_seconds`` times the whole run while ``flight_wall_seconds`` times the flight alone."""
from __future__ import annotations

import math

import pytest

from app.survey.cli import print_table
from app.survey.live_mission import LiveMission
from app.survey.mission import start_position_ned
from app.survey.config import SurveyConfig
from app.survey.fly import fly_survey
from app.survey.run import LIVE_START_NED, plan_summary, summarize


@pytest.mark.parametrize("area", [(20.0, 10.0, 30.0), (160.0, 120.0, 80.0)])
def test_the_plans_time_is_the_live_missions_to_the_millisecond(area):
    north, east, alt = area
    config = SurveyConfig(area_north_m=north, area_east_m=east, altitude_m=alt, speed_m_s=6.0)
    plan = config.plan()
    summary = plan_summary(plan, config)
    # the live survey sets off from the dashboard simulator's hover, with whatever heading it holds
    live = LiveMission(config, plan, "hold", LIVE_START_NED, 0.7, 1.0 / config.rate_hz)
    assert summary["flight_time_s"] == pytest.approx(live.planned_time_s, abs=1e-3)
    # what the live loop flies ends there (the mission closes a shutter lag and two ticks later)
    assert live.trajectory.end_s == pytest.approx(summary["flight_time_s"], abs=1e-3)
    assert live.survey_end_s - summary["flight_time_s"] == pytest.approx(
        config.trigger_lag_max_s + 2.0 / config.rate_hz, abs=1e-6)
    # climb, settle, run-ins and acceleration make it longer than the lines flown at speed
    assert summary["path_time_at_speed_s"] == pytest.approx(plan.flight_time_s)
    climb_s = (alt - -LIVE_START_NED[2]) / config.speed_m_s
    assert summary["flight_time_s"] > plan.flight_time_s + climb_s
    assert summary["flight_time_includes"] == "climb, run-ins, turns, lines"


def test_the_plans_time_follows_where_the_survey_starts():
    config = SurveyConfig(area_north_m=20.0, area_east_m=10.0, altitude_m=30.0)
    plan = config.plan()
    start = start_position_ned(plan, config.mission())
    near_ned, far_ned = (-100.0, 0.0, -10.0), (-300.0, 50.0, -10.0)
    near = plan_summary(plan, config, from_ned=near_ned)["flight_time_s"]
    far = plan_summary(plan, config, from_ned=far_ned)["flight_time_s"]
    live_far = LiveMission(config, plan, "return", far_ned, 0.0, 1.0 / config.rate_hz)
    # both approaches reach the survey speed: the extra distance is flown at it
    assert far - near == pytest.approx((math.dist(far_ned, start) - math.dist(near_ned, start)) / config.speed_m_s,
                                       abs=1e-6)
    # "return" flies back afterwards, but the planned (survey) time is the same
    assert live_far.planned_time_s == pytest.approx(far, abs=1e-3)


def test_a_runs_wall_time_is_the_whole_run_and_the_flights_is_named_so(capsys):
    config = SurveyConfig(area_north_m=20.0, area_east_m=10.0, altitude_m=40.0, check_points=20, seed=1,
                          pipeline="direct", compensation="on", parallel=False)
    run = fly_survey(config, True)
    f = run.fields
    assert f["flight_wall_seconds"] == run.mission.wall_seconds > 0
    assert f["wall_seconds"] >= f["flight_wall_seconds"]
    assert f["real_time_factor"] == pytest.approx(f["sim_seconds"] / f["flight_wall_seconds"])
    print_table(summarize(config, config.plan(), [run]))
    out = capsys.readouterr().out.splitlines()
    header = next(line for line in out if "compensation" in line and "DEM RMSE" in line)
    assert header.split()[-6:] == ["run", "wall", "s", "flight", "wall", "s"]
    row = out[out.index(header) + 1].split()
    assert float(row[-2]) == pytest.approx(f["wall_seconds"], abs=0.051)
    assert float(row[-1]) == pytest.approx(f["flight_wall_seconds"], abs=0.051)
    assert not any(math.isnan(float(x)) for x in row[-2:])
    assert "(climb, run-ins, turns, lines)" in out[0]
