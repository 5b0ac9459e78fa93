"""The ground-side wind estimate for a stock vehicle (``app/vehicles/mavlink_link/ground_wind.py``):
right in constant wind at several speeds and bearings when fed what a stock autopilot streams
(its measured attitude and navigation velocity at 30 Hz, flying its own PID loop in the simulator);
its validity flag refuses hard acceleration, a tilt at the limit, a motor at its end stop, the ground
and a gap; and through ``MavlinkSource`` on real UDP it is what a stock ArduPilot-flavoured
``gustguard vehicle`` (no GG_ parameters, no WIND_COV) shows as ``wind_estimate`` with origin "ground"."""
from __future__ import annotations

import math

import numpy as np
import pytest
from sim.simulator import SimConfig
from sim.wind import WindConfig

from app.control.firmware import Setpoint
from app.control.nominal import GRAVITY_M_S2
from app.control.params import updated_gains
from app.flight_options import FlightOptions
from app.vehicles.mavlink_link.ground_wind import (GROUND_WIND_MAX_TILT_DEG, GROUND_WIND_SETTLE_S,
                                                   GROUND_WIND_TAU_S, GroundWindEstimator)
from app.vehicles.mavlink_link.source import MavlinkSource
from app.vehicles.mavlink_vehicle.config import VehicleConfig
from app.vehicles.mavlink_vehicle.vehicle import MavlinkVehicle
from app.vehicles.sim_vehicle import SimVehicle
from tests.support.mavlink_support import free_udp_port, poll

TELEMETRY_HZ = 30.0
PHYSICS_HZ = 500.0  # the lowest rate the loop supports: half the CPU of 1 kHz, the same hover
SPEED_TOL, BEARING_TOL_DEG = 0.15, 15.0  # the aim of the brief; measured figures: bench/bench_wind_estimate.py


def _bearing_error_deg(est_from: float, true_from: float) -> float:
    return (est_from - true_from + 180.0) % 360.0 - 180.0


def _stock_flight(speed_m_s: float, from_deg: float, duration_s: float, seed: int = 0):
    """A PID-baseline hover (a stock autopilot's loop) in constant wind; the ground-side estimate fed
    its telemetry at 30 Hz. Returns [(t, WindEstimate | None)]."""
    opts = FlightOptions(wind_speed_m_s=speed_m_s, gust_m_s=0.0, wind_from_deg=from_deg, turbulence="constant",
                         seed=seed, compensation="off")
    fc = opts.flight_controller(False)
    fc.set_gains(updated_gains(fc.gains, {"comp_pos": 0.0}))
    fc.setpoint = Setpoint(position_ned_m=(0.0, 0.0, -10.0))
    veh = SimVehicle(SimConfig(wind=opts.wind(), rate_hz=PHYSICS_HZ, start_position_ned_m=(0.0, 0.0, -10.0), seed=seed),
                     fc)
    est = GroundWindEstimator()
    every = int(round(PHYSICS_HZ / TELEMETRY_HZ))
    out = []
    for k in range(int(round(duration_s * PHYSICS_HZ))):
        m = veh.sim.measure()
        cmd = fc.update(m, veh.dt_s)
        veh.sim.step(cmd)
        if k % every == 0:
            w = est.update(m.t_s, (m.roll_rad, m.pitch_rad, m.yaw_rad), (m.vel_n_m_s, m.vel_e_m_s, m.vel_d_m_s),
                           motor_thrust_n=tuple(cmd))
            out.append((m.t_s, w))
    return out


