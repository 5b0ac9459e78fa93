"""The default compensated configuration keeps a real airframe's margins, flies better than the PID
with the sensor delays a real airframe adds, and a delay-fragile loop raises an alert."""
import json
import math

import numpy as np
import pytest
from sim.plant_mismatch import PlantMismatch
from sim.simulator import SimConfig
from sim.wind import WindConfig

from app.cli.main import main
from app.control.firmware import FlightController, Setpoint
from app.control.oscillation import OSCILLATION, OscillationMonitor, oscillation_alerts
from app.headless.fly import FlyConfig, fly_hover_batch
from app.vehicles.sim_vehicle import SimVehicle


def test_default_margins_keep_a_real_airframes_budget(capsys):
    assert main(["margins", "--json", "--compensation", "on"]) == 0
    run = json.loads(capsys.readouterr().out)["runs"][0]
    assert run["compensation"] is True
    for axis in ("roll", "pitch"):
        m = run["margins"][axis]
        assert m["stable"] and m["delay_margin_s"] >= 0.025, m
        assert m["motor_lag_limit_s"] is None or m["motor_lag_limit_s"] >= 0.100, m


@pytest.mark.slow
def test_with_a_real_airframes_sensor_delay_the_default_compensation_beats_the_pid():
    delays_ms = (10.0, 15.0, 20.0)
    runs = [(FlyConfig(duration_s=30.0, seed=0, compensation="both", plant=PlantMismatch(sensor_delay_s=d / 1e3)),
             comp, False) for d in delays_ms for comp in (False, True)]
    got = fly_hover_batch(runs, with_margins=False)
    for i, d in enumerate(delays_ms):
        pid, comp = got[2 * i], got[2 * i + 1]
        assert comp["attitude_rms_deg"] < pid["attitude_rms_deg"], (d, pid["attitude_rms_deg"],
                                                                    comp["attitude_rms_deg"])
        assert not comp["alerts"] and not pid["alerts"]


def test_a_delay_that_destabilises_the_loop_raises_the_oscillation_alert_and_a_normal_flight_none():
    runs = [(FlyConfig(duration_s=15.0, seed=0, compensation="both", plant=PlantMismatch(sensor_delay_s=d)), comp,
             False) for d in (0.0, 0.045) for comp in (False, True)]
    normal_pid, normal_comp, late_pid, late_comp = fly_hover_batch(runs, with_margins=False)
    assert normal_pid["alerts"] == [] and normal_comp["alerts"] == []
    for r in (late_pid, late_comp):
        assert r["attitude_rms_deg"] > 5.0
        assert any(a.startswith(OSCILLATION) for a in r["alerts"]), r["alerts"]


def test_the_firmware_raises_it_tick_by_tick_as_the_dashboard_sees_it():
    """Flown tick by tick (the dashboard's loop, FlightController.update): the alert reaches the vehicle's."""
    fc = FlightController()
    fc.setpoint = Setpoint(position_ned_m=(0.0, 0.0, -10.0))
    vehicle = SimVehicle(SimConfig(wind=WindConfig(), plant=PlantMismatch(sensor_delay_s=0.045),
                                   start_position_ned_m=(0.0, 0.0, -10.0)), fc)
    for _ in range(8000):
        vehicle.tick()
    assert sum(a.startswith(OSCILLATION) for a in vehicle.alert_texts()) == 1  # one alert per episode


def test_the_recorded_series_and_the_tick_monitor_agree():
    dt = 0.001
    t = np.arange(0.0, 12.0, dt)
    # quiet, then a growing 6 Hz oscillation from 4 s, then quiet again from 9 s
    amp = np.where((t > 4.0) & (t < 9.0), np.radians(3.0) * np.exp(0.5 * (t - 4.0)), np.radians(0.5))
    roll, pitch = amp * np.sin(2 * math.pi * 6.0 * t), 0.5 * amp * np.cos(2 * math.pi * 6.0 * t)
    mon = OscillationMonitor()
    ticks = [k for k in range(len(t)) if mon.update(roll[k], pitch[k], dt)]
    recorded = oscillation_alerts(roll, pitch, dt)
    assert len(ticks) == len(recorded) == 1
    assert f"t={(ticks[0] + 1) * dt:.1f} s" in recorded[0]
    assert 4.0 < (ticks[0] + 1) * dt < 9.0
    assert oscillation_alerts(np.radians(2.0) * np.sin(40 * t), np.radians(2.0) * np.cos(40 * t), dt) == []
    # a steady error (a soft loop in a strong wind) is no oscillation
    assert oscillation_alerts(np.full_like(t, np.radians(20.0)), np.full_like(t, np.radians(-15.0)), dt) == []
