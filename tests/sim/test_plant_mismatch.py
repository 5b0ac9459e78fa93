"""Plant mismatch: the --plant-* options reach the simulated plant, never the controller's nominal model."""
import dataclasses
import math
import socket

import numpy as np
import pytest
from sim.plant_mismatch import PlantMismatch
from sim.simulator import SimConfig, Simulator
from sim.wind import WindConfig

from app.cli.main import build_parser, main
from app.control.nominal import NominalModel
from app.cli.plant_options import PLANT_OPTIONS, plant_from_args

CALM = WindConfig(model="constant", speed_m_s=0.0, gust_m_s=0.0)
NOMINAL = NominalModel()


def _sim(plant: PlantMismatch, **kw) -> Simulator:
    return Simulator(SimConfig(wind=CALM, plant=plant, **kw))


def test_motor_lag_of_the_plant_is_the_one_asked_for():
    for tau_s in (0.015, 0.05):
        sim = _sim(PlantMismatch(motor_tau_s=tau_s))
        hover = sim.motor_thrust_n[0]
        n = int(round(tau_s / sim.config.dt_s))  # one time constant of a +1 N command step
        for _ in range(n):
            sim.step([hover + 1.0] * 4)
        assert sim.motor_thrust_n[0] - hover == pytest.approx(1.0 - math.exp(-1.0), abs=0.01)


def test_inertia_scale_slows_the_angular_response_and_mass_scale_keeps_the_hover():
    def roll_accel(plant):
        sim = _sim(plant, airframe=dataclasses.replace(SimConfig().airframe, motor_tau_s=0.002))
        h = sim.motor_thrust_n[0]
        for _ in range(20):  # motors settled on a roll torque (front-left/rear-left up)
            sim.step([h - 0.2, h + 0.2, h + 0.2, h - 0.2])
        return sim.truth.euler_accel_rad_s2[0]

    base = roll_accel(PlantMismatch())
    assert roll_accel(PlantMismatch(inertia_scale=2.0)) == pytest.approx(base / 2.0, rel=0.02)
    heavy = _sim(PlantMismatch(mass_scale=1.3))
    assert heavy.airframe.mass_kg == pytest.approx(1.3 * SimConfig().airframe.mass_kg)
    for _ in range(200):  # the plant starts at its own hover thrust: it holds its height
        heavy.step([heavy.airframe.hover_thrust_per_motor_n] * 4)
    assert abs(heavy.state[5]) < 1e-6


def test_thrust_gain_scales_what_the_motors_deliver():
    sim = _sim(PlantMismatch(thrust_gain=1.2))
    cmd = sim.airframe.hover_thrust_per_motor_n
    for _ in range(300):
        sim.step([cmd] * 4)
    assert sim.motor_thrust_n[0] == pytest.approx(1.2 * cmd, rel=1e-3)
    assert sim.state[5] < -0.3  # 20 % too much thrust: it climbs (NED: negative down-velocity)


def test_sensor_delay_hands_out_the_measurement_of_n_steps_ago():
    delay_steps = 25
    plain = _sim(PlantMismatch(), seed=3)
    late = _sim(PlantMismatch(sensor_delay_s=delay_steps / 1000.0), seed=3)
    cmd = [plain.airframe.hover_thrust_per_motor_n + 0.3, plain.airframe.hover_thrust_per_motor_n - 0.3] * 2
    seen, seen_late = [], []
    for _ in range(200):
        seen.append(plain.measure())
        seen_late.append(late.measure())
        plain.step(cmd)
        late.step(cmd)
    assert seen_late[150] == seen[150 - delay_steps]
    assert seen_late[150].pitch_rad != seen[150].pitch_rad  # the attitude moved meanwhile


def test_attitude_noise_scale_scales_the_attitude_and_gyro_noise():
    def noise_std(scale):
        sim = _sim(PlantMismatch(attitude_noise_scale=scale), seed=1)
        rows = []
        for _ in range(2000):
            m = sim.measure()
            rows.append((m.roll_rad, m.rate_p_rad_s))
            sim.t_s += 0.001  # a fresh sample without moving the (resting) vehicle
        return np.std(np.array(rows), axis=0)

    base, loud = noise_std(1.0), noise_std(5.0)
    assert loud == pytest.approx(5.0 * base, rel=1e-6)


