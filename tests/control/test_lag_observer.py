"""The lag-learning DHGO (dhgo-lag): it is the paper's DHGO when the lag is right, it learns the
plant's lag, and with it the compensated loop keeps flying on motors slower or faster than assumed."""
import math

import pytest
from sim.plant_mismatch import PlantMismatch

from app.control.lag_observer import LagDhgo
from app.control.observer_registry import OBSERVERS, make_observer
from app.control.observers import Dhgo
from app.headless.fly import FlyConfig, build_vehicle, fly_hover


def test_selectable_as_an_observer():
    assert "dhgo-lag" in OBSERVERS
    assert isinstance(make_observer("dhgo-lag", 30.0, 1.0, 0.002), LagDhgo)


def test_with_the_nominal_lag_it_is_the_papers_dhgo():
    # the firmware hands over the command through the nominal 20 ms lag; LagDhgo undoes that filter and
    # applies its own lag estimate, which starts at the nominal: the two observers must agree exactly
    paper, lagged = Dhgo(30.0, 1.0), LagDhgo(30.0, 1.0)
    paper.reset(0.0, 0.0)
    lagged.reset(0.0, 0.0)
    dt, a = 0.001, 1.0 - math.exp(-0.001 / 0.02)
    u_lag, angle, rate = 0.0, 0.0, 0.0
    for k in range(3000):
        u_cmd = 0.02 * math.sin(2.0 * k * dt)  # too quiet to adapt on: τ̂ stays nominal
        u_lag += a * (u_cmd - u_lag)
        rate += dt * (u_lag + 0.5)  # a constant disturbance of 0.5 rad/s²
        angle += dt * rate
        e1 = paper.update(angle, rate, u_lag, dt)
        e2 = lagged.update(angle, rate, u_lag, dt)
    assert lagged.tau_hat_s == lagged.model_tau_s
    assert e2 == pytest.approx(e1, abs=1e-9)
    assert e1 == pytest.approx(0.5, abs=0.05)  # and both found the disturbance


def _hover(observer: str, compensation: bool, lag_ms: float, duration_s: float = 14.0):
    config = FlyConfig(duration_s=duration_s, observer=observer, seed=5,
                       compensation="on" if compensation else "off",
                       plant=PlantMismatch(motor_tau_s=lag_ms / 1000.0))
    return fly_hover(config, compensation, with_margins=False)["attitude_rms_deg"]


def test_keeps_the_attitude_within_twice_nominal_and_below_the_pid_for_15_to_50_ms_motors():
    # 30 s: at the default h 14 the 50 ms lag takes ~10 s to learn (14 s flights: 2.3x nominal, 30 s: 1.6x)
    nominal = _hover("dhgo-lag", True, 22.0, 30.0)
    pid = _hover("dhgo", False, 22.0, 30.0)  # the default PID (its RMS hardly depends on the lag: README)
    assert nominal < pid
    for lag_ms in (15.0, 50.0):
        rms = _hover("dhgo-lag", True, lag_ms, 30.0)
        assert rms < 2.0 * nominal and rms < pid, (lag_ms, rms, nominal, pid)
    # the paper's DHGO on the 50 ms motors does not: the loop the margins call unstable wobbles
    assert _hover("dhgo", True, 50.0, 30.0) > 2.0 * nominal


@pytest.mark.parametrize("lag_ms", [15.0, 50.0])
def test_learns_towards_the_plants_lag(lag_ms):
    vehicle = build_vehicle(FlyConfig(duration_s=10.0, observer="dhgo-lag", seed=5, compensation="on",
                                      plant=PlantMismatch(motor_tau_s=lag_ms / 1000.0)), True)
    for _ in range(10000):
        vehicle.tick()
    tau_hat = vehicle.fc.observers[0].tau_hat_s
    nominal = vehicle.fc.model.motor_tau_s
    # it moved from the nominal 20 ms towards the plant's lag (the wind makes the estimate noisy)
    assert abs(tau_hat - lag_ms / 1000.0) < abs(nominal - lag_ms / 1000.0) * 0.75, tau_hat


def test_learns_a_sensor_delay_as_extra_lag():
    """The default compensation's model of the airframe's delays: a measurement delay shows in the
    residual like a slower actuator, so τ̂ rises above the motor lag it learns without one."""
    def learnt_ms(delay_s):
        vehicle = build_vehicle(FlyConfig(duration_s=10.0, seed=5, compensation="on",
                                          plant=PlantMismatch(sensor_delay_s=delay_s)), True)
        for _ in range(10000):
            vehicle.tick()
        return 1e3 * vehicle.fc.observers[0].tau_hat_s

    assert learnt_ms(0.02) > learnt_ms(0.0) + 15.0
