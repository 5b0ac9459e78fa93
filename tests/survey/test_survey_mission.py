"""Flying a survey: line following, nav-based triggers, the logged-pose model, the
``gustguard survey`` contract.  Small areas at 40 m so the whole file stays fast."""
import json
import math
import subprocess
import sys

import numpy as np
import pytest

from sim.sensors import SensorConfig
from sim.simulator import SimConfig
from sim.wind import WindConfig

from app.control.firmware import FlightController
from app.control.params import default_gains, updated_gains
from app.survey.mission import MissionConfig, build_trajectory, fly_mission
from app.survey.planner import SurveyArea, plan_survey
from app.survey.config import SurveyConfig
from app.survey.run import improvement_pct, run_survey
from app.vehicles.sim_vehicle import SimVehicle

RATE = 500.0
CALM = WindConfig(model="constant", speed_m_s=0.0, gust_m_s=0.0)
PAPER_WIND = WindConfig(model="sines", speed_m_s=6.1, gust_m_s=5.6, from_deg=0.0, seed=0)
EXACT = SensorConfig(attitude_noise_rad=0.0, nav_horizontal_sigma_m=0.0, nav_vertical_sigma_m=0.0,
                     nav_velocity_sigma_m_s=0.0)


@pytest.fixture(scope="module")
def plan():
    # 40 m: footprint 60 x 40 m, trigger 10 m, spacing 21 m; 60 x 50 m -> 4 lines x 7 photos
    return plan_survey(SurveyArea(-30, 30, -25, 25), altitude_m=40.0)


@pytest.fixture(scope="module")
def tiny():
    # 40 m over 20 x 10 m: 2 lines x 3 photos, about a minute of flight
    return plan_survey(SurveyArea(-10, 10, -5, 5), altitude_m=40.0)


def fly(plan, wind=CALM, sensors=None, mission=None, compensation=True, seed=0):
    mission = mission or MissionConfig(seed=seed)
    traj = build_trajectory(plan, mission)
    gains = updated_gains(default_gains(), {"comp_en": float(compensation)})
    cfg = SimConfig(wind=wind, sensors=sensors or SensorConfig(), rate_hz=RATE,
                    start_position_ned_m=traj.start_ned, seed=seed)
    return fly_mission(plan, SimVehicle(cfg, FlightController(gains=gains)), mission, traj)


@pytest.fixture(scope="module")
def calm_exact(plan):
    return fly(plan, CALM, EXACT)


@pytest.fixture(scope="module")
def windy_exact(plan):
    return fly(plan, PAPER_WIND, EXACT, compensation=False)


def test_plan_size(plan):
    assert plan.line_count == 4 and plan.photo_count == 28


def test_trajectory_runs_along_the_lines(plan):
    traj = build_trajectory(plan, MissionConfig())
    kinds = [s.kind for s in traj.segments]
    assert kinds == ["line", "transit"] * (plan.line_count - 1) + ["line"]
    run_in = plan.speed_m_s ** 2 / 2.0 + plan.speed_m_s * 4.0   # accel 1 m/s², 4 s at speed
    assert traj.run_in_m == pytest.approx(run_in)
    assert traj.start_ned == pytest.approx(traj.segments[0].start_ned)
    for seg in traj.segments:
        if seg.kind != "line":
            continue
        a, b = plan.lines[seg.line_index]
        line_len = math.dist(a, b)
        assert seg.length_m == pytest.approx(line_len + 2 * run_in)
        # the photographed part is flown at the survey speed, on the line, at the plan's yaw
        for trig in [t for t in plan.triggers if t.line_index == seg.line_index]:
            s = math.dist(a, trig.position_ned) + run_in
            t = seg.t0_s + seg.t_acc_s + (s - 0.5 * seg.v_peak_m_s * seg.t_acc_s) / seg.v_peak_m_s
            pos, vel, yaw = seg.setpoint(t)
            assert pos == pytest.approx(trig.position_ned, abs=1e-9)
            assert math.hypot(vel[0], vel[1]) == pytest.approx(plan.speed_m_s)
            assert abs(math.remainder(yaw - trig.yaw_rad, 2 * math.pi)) < 1e-12
    # transits join the lines and turn the yaw by half a turn, towards the next line
    for i, seg in enumerate(traj.segments):
        if seg.kind == "transit":
            assert seg.start_ned == pytest.approx(traj.segments[i - 1].end_ned)
            assert seg.end_ned == pytest.approx(traj.segments[i + 1].start_ned)
            assert abs(seg.dyaw_rad) == pytest.approx(math.pi)
            u = traj.segments[i - 1].unit_ned
            right = u[0] * seg.unit_ned[1] - u[1] * seg.unit_ned[0] > 0
            assert (seg.dyaw_rad > 0) == right
            assert seg.setpoint(seg.t1_s)[1] == pytest.approx((0.0, 0.0, 0.0), abs=1e-9)   # stops at corners