@pytest.mark.parametrize(("speed", "from_deg"), [(6.0, 135.0), (8.0, 250.0), (12.0, 45.0)])
def test_constant_wind_is_read_within_the_tolerance_after_15_s(speed, from_deg):
    samples = _stock_flight(speed, from_deg, 18.0)
    at_15 = next(w for t, w in samples if t >= 15.0)
    assert at_15 is not None and at_15.valid
    assert abs(at_15.speed_m_s - speed) < SPEED_TOL * speed, at_15
    assert abs(_bearing_error_deg(at_15.from_deg, from_deg)) < BEARING_TOL_DEG, at_15
    late = [w for t, w in samples if t >= 15.0]  # 15-18 s
    assert all(w.valid for w in late)
    mean_speed = np.mean([w.speed_m_s for w in late])
    mean_from = math.degrees(math.atan2(-np.mean([w.east_m_s for w in late]), -np.mean([w.north_m_s for w in late])))
    assert abs(mean_speed - speed) < 0.10 * speed, mean_speed
    assert abs(_bearing_error_deg(mean_from, from_deg)) < 10.0, mean_from
    # not valid before it has settled, whatever it reads then
    assert not any(w is not None and w.valid for t, w in samples if t < GROUND_WIND_SETTLE_S - 0.1)


def _hover_samples(est, t0, n, eta=(0.0, 0.0, 0.3), vel=(0.0, 0.0, 0.0), accel=(0.0, 0.0, 0.0), **kw):
    """n samples at 30 Hz of a vehicle at this attitude, velocity and constant acceleration."""
    dt = 1.0 / TELEMETRY_HZ
    w = None
    for i in range(n):
        v = tuple(vel[j] + accel[j] * i * dt for j in range(3))
        w = est.update(t0 + i * dt, eta, v, **kw)
    return w


def _tilt_for(accel_n_m_s2: float) -> tuple[float, float, float]:
    """The level-yaw attitude whose thrust gives this northward specific force (pitch nose-down)."""
    return (0.0, -math.atan2(accel_n_m_s2, GRAVITY_M_S2), 0.0)


def test_still_air_reads_calm_and_a_hard_acceleration_is_not_taken_for_wind():
    est = GroundWindEstimator()
    w = _hover_samples(est, 0.0, int(10 * TELEMETRY_HZ))
    assert w.valid and w.speed_m_s < 0.05
    # accelerating north at 3 m/s², tilted for it: not valid within a second, nor for one time constant after
    w = _hover_samples(est, 10.0, int(1 * TELEMETRY_HZ), eta=_tilt_for(3.0), accel=(3.0, 0.0, 0.0))
    assert not w.valid and est.accel_h_m_s2 > 2.0
    w = _hover_samples(est, 11.0, int(GROUND_WIND_TAU_S * TELEMETRY_HZ) - 3, vel=(3.0, 0.0, 0.0))
    assert not w.valid  # steady again, but the reading still holds the manoeuvre
    w = _hover_samples(est, 11.0 + GROUND_WIND_TAU_S, int(3 * GROUND_WIND_TAU_S * TELEMETRY_HZ), vel=(3.0, 0.0, 0.0))
    assert w.valid  # level at a steady 3 m/s: no air force, so moving with the air: a 3 m/s wind from the south
    assert w.speed_m_s == pytest.approx(3.0, abs=0.2) and abs(_bearing_error_deg(w.from_deg, 180.0)) < 2.0
    # the same tilt held at constant ground speed: a steady push, which only a wind explains
    est = GroundWindEstimator()
    w = _hover_samples(est, 0.0, int(12 * TELEMETRY_HZ), eta=_tilt_for(1.0))
    assert w.valid and w.speed_m_s > 3.0
    assert abs(_bearing_error_deg(w.from_deg, 0.0)) < 1.0  # leaning north into it: it blows from the north


def test_a_tilt_at_the_limit_or_a_motor_at_its_end_stop_is_not_valid():
    est = GroundWindEstimator()
    steep = (0.0, -math.radians(GROUND_WIND_MAX_TILT_DEG + 2.0), 0.0)
    assert not _hover_samples(est, 0.0, int(12 * TELEMETRY_HZ), eta=steep).valid
    est = GroundWindEstimator()
    assert _hover_samples(est, 0.0, int(12 * TELEMETRY_HZ), motor_thrust_n=(3.6, 3.6, 3.6, 3.6)).valid
    assert not _hover_samples(est, 12.0, 3, motor_thrust_n=(7.5, 3.6, 3.6, 0.5)).valid  # one motor at full thrust
    assert not _hover_samples(est, 12.1, 3, motor_thrust_n=(3.6, 0.0, 3.6, 3.6)).valid  # one stopped


