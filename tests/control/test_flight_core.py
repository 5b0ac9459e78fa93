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


# -- the gains' one owner: FlightController.set_gains writes every copy, gains reads the switches back --
def test_the_gains_in_force_are_the_controllers_a_fault_turns_its_switches_off_in_them():
    v = vehicle(comp=True)
    fc = v.fc
    fc.set_gains(updated_gains(fc.gains, {"comp_pos": 1.0}))
    fly(v, 1.0)
    before = fc.gains
    assert before["comp_en"] == 1.0 and before["comp_pos"] == 1.0 and fc.gains is before  # read, not rebuilt
    v.tick(override=lambda m: m._replace(pitch_rad=float("inf")))
    after = fc.gains
    assert after["comp_en"] == 0.0 and after["comp_pos"] == 0.0 and after is not before
    assert {k: v for k, v in after.items() if k not in ("comp_en", "comp_pos")} == \
        {k: v for k, v in before.items() if k not in ("comp_en", "comp_pos")}
    # the switches back on through the seam: the kernel's state follows, and flies on
    fc.set_gains(updated_gains(fc.gains, {"comp_en": 1.0, "comp_pos": 1.0}))
    assert fc.compensation and fc.position_compensation
    assert fly(v, 2.0) < 12.0 and fc.gains["comp_en"] == 1.0


def test_gains_the_controller_cannot_fly_are_refused_and_change_nothing():
    from app.control.kernels import layout as L

    fc = vehicle(comp=True).fc
    x, p, gains = fc.x.copy(), fc.p.copy(), fc.gains
    for bad in ({**gains, "obs_h": 0.0}, {**gains, "obs_cp": -1.0}, {**gains, "att_kp": float("nan")},
                {k: v for k, v in gains.items() if k != "rate_kd"}):
        with pytest.raises(ValueError):
            fc.set_gains(bad)
        assert (fc.x == x).all() and (fc.p == p).all() and fc.gains is gains
    fc.set_gains({**gains, "obs_h": 20.0, "att_kp": 9.0})  # a good one reaches the kernel's slots
    assert fc.p[L.P_OBS_H] == 20.0 and fc.x[L.X_SLEW_TO + L.SLEW_GAINS.index("att_kp")] == 9.0