def test_no_wind_follows_the_lines_and_photographs_every_planned_point(plan, calm_exact):
    r = calm_exact
    assert r.alerts == []
    track = r.line_tracking(plan)
    assert track["cross_track_rms_m"] < 0.05 and track["cross_track_max_m"] < 0.15
    assert track["altitude_rms_m"] < 0.05
    assert len(r.photos) == plan.photo_count and r.missed_triggers == []
    assert [p.index for p in r.photos] == [t.index for t in plan.triggers]
    assert [p.line_index for p in r.photos] == [t.line_index for t in plan.triggers]
    dt = 1.0 / RATE
    for ex, ph in zip(r.exposures, r.photos):
        assert 0.010 - dt <= ex.lag_s <= 0.020 + dt
        assert ex.exposure_time_s == ph.time_s
        # the trigger fires when the (here exact) navigation solution passes the point,
        # the exposure follows a shutter lag later
        speed = math.hypot(*ph.velocity_ned_m_s[:2])
        assert speed == pytest.approx(plan.speed_m_s, abs=0.1)
        assert ex.along_error_m == pytest.approx(speed * ex.lag_s, abs=speed * dt + 0.02)
        assert abs(ex.cross_track_m) < 0.25       # still settling after the transit's braking
        assert math.dist(ph.true_position_ned, ex.planned_ned) < 0.3


def test_logged_pose_is_the_pose_at_the_trigger(plan, windy_exact):
    """Exact sensors: the logged pose is the true pose of the trigger tick, i.e. the exposure
    pose minus what the lag added (velocity x lag, Euler rates x lag)."""
    r = windy_exact
    assert len(r.photos) == plan.photo_count and r.missed_triggers == []
    att_err, rate_lag = [], []
    for ex, ph in zip(r.exposures, r.photos):
        lag = ex.lag_s
        v = np.array(ph.velocity_ned_m_s)
        dp = np.array(ph.logged_position_ned) - np.array(ph.true_position_ned)
        assert np.allclose(dp, -v * lag, atol=0.01)
        phi, th, _ = ph.true_euler_rad
        p, q, rr = ph.body_rate_rad_s
        eta_dot = np.array([p + math.sin(phi) * math.tan(th) * q + math.cos(phi) * math.tan(th) * rr,
                            math.cos(phi) * q - math.sin(phi) * rr,
                            (math.sin(phi) * q + math.cos(phi) * rr) / math.cos(th)])
        de = np.array(ph.logged_euler_rad) - np.array(ph.true_euler_rad)
        de = (de + math.pi) % (2 * math.pi) - math.pi
        att_err.append(de)
        rate_lag.append(-eta_dot * lag)
    att_err, rate_lag = np.array(att_err), np.array(rate_lag)
    # first order in the lag: within 20 % of the rate-lag product (the rates change during 10-20 ms)
    assert np.sqrt(np.mean((att_err - rate_lag) ** 2)) < 0.2 * np.sqrt(np.mean(rate_lag ** 2))
    assert np.sqrt(np.mean(rate_lag ** 2)) > 1e-4    # the wind really moved the attitude


def test_zero_lag_exact_sensors_log_the_true_pose(tiny):
    r = fly(tiny, PAPER_WIND, EXACT, MissionConfig(trigger_lag_min_s=0.0, trigger_lag_max_s=0.0))
    assert len(r.photos) == tiny.photo_count == 6
    for ph in r.photos:
        assert ph.logged_position_ned == pytest.approx(ph.true_position_ned, abs=1e-9)
        assert ph.logged_euler_rad == pytest.approx(ph.true_euler_rad, abs=1e-9)


def test_default_sensors_put_the_gnss_error_into_the_logged_position(tiny):
    r = fly(tiny, CALM, SensorConfig(), MissionConfig(trigger_lag_min_s=0.0, trigger_lag_max_s=0.0))
    d = np.array([np.subtract(p.logged_position_ned, p.true_position_ned) for p in r.photos])
    horiz = np.hypot(d[:, 0], d[:, 1])
    assert 0.2 < np.sqrt(np.mean(horiz ** 2)) < 3.0          # σ = 1 m Gauss-Markov, correlated
    # the vehicle follows its navigation solution, so the truth is off the line by that error
    assert r.line_tracking(tiny)["cross_track_rms_m"] > 0.1
    assert len(r.photos) == tiny.photo_count


def test_same_seed_same_flight_other_seed_differs(tiny):
    a = fly(tiny, PAPER_WIND, seed=3)
    b = fly(tiny, PAPER_WIND, seed=3)
    c = fly(tiny, WindConfig(model="sines", speed_m_s=6.1, gust_m_s=5.6, seed=4), seed=4)
    assert a.photos == b.photos
    assert [p.true_position_ned for p in a.photos] != [p.true_position_ned for p in c.photos]


