"""One survey reference for every path: ``app.survey.segment_profile`` gives the trapezoidal profile,
and the segment's setpoint, the per-tick batch flight, the compiled batch flight and the live mission
all fly exactly its numbers.

The segments include what only some of the old copies handled: times before a segment's start
(tau <= 0), zero-length segments (the live mission's approach when the vehicle already holds at the
first run-in point) and short moves that never reach the survey speed (triangular profile).
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from sim.simulator import SimConfig

from app.control.firmware import FlightController
from app.survey.live_mission import LiveMission
from app.survey.mission import _segment, build_trajectory, fly_mission
from app.survey.config import SurveyConfig
from app.survey.segment_profile import trapezoid
from app.vehicles.sim_vehicle import SimVehicle

SPEED_M_S, ACCEL_M_S2 = 5.0, 1.0
# (name, end point from (0, 0, -30)): cruise reached, never reached, zero length
SEGMENTS = {
    "cruise": (40.0, 10.0, -32.0),
    "short": (3.0, 1.0, -30.0),
    "zero": (0.0, 0.0, -30.0),
}


def textbook_profile(tau, T, L, a, v, ta):
    """The rest-to-rest trapezoid written from its definition (the test's own reference)."""
    if tau <= 0.0:
        return 0.0, 0.0
    if tau >= T:
        return L, 0.0
    if tau < ta:
        return 0.5 * a * tau * tau, a * tau
    if tau > T - ta:
        r = T - tau
        return L - 0.5 * a * r * r, a * r
    return 0.5 * v * ta + v * (tau - ta), v


def _times(seg):
    T, ta = seg.duration_s, seg.t_acc_s
    edges = [-1.0, -1e-12, 0.0, 1e-12, ta, T - ta, T, T + 1e-9, T + 2.0]
    return sorted(seg.t0_s + t for t in edges + list(np.linspace(-0.5, T + 0.5, 401)))


@pytest.mark.parametrize("name", sorted(SEGMENTS))
@pytest.mark.parametrize("dyaw", [0.0, 2.5, -math.pi])
def test_every_caller_of_a_segment_gets_the_kernels_numbers_to_the_bit(name, dyaw):
    seg = _segment("transit", 0, 3.0, (0.0, 0.0, -30.0), SEGMENTS[name], SPEED_M_S, ACCEL_M_S2, 3.0, dyaw)
    T, L, a, v, ta = seg.duration_s, seg.length_m, seg.accel_m_s2, seg.v_peak_m_s, seg.t_acc_s
    for t in _times(seg):
        tau = t - seg.t0_s
        want = textbook_profile(tau, T, L, a, v, ta)
        assert trapezoid(tau, T, L, a, v, ta) == want
        assert seg.profile(t) == want
        pn, pe, pd, vn, ve, vd, yaw, s = seg.reference(t)
        assert s == want[0]
        assert seg.setpoint(t) == ((pn, pe, pd), (vn, ve, vd), yaw)
        u, p0 = seg.unit_ned, seg.start_ned
        assert (pn, pe, pd) == tuple(p0[i] + want[0] * u[i] for i in range(3))
        assert (vn, ve, vd) == tuple(want[1] * u[i] for i in range(3))
        if dyaw == 0.0:
            assert yaw == 3.0  # as given, not re-wrapped
        else:
            assert -math.pi <= yaw < math.pi
            frac = want[0] / L if L > 0 else 1.0
            assert abs(math.remainder(yaw - (3.0 + dyaw * frac), 2 * math.pi)) < 1e-12


@pytest.mark.parametrize("name", sorted(SEGMENTS))
def test_the_profile_is_a_rest_to_rest_move_of_the_segments_length(name):
    seg = _segment("transit", 0, 0.0, (0.0, 0.0, -30.0), SEGMENTS[name], SPEED_M_S, ACCEL_M_S2, 0.0, 0.0)
    ts = _times(seg)
    prof = np.array([seg.profile(t) for t in ts])
    assert prof[0].tolist() == [0.0, 0.0] and prof[-1].tolist() == [seg.length_m, 0.0]
    assert np.all(np.diff(prof[:, 0]) >= 0.0) and np.all(prof[:, 1] >= 0.0)
    assert prof[:, 1].max() <= SPEED_M_S
    # the speed is the distance's slope, the acceleration never beyond accel_m_s2
    dense = np.linspace(0.0, seg.duration_s, 2001)
    if seg.duration_s > 0:
        s = np.array([seg.profile(t)[0] for t in dense])
        v = np.array([seg.profile(t)[1] for t in dense])
        np.testing.assert_allclose(np.gradient(s, dense), v, atol=2e-2)
        assert np.all(np.abs(np.diff(v)) <= ACCEL_M_S2 * (dense[1] - dense[0]) * (1 + 1e-9))
    if name == "short":
        assert 0.0 < prof[:, 1].max() < SPEED_M_S  # triangular: never at the survey speed
    if name == "cruise":
        assert prof[:, 1].max() == SPEED_M_S


def _live_setpoints(mission, vehicle, n_ticks):
    rows = []
    for _ in range(n_ticks):
        mission.tick(vehicle)
        sp = vehicle.fc.setpoint
        rows.append((*sp.position_ned_m, *sp.velocity_ned_m_s, sp.yaw_rad, mission._si))
    return np.array(rows)


@pytest.mark.parametrize("offset_m, end_action", [
    (0.0, "hold"),     # the vehicle already holds at the first run-in point: a zero-length approach
    (2.0, "return"),   # a short approach (never at survey speed), and the move back at the end
])
def test_live_and_batch_flights_fly_the_same_reference_to_the_bit(offset_m, end_action):
    config = SurveyConfig(altitude_m=30.0, area_north_m=20.0, area_east_m=10.0, pipeline="direct")
    plan = config.plan()
    run_in = build_trajectory(plan, config.mission()).start_ned  # the first run-in point
    start = (run_in[0] - offset_m, run_in[1] + offset_m, run_in[2])
    live = LiveMission(config, plan, end_action, start, 1.0, 1e-3)
    traj = live.trajectory
    assert traj.segments[0].length_m == pytest.approx(math.sqrt(2) * offset_m)
    mission = dataclasses.replace(live.mission_config, track_hz=1000.0)  # the batch track: every tick
    sim_config = SimConfig(rate_hz=1000.0, start_position_ned_m=start, seed=1)
    batch = [fly_mission(plan, SimVehicle(sim_config, FlightController()), mission, traj, per_tick=per_tick)
             for per_tick in (True, False)]
    n = batch[0].ticks
    assert n == batch[1].ticks and n * 1e-3 > traj.end_s
    got = _live_setpoints(live, SimVehicle(sim_config, FlightController()), n)
    for result in batch:  # setpoint position and segment index, every tick
        np.testing.assert_array_equal(result.track[:, 16:20], got[:, [0, 1, 2, 7]])
    # and the trajectory's own setpoint at those ticks (velocity and yaw too)
    for k in range(0, n, 7):
        t = k * 1e-3
        pos, vel, yaw = traj.setpoint(t)
        assert (*pos, *vel, yaw) == tuple(got[k, :7]), t
    # the reference went through every segment, short and zero-length ones included, and ends at rest
    assert set(got[:, 7].astype(int).tolist()) == set(range(len(traj.segments)))
    assert got[-1, 3:6].tolist() == [0.0, 0.0, 0.0]
