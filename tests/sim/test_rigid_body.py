"""The plant on its own: gravity, hover equilibrium, torque response, drag and wind torque."""
import math

import numpy as np
import pytest

from sim.airframe import GRAVITY_M_S2, Airframe
from sim.simulator import SimConfig, Simulator
from sim.sensors import SensorConfig
from sim.wind import WindConfig

CALM = WindConfig(model="constant", speed_m_s=0.0, gust_m_s=0.0)


def make(wind=CALM, **airframe):
    return Simulator(SimConfig(airframe=Airframe(**airframe), wind=wind, sensors=SensorConfig()))


def test_free_fall_accelerates_at_g():
    sim = make(drag_lin_z_n_per_m_s=0.0, drag_quad_z_n_per_m2_s2=0.0)
    sim.motor_thrust_n[:] = 0.0
    for _ in range(1000):
        sim.step((0.0, 0.0, 0.0, 0.0))
    assert sim.state[5] == pytest.approx(GRAVITY_M_S2 * 1.0, rel=1e-3)  # v_d after 1 s


def test_hover_thrust_holds_still_and_keeps_unit_quaternion():
    sim = make()
    hover = sim.config.airframe.hover_thrust_per_motor_n
    for _ in range(2000):
        sim.step((hover,) * 4)
    assert np.linalg.norm(sim.state[3:6]) < 1e-9
    assert np.linalg.norm(sim.state[6:10]) == pytest.approx(1.0, abs=1e-12)


def test_roll_torque_gives_the_expected_angular_acceleration():
    sim = make()
    af = sim.config.airframe
    hover = af.hover_thrust_per_motor_n
    dt = 0.5  # N of differential thrust: motors 1 and 2 (left side, y < 0) up, 0 and 3 down
    cmd = (hover - dt, hover + dt, hover + dt, hover - dt)
    sim.motor_thrust_n[:] = cmd  # motors already there: no lag in this test
    sim.step(cmd)
    tau_x = sim.truth.rotor_torque_n_m[0]
    assert tau_x == pytest.approx(af.arm_m / math.sqrt(2) * 4 * dt, rel=1e-3)
    assert sim.truth.euler_accel_rad_s2[0] == pytest.approx(tau_x / af.inertia_xx_kg_m2, rel=0.02)
    assert sim.state[10] > 0  # rolls right


def test_motor_lag_is_first_order():
    sim = make()
    af = sim.config.airframe
    start = af.hover_thrust_per_motor_n
    steps = int(round(af.motor_tau_s * sim.config.rate_hz))
    for _ in range(steps):
        sim.step((start + 1.0,) * 4)
    assert sim.motor_thrust_n[0] - start == pytest.approx(1.0 - math.exp(-1.0), rel=0.02)


def test_thrust_limits_clip_the_command():
    sim = make()
    for _ in range(500):
        sim.step((100.0, -5.0, float("nan"), 3.0))
    af = sim.config.airframe
    assert sim.motor_thrust_n[0] == pytest.approx(af.motor_thrust_max_n, rel=1e-6)
    assert sim.motor_thrust_n[1] == pytest.approx(af.motor_thrust_min_n, abs=1e-6)
    assert sim.motor_thrust_n[2] == pytest.approx(af.motor_thrust_min_n, abs=1e-6)  # NaN = idle


def test_wind_pushes_downwind_and_pitches_the_nose_up():
    wind = WindConfig(model="constant", speed_m_s=6.0, gust_m_s=0.0, from_deg=0.0)  # blows toward the south
    sim = make(wind=wind)
    hover = sim.config.airframe.hover_thrust_per_motor_n
    for _ in range(100):
        sim.step((hover,) * 4)
    assert sim.state[3] < 0  # accelerating south
    assert sim.truth.euler_accel_rad_s2[1] > 0  # relative wind from the nose → nose-up moment