@pytest.mark.parametrize("command", ["fly", "survey", "serve", "vehicle"])
def test_every_simulating_command_takes_the_plant_options(command):
    args = build_parser().parse_args([command, "--plant-motor-tau-ms", "45", "--plant-inertia-scale", "1.4",
                                      "--plant-mass-scale", "1.2", "--plant-thrust-gain", "0.9",
                                      "--plant-sensor-delay-ms", "8", "--plant-attitude-noise-scale", "3"])
    assert plant_from_args(args) == PlantMismatch(motor_tau_s=0.045, inertia_scale=1.4, mass_scale=1.2,
                                                  thrust_gain=0.9, sensor_delay_s=0.008, attitude_noise_scale=3.0)
    assert plant_from_args(build_parser().parse_args([command])).is_nominal


def test_the_plant_options_reach_the_plant_and_never_the_nominal_model():
    from app.live.flight import LoopConfig, SimFlightLoop
    from app.headless.fly import FlyConfig, build_vehicle
    from app.survey.config import SurveyConfig
    from app.vehicles.mavlink_vehicle.config import VehicleConfig
    from app.vehicles.mavlink_vehicle.vehicle import MavlinkVehicle

    plant = PlantMismatch(motor_tau_s=0.05, inertia_scale=1.5, mass_scale=1.2, thrust_gain=0.9)
    vehicles = {
        "fly": build_vehicle(FlyConfig(duration_s=10.0, plant=plant), compensation=True),
        "serve": SimFlightLoop(LoopConfig(plant=plant)).vehicle,
        "vehicle": MavlinkVehicle(VehicleConfig(connection="udpout:127.0.0.1:9", plant=plant)).vehicle,
    }
    for name, v in vehicles.items():
        assert v.sim.airframe.motor_tau_s == 0.05, name
        assert v.sim.airframe.inertia_xx_kg_m2 == pytest.approx(1.5 * 0.015), name
        assert v.sim.airframe.mass_kg == pytest.approx(1.2 * 1.5), name
        assert v.fc.model == NOMINAL, name  # the controller still believes its parameter file
    assert SurveyConfig(plant=plant).sim_config((0.0, 0.0, -80.0)).true_airframe.motor_tau_s == 0.05


@pytest.mark.parametrize("command,extra", [("fly", []), ("survey", []), ("vehicle", []), ("serve", ["--log-dir"])])
@pytest.mark.parametrize("option,value", [("--plant-motor-tau-ms", "500"), ("--plant-thrust-gain", "2"),
                                          ("--plant-mass-scale", "nan"), ("--plant-sensor-delay-ms", "-1")])
def test_bad_plant_values_are_one_line_errors(command, extra, option, value, capsys, tmp_path):
    extra = [*extra, str(tmp_path)] if extra else []
    assert main([command, *extra, option, value]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and option in err, err
    spec = next(o for o in PLANT_OPTIONS if o.flag == option)
    assert f"{spec.lo:g}..{spec.hi:g}" in err or "finite" in err


def test_serve_reports_a_bad_plant_value_even_while_its_default_ports_are_busy(capsys, tmp_path):
    # the options are checked before serve binds its ports: a busy 8000/8080 (another dashboard
    # on the machine) must not hide the bad option behind "port busy", exit 1
    held = []
    for port in (8000, 8080):
        sock = socket.socket()
        try:
            sock.bind(("127.0.0.1", port))
            sock.listen()
            held.append(sock)
        except OSError:  # busy already: what this test is about
            sock.close()
    try:
        assert main(["serve", "--log-dir", str(tmp_path), "--plant-thrust-gain", "2"]) == 2
    finally:
        for sock in held:
            sock.close()
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--plant-thrust-gain" in err, err


def test_unparsable_plant_value_is_one_line_error(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["fly", "--plant-inertia-scale", "heavy"])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--plant-inertia-scale" in err
