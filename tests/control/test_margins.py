"""Stability margins: a textbook loop against the hand calculation, the observer's linearisation,
and the predicted delay margin and motor-lag limit against the simulated onset of instability."""
import math

import numpy as np
import pytest
from sim.plant_mismatch import PlantMismatch
from sim.simulator import SimConfig
from sim.wind import WindConfig

from app.control.firmware import FlightController, Setpoint
from app.control.margins import AxisLoop, axis_margins, dhgo_limit_c, loop_margins
from app.control.params import DEFAULT_OBSERVER, default_gains, updated_gains
from app.vehicles.sim_vehicle import SimVehicle

CALM = WindConfig(model="constant", speed_m_s=0.0, gust_m_s=0.0)
J_RATIO = 0.0155 / 0.015  # the controller's roll inertia over the simulator's


def test_integrator_with_delay_matches_the_hand_calculation():
    # L = K e^(−sT)/s: |L| = 1 at ω = K, PM = 90° − KT, delay margin π/(2K) − T,
    # phase crossover at ω = π/(2T) where GM = π/(2KT); S − T = (s − K)/(s + K) has |·| = 1 → α = 2
    k, t = 10.0, 0.02
    m = loop_margins(lambda w: k * np.exp(-1j * w * t) / (1j * w), integrators=1)
    assert m.stable
    assert m.crossover_rad_s == pytest.approx(k, rel=1e-3)
    assert m.phase_margin_deg == pytest.approx(90.0 - math.degrees(k * t), abs=0.05)
    assert m.loop_delay_margin_s == pytest.approx(math.pi / (2 * k) - t, rel=1e-3)
    assert m.gain_margin_db == pytest.approx(20 * math.log10(math.pi / (2 * k * t)), abs=0.02)
    plain = loop_margins(lambda w: k / (1j * w), integrators=1)
    assert plain.disk_alpha == pytest.approx(2.0, rel=1e-6) and plain.disk_gain_margin_db is None
    assert plain.disk_phase_margin_deg == pytest.approx(90.0, abs=1e-3)
    assert plain.gain_margin_db is None  # the phase never reaches −180°


@pytest.mark.parametrize("k,stable", [(2.0, True), (5.9, True), (6.1, False), (20.0, False)])
def test_third_order_loop_gain_margin_and_stability(k, stable):
    # L = K/(s(s+1)(s+2)): phase −180° at ω = √2 where |L| = K/6, so unstable for K > 6 (Routh)
    m = loop_margins(lambda w: k / ((1j * w) * (1j * w + 1) * (1j * w + 2)), integrators=1)
    assert m.stable is stable
    if stable:
        assert m.gain_margin_db == pytest.approx(20 * math.log10(6.0 / k), abs=0.02)
        wc = m.crossover_rad_s  # |L(jω_c)| = 1 and PM = 180° + ∠L there, by hand from ω_c
        assert k / (wc * math.hypot(wc, 1) * math.hypot(wc, 2)) == pytest.approx(1.0, rel=1e-3)
        pm = 180.0 - 90.0 - math.degrees(math.atan(wc) + math.atan(wc / 2))
        assert m.phase_margin_deg == pytest.approx(pm, abs=0.05)


def test_with_an_exact_model_the_observer_drops_out_of_the_loop():
    # DESIGN's disturbance-observer structure: the observer only acts on model error
    base = dict(kp=6.0, kd=20.0, ki=30.0, plant_gain=1.0, plant_motor_tau_s=0.02, model_motor_tau_s=0.02,
                observer_input_delay_s=0.0)
    pd = loop_margins(lambda w: 20.0 * (1j * w + 6.0) / ((1j * w) ** 2 * (0.02j * w + 1)), integrators=2)
    for obs in ("dhgo", "eso", "dhgo-lag"):
        m = axis_margins(AxisLoop(compensation=True, observer=obs, **base))
        assert m.phase_margin_deg == pytest.approx(pd.phase_margin_deg, abs=0.05), obs
        assert m.crossover_rad_s == pytest.approx(pd.crossover_rad_s, rel=1e-3), obs
    pid = axis_margins(AxisLoop(compensation=False, **base))
    assert pid.phase_margin_deg < pd.phase_margin_deg  # the integral costs phase


def test_the_describing_function_predicts_the_dhgo_limit_the_measurements_show():
    # DESIGN: c = 1.5 holds and c = 2 diverges at h = 30; DESIGN's ‖e_o‖ ≈ 2h|e₁| says c = 1
    assert 1.5 < dhgo_limit_c(30.0) < 2.5
    assert dhgo_limit_c(30.0, "design") == 1.0
    over = axis_margins(AxisLoop(6.0, 20.0, 30.0, True, "dhgo", c=2.5, plant_gain=J_RATIO))
    assert not over.stable


