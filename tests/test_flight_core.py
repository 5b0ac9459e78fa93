"""The closed loop: hover, the motor-lag input model, bumpless switching, faults."""
import math

import pytest

from app.control.firmware import FlightController, Setpoint
from app.control.params import default_gains, updated_gains
from app.headless.fly import FlyConfig
from app.vehicles.sim_vehicle import SimVehicle


def vehicle(h=30.0, comp=True, observer_input="lagged", **fly):
    cfg = FlyConfig(h=h, **fly)
    gains = updated_gains(default_gains(), {"obs_h": h, "comp_en": float(comp)})
    fc = FlightController(gains=gains, observer_input=observer_input)
    fc.setpoint = Setpoint(position_ned_m=(0.0, 0.0, -10.0))
    return SimVehicle(cfg.sim_config(), fc)


def fly(v, seconds):
    worst_tilt = 0.0
    for _ in range(int(seconds * 1000)):
        v.tick()
        r, p, _ = v.sim.truth.euler_rad
        worst_tilt = max(worst_tilt, abs(r), abs(p))
    return math.degrees(worst_tilt)


@pytest.mark.parametrize("comp", [True, False])
def test_hover_holds_in_calm_air(comp):
    v = vehicle(comp=comp, wind_speed_m_s=0.0, gust_m_s=0.0, turbulence="constant")
    fly(v, 5.0)
    tilt = fly(v, 5.0)
    m = v.measurement
    assert math.hypot(m.pos_n_m, m.pos_e_m) < 0.3  # holds the navigation solution at the hover point
    assert abs(m.pos_d_m + 10.0) < 0.3
    assert tilt < 3.0


def test_raw_command_destabilises_compensation_at_high_h_and_the_lag_model_does_not():
    raw = fly(vehicle(h=30.0, observer_input="raw"), 8.0)
    lagged = fly(vehicle(h=30.0, observer_input="lagged"), 8.0)
    assert raw > 20.0  # a violent limit cycle, the vehicle is not flying level
    assert lagged < 12.0


def test_lag_model_keeps_the_loop_stable_up_to_h_60():
    assert fly(vehicle(h=60.0), 8.0) < 12.0


def test_switching_compensation_in_flight_is_bumpless():
    v = vehicle(comp=False)
    fly(v, 6.0)  # PID integrator settled against the wind
    for enable in (True, False):
        before = v.fc.attitude.u
        v.fc.set_gains(updated_gains(v.fc.gains, {"comp_en": float(enable)}))
        v.tick()
        after = v.fc.attitude.u
        jump = max(abs(a - b) for a, b in zip(before, after))
        assert jump < 1.0, f"u jumped by {jump:.2f} rad/s² switching compensation {'on' if enable else 'off'}"
        fly(v, 2.0)
    assert v.fc.compensation is False


def test_nan_from_a_sensor_falls_back_to_the_baseline_and_recovers():
    v = vehicle(comp=True)
    fly(v, 3.0)
    good = v.sim.measure
    v.sim.measure = lambda: good()._replace(roll_rad=float("nan"))
    for _ in range(50):
        v.tick()
    v.sim.measure = good
    tilt = fly(v, 3.0)
    assert not v.fc.compensation  # fell back to the PID baseline
    assert any("non-finite" in a for a in v.alert_texts())
    assert all(math.isfinite(x) for x in v.fc.estimate)
    assert tilt < 12.0  # and kept flying


def test_diverging_observer_is_reset_and_compensation_dropped():
    v = vehicle(comp=True)
    fly(v, 2.0)
    v.fc.observers[0].estimate = 1e6  # an estimate no physical disturbance can produce
    v.tick()
    assert not v.fc.compensation
    assert any("observer diverged" in a for a in v.alert_texts())
    assert abs(v.fc.estimate[0]) < 1e3