def test_the_ground_a_gap_or_a_nan_restart_it():
    est = GroundWindEstimator()
    assert _hover_samples(est, 0.0, int(10 * TELEMETRY_HZ)).valid
    assert _hover_samples(est, 10.0, 3, in_air=False) is None and est.estimate is None  # landed: no reading
    w = _hover_samples(est, 10.2, int(4 * TELEMETRY_HZ))
    assert not w.valid  # in the air again: settling anew
    w = _hover_samples(est, 14.5, int(5 * TELEMETRY_HZ))
    assert w.valid  # 8 s after the restart
    w = _hover_samples(est, 21.0, int(2 * TELEMETRY_HZ))  # 1.9 s without telemetry before this
    assert not w.valid
    assert est.update(30.0, (math.nan, 0.0, 0.0), (0.0, 0.0, 0.0)) is None and est.estimate is None


@pytest.mark.slow
def test_a_stock_vehicle_over_mavlink_gets_the_ground_side_estimate():
    """``gustguard vehicle --stock --autopilot ardupilot`` (in process; no GG_ parameters, no WIND_COV)
    hovering in constant wind, read by ``MavlinkSource`` over real UDP on loopback."""
    speed, from_deg = 8.0, 250.0
    port = free_udp_port()
    src = MavlinkSource(f"udpin:127.0.0.1:{port}")
    vehicle = MavlinkVehicle(VehicleConfig(
        connection=f"udpout:127.0.0.1:{port}", autopilot="ardupilot", stock=True, start="hover", prearm_delay_s=0.0,
        seed=4, wind=WindConfig(model="constant", speed_m_s=speed, gust_m_s=0.0, from_deg=from_deg)))
    src.start()
    vehicle.start()
    try:
        assert src.wait_connected(30.0)
        assert poll(lambda: src.snapshot().link["gustguard_onboard"] is False, 15.0)

        def settled():
            s = src.snapshot()
            w = s.wind_estimate
            # 15 s of the vehicle's own (simulated) time in the air
            return w is not None and w.bearing_valid and s.t_s >= 15.0 and s
        s = poll(settled, 90.0, 0.1)
        assert s, f"no valid ground-side estimate: {src.snapshot().wind_estimate}, t {src.snapshot().t_s}"
        readings, t_end = [], s.t_s + 3.0  # the mean of 3 s of readings (one wanders by several %)
        while s.t_s < t_end:
            w = s.wind_estimate
            assert w.bearing_valid and w.origin == "ground", w
            # a hover cannot separate drag and wind: the speed is not trusted (here the airframe is the
            # nominal one, so the reading is right, but the dashboard cannot know that)
            assert not w.valid and w.calibrated is False and w.calibration == "bearing only; speed not yet calibrated"
            readings.append(s.wind_estimate)
            s = poll(lambda: src.snapshot().t_s > s.t_s + 0.1 and src.snapshot(), 10.0)
        north = np.mean([-w.speed_m_s * math.cos(math.radians(w.from_deg)) for w in readings])
        east = np.mean([-w.speed_m_s * math.sin(math.radians(w.from_deg)) for w in readings])
        assert abs(math.hypot(north, east) - speed) < SPEED_TOL * speed, readings
        assert abs(_bearing_error_deg(math.degrees(math.atan2(-east, -north)), from_deg)) < BEARING_TOL_DEG, readings
        api = s.to_api()
        assert api["wind_estimate"]["origin"] == "ground" and api["vehicle_wind"] is None  # the stock one sends none
        assert "WIND_COV" not in src.msg
    finally:
        vehicle.stop()
        src.stop()