def test_slower_motors_eat_the_compensated_loops_margin_but_not_the_learnt_lag_one():
    def loop(obs, tau_s):
        return axis_margins(AxisLoop(6.0, 20.0, 30.0, True, obs, plant_gain=J_RATIO, plant_motor_tau_s=tau_s))
    nominal, slow = loop("dhgo", 0.022), loop("dhgo", 0.05)
    assert nominal.stable and not slow.stable
    assert 0.022 < nominal.motor_lag_limit_s < 0.05
    learnt = loop("dhgo-lag", 0.05)
    assert learnt.stable and learnt.delay_margin_s > 0.0


def _worst_roll_error_deg(observer: str, compensation: bool, plant: PlantMismatch, seconds: float = 4.0,
                          gains: dict | None = None, learnt_lag_s: float | None = None) -> float:
    """Hover in calm air after a roll-rate kick; the worst roll tracking error in the last second.
    ``learnt_lag_s``: the lag-learning DHGO starts with this lag learnt (as after its first minutes)."""
    g = updated_gains(default_gains(), {**(gains or {}), "comp_en": float(compensation)})
    fc = FlightController(gains=g, observer=observer)
    if learnt_lag_s is not None:
        for axis in range(3):
            fc.observers[axis].tau_hat_s = learnt_lag_s
    fc.setpoint = Setpoint(position_ned_m=(0.0, 0.0, -10.0))
    vehicle = SimVehicle(SimConfig(wind=CALM, plant=plant, start_position_ned_m=(0.0, 0.0, -10.0)), fc)
    vehicle.sim.state[10] = 0.3  # rad/s
    n = int(seconds * 1000)
    worst = 0.0
    for k in range(n):
        vehicle.tick()
        if k >= n - 1000:
            worst = max(worst, abs(fc.attitude.error_rad[0]))
    return math.degrees(worst)


PAPER = {"obs_h": 30.0, "obs_c": 1.0, "rate_kd": 20.0}  # the paper's DHGO at the gains it was flown with


@pytest.mark.parametrize("observer,compensation,kind,gains", [
    ("dhgo", False, "delay", {}),  # the PID baseline at the default gains
    ("dhgo", True, "delay", PAPER),  # the paper's DHGO: a few ms of unmodelled delay
    ("dhgo", True, "lag", PAPER),  # ... and slower motors than it assumes
    ("eso", True, "delay", {}),
    (DEFAULT_OBSERVER, True, "delay", {}),  # the default compensation
    (DEFAULT_OBSERVER, True, "lag", {}),
])
def test_predicted_margin_matches_the_simulated_onset_of_instability_within_20_percent(observer, compensation, kind,
                                                                                       gains):
    g = updated_gains(default_gains(), gains)
    m = axis_margins(AxisLoop(g["att_kp"], g["rate_kd"], g["rate_ki"], compensation, observer,
                              h=g["obs_h"], c=g["obs_c"], plant_gain=J_RATIO, plant_motor_tau_s=0.022))
    predicted = m.delay_margin_s if kind == "delay" else m.motor_lag_limit_s
    assert predicted is not None and predicted > 0

    def plant(factor):
        if kind == "delay":
            return PlantMismatch(sensor_delay_s=factor * predicted)
        return PlantMismatch(motor_tau_s=factor * predicted)

    def learnt(factor):  # the lag-learning DHGO's margins are computed with the airframe's lag learnt
        if observer != "dhgo-lag" or not compensation:
            return None
        return 0.022 if kind == "delay" else factor * predicted

    # 20 % inside: still flies; 20 % beyond: it oscillates
    assert _worst_roll_error_deg(observer, compensation, plant(0.8), gains=gains, learnt_lag_s=learnt(0.8)) < 2.0
    assert _worst_roll_error_deg(observer, compensation, plant(1.2), gains=gains, learnt_lag_s=learnt(1.2)) > 5.0


def test_the_coarse_scan_grid_finds_the_same_limits_as_the_full_grid(monkeypatch):
    import app.control.margins as margins

    loops = [AxisLoop(6.0, 20.0, 30.0, comp, obs, plant_gain=J_RATIO, plant_motor_tau_s=0.022)
             for comp, obs in ((False, "dhgo"), (True, "dhgo"), (True, "eso"))]
    coarse = [axis_margins(lp) for lp in loops]
    monkeypatch.setattr(margins, "SCAN_DECIMATION", 1)
    for lp, m in zip(loops, coarse):
        full = axis_margins(lp)
        assert m.delay_margin_s == pytest.approx(full.delay_margin_s, rel=0.01)
        assert m.motor_lag_limit_s == pytest.approx(full.motor_lag_limit_s, rel=0.01)