def test_improvement_definition():
    assert improvement_pct(2.0, 1.0) == pytest.approx(50.0)
    assert improvement_pct(1.0, 1.5) == pytest.approx(-50.0)
    assert improvement_pct(None, 1.0) is None and improvement_pct(0.0, 1.0) is None


def test_survey_config_refuses_bad_values():
    for kw in ({"altitude_m": -1}, {"front_overlap": 1.2}, {"mount": "tripod"}, {"compensation": "maybe"},
               {"rate_hz": 100}, {"trigger_lag_min_s": 0.03, "trigger_lag_max_s": 0.01},
               {"speed_m_s": 0}, {"check_points": 0}, {"turbulence": "hurricane"}, {"c": 5.0}):
        with pytest.raises(ValueError):
            SurveyConfig(**kw)


# --- the CLI end to end --------------------------------------------------------------------

PLAN_KEYS = {"gsd_cm", "photos", "lines", "trigger_distance_m", "line_spacing_m", "flight_time_s"}
RUN_KEYS = {"compensation", "dem_rmse_m", "dem_vertical_rmse_m", "photo_tilt_rms_deg",
            "footprint_shift_rms_m", "blur_px_p95", "gaps"}
SMALL = ["--area", "20x10", "--altitude", "40", "--check-points", "40", "--seed", "1"]


def gustguard(*args, timeout=600):
    return subprocess.run([sys.executable, "-m", "app.cli.main", *args], capture_output=True, text=True,
                          timeout=timeout)


@pytest.mark.slow
def test_cli_json_contract_both_runs():
    r = gustguard("survey", *SMALL, "--compensation", "both", "--pipeline", "direct", "--json")
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    assert PLAN_KEYS <= set(doc["plan"])
    assert doc["plan"]["photos"] == 6 and doc["plan"]["lines"] == 2
    assert doc["plan"]["trigger_distance_m"] == pytest.approx(10.0)
    assert doc["plan"]["line_spacing_m"] == pytest.approx(21.0)
    assert [run["compensation"] for run in doc["runs"]] == [False, True]
    for run in doc["runs"]:
        assert RUN_KEYS <= set(run)
        assert run["photos"] == 6 and run["missed_triggers"] == 0 and run["gaps"] == 0
        assert run["lost_control"] is False and run["cross_track_max_m"] < 5
        assert 0 < run["dem_rmse_m"] < 5 and run["dem_vertical_rmse_m"] <= run["dem_rmse_m"]
        assert run["photo_tilt_rms_deg"] > 0 and run["blur_px_p95"] > 0
        bd = run["dem_breakdown"]
        assert bd["as_logged"]["dem_rmse_m"] == run["dem_rmse_m"]
        assert bd["true_pose"]["dem_rmse_m"] < bd["true_position"]["dem_rmse_m"]
    off, on = doc["runs"][0]["dem_vertical_rmse_m"], doc["runs"][1]["dem_vertical_rmse_m"]
    assert doc["improvement_pct"] == pytest.approx(100 * (off - on) / off)
    # the two processes of 'both' give what one process gives
    seq = run_survey(SurveyConfig(area_north_m=20, area_east_m=10, altitude_m=40, check_points=40, seed=1,
                                  compensation="on", parallel=False, pipeline="direct"))
    assert seq["runs"][0]["dem_vertical_rmse_m"] == on
    assert seq["improvement_pct"] is None


@pytest.mark.slow
def test_cli_table_and_plan_only():
    r = gustguard("survey", "--plan-only")
    assert r.returncode == 0, r.stderr
    assert "189 photos on 9 lines" in r.stdout and "GSD 2.19 cm" in r.stdout


@pytest.mark.parametrize("args", [
    ["--altitude", "-5"], ["--overlap", "75"], ["--overlap", "120/65"], ["--area", "0x100"],
    ["--mount", "tripod"], ["--compensation", "maybe"], ["--speed", "0"], ["--rate", "100"],
    ["--trigger-lag-ms", "30-10"], ["--exposure-s", "abc"], ["--wind-speed", "-1"], ["--c", "3"],
    ["--image-width-px", "0"], ["--nav-sigma", "-1"],
])
def test_cli_invalid_options_one_line_reason(args, capsys):
    from app.cli.main import main
    try:
        rc = main(["survey", *args, "--plan-only", "--json"])
    except SystemExit as exc:      # argparse's refusals
        rc = exc.code
    out, err = capsys.readouterr()
    assert rc != 0
    assert out == ""
    assert len(err.strip().splitlines()) == 1, err
