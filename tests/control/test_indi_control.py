"""INDI (observer ``indi``, app/control/indi.py) in closed loop: its filters, hover in the seed's
wind against the PID, a step disturbance torque, the predicted airframe delay margin flown, and
bad cutoffs refused."""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import signal
from sim.plant_mismatch import PlantMismatch
from sim.simulator import SimConfig
from sim.wind import WindConfig

from app.control.firmware import FlightController, Setpoint
from app.control.indi import Indi, indi_omega_rad_s
from app.control.margins_indi import IndiAxisLoop, any_controller_margins
from app.control.margins_report import sim_plant_view
from app.control.nominal import NominalModel
from app.control.observer_registry import make_observer
from app.control.params import ParamError, default_gains, updated_gains
from app.headless.fly import FlyConfig, fly_hover_batch
from app.vehicles.sim_vehicle import SimVehicle

CALM = WindConfig(model="constant", speed_m_s=0.0, gust_m_s=0.0)
DT_S = 0.001


@pytest.mark.parametrize("sync_ms", [0.0, 20.0])
def test_delta_hat_is_the_one_filter_applied_to_the_measured_rate_and_to_the_input(sync_ms):
    """δ̂ = d/dt H[η̇] − H[S u] (S the synchronisation lag, a first-order lag of indi_sync_ms): against
    scipy's exact zero-order-hold discretisation of H(s) (the firmware holds its inputs over a tick)
    on the same samples, after the start."""
    t = np.arange(0.0, 1.0, DT_S)
    rate = 0.3 * np.sin(9.0 * t) + 0.05 * np.sin(70.0 * t)
    u = 2.0 * np.sign(np.sin(13.0 * t)) + 1.5  # steps: what a filter of the wrong order or delay would show
    axis = make_observer("indi", 30.0, 1.0, 0.002)
    assert isinstance(axis, Indi) and axis.cutoff_hz == 30.0
    axis.set_sync(sync_ms)
    axis.reset(0.0, rate[0])
    got = np.array([axis.update(0.0, r, ui, DT_S) for r, ui in zip(rate, u)])
    w = indi_omega_rad_s(30.0)
    a, b = np.array([[0.0, 1.0], [-w * w, -2.0 * math.sqrt(0.5) * w]]), np.array([[0.0], [w * w]])

    def held(x, output_row):  # H(s) (output y) or s·H(s) (output ẏ) of x held over each tick
        c = np.array([[1.0, 0.0]]) if output_row == 0 else np.array([[0.0, 1.0]])
        sys_d = signal.cont2discrete((a, b, c, np.zeros((1, 1))), DT_S, method="zoh")
        _, y, _ = signal.dlsim(sys_d, x, x0=np.array([x[0], 0.0]) if output_row == 0 else None)
        return y[:, 0]

    u_sync = u.copy()  # the first-order lag, a tick at a time on the tick's input
    alpha = 1.0 - math.exp(-DT_S / (sync_ms / 1000.0)) if sync_ms else 1.0
    for k in range(1, len(u)):
        u_sync[k] = u_sync[k - 1] + alpha * (u[k] - u_sync[k - 1])
    # the kernel's tick k reads its inputs and returns the filters after the tick: one sample ahead
    want = (held(rate, 1) - held(u_sync, 0))[1:]
    got = got[:-1]
    settled = t[:-1] > 0.05
    err = np.abs(got - want)[settled]
    assert np.max(err) < 0.005 * np.max(np.abs(want)), (np.max(err), np.max(np.abs(want)))
    # and not merely "some low-pass": a first-order filter of the same cutoff is far from it
    one = np.ones((1, 1))
    first = signal.cont2discrete((-w * one, w * one, one, 0.0 * one), DT_S, method="zoh")
    _, y1, _ = signal.dlsim(first, np.gradient(rate, DT_S) - u_sync)
    assert np.max(np.abs(y1[1:, 0] - want)[settled]) > 0.1 * np.max(np.abs(want))


def _hover_runs(seeds, turbulences, seconds, plant=PlantMismatch()):
    runs = []
    for turbulence in turbulences:
        for seed in seeds:
            for observer, comp in (("indi", True), ("dhgo", False)):
                runs.append((FlyConfig(duration_s=seconds, seed=seed, turbulence=turbulence, observer=observer,
                                       plant=plant), comp, False))
    return runs


@pytest.mark.slow
def test_indi_holds_attitude_in_the_seeds_wind_better_than_the_default_pid():
    """Paired seeds, sines and Dryden: INDI's attitude RMS below the PID's on every pair, no alert."""
    runs = _hover_runs(seeds=(11, 12, 13), turbulences=("sines", "dryden"), seconds=20.0)
    out = fly_hover_batch(runs, workers=1, with_margins=False, summary_only=True)
    for i in range(0, len(out), 2):
        indi, pid = out[i], out[i + 1]
        assert indi["alerts"] == [] and pid["alerts"] == []
        assert indi["attitude_rms_deg"] < 0.7 * pid["attitude_rms_deg"], (runs[i][0], indi, pid)
        assert indi["position_rms_m"] < 3.0  # the position loop (the project's) still holds the vehicle


@pytest.mark.slow
def test_every_corner_of_indis_gain_box_flies():
    """The operator's box for INDI — att_kp, rate_kd, indi_fc_hz, indi_sync_ms at their limits — every
    corner hovers 10 s in the seed's wind: no alert (divergence, oscillation), attitude and position held."""
    import itertools

    from app.control.params import SPEC_BY_NAME
    from app.sweep.grid import StudyFlyConfig

    names = ("att_kp", "rate_kd", "indi_fc_hz", "indi_sync_ms")
    corners = list(itertools.product(*((SPEC_BY_NAME[n].min, SPEC_BY_NAME[n].max) for n in names)))
    runs = [(StudyFlyConfig(observer="indi", duration_s=10.0, seed=21, gain_changes=tuple(zip(names, corner))),
             True, False) for corner in corners]
    for corner, got in zip(corners, fly_hover_batch(runs, workers=2, with_margins=False)):
        assert got["alerts"] == [], (corner, got["alerts"])
        assert got["attitude_rms_deg"] < 3.0 and got["position_max_m"] < 3.0, (corner, got)


def test_changing_indis_filter_in_flight_is_bumpless():
    """indi_fc_hz and indi_sync_ms are observer gains: a change restarts INDI's filters on the next
    measurement with δ̂ carried over, and the compensation fades to the new estimate; the roll the
    next 0.1 s fly stays within 0.1° of a flight without the change (measured ~0.01°)."""
    def roll_after(changes):
        fc = FlightController(gains=default_gains(), observer="indi")
        fc.setpoint = Setpoint(position_ned_m=(0.0, 0.0, -10.0))
        vehicle = SimVehicle(FlyConfig(seed=3).sim_config(), fc)
        out = []
        for k in range(3000):
            if k == 1500 and changes:
                fc.set_gains(updated_gains(fc.gains, changes))
            vehicle.tick()
            out.append(vehicle.sim.truth.euler_rad[0])
        return np.array(out), fc

    same, _ = roll_after({})
    for changes in ({"indi_fc_hz": 10.0}, {"indi_fc_hz": 60.0, "indi_sync_ms": 0.0}):
        changed, fc = roll_after(changes)
        assert not fc.faults_seen, fc.faults_seen
        jump = np.max(np.abs(changed[1500:1600] - same[1500:1600]))
        assert jump < math.radians(0.1), (changes, math.degrees(jump))


def _roll_after_torque_step(observer: str, compensation: bool, thrust_shift_n: float, seconds: float = 3.0):
    """Hover in calm air; from 1 s on the left motors give ``thrust_shift_n`` more and the right ones as
    much less (a step roll torque of 4·(arm/√2)·shift the controller does not know). The true roll
    (rad) every tick from the step on, and the controller."""
    gains = updated_gains(default_gains(), {"comp_en": float(compensation)})
    fc = FlightController(gains=gains, observer=observer)
    fc.setpoint = Setpoint(position_ned_m=(0.0, 0.0, -10.0))
    vehicle = SimVehicle(SimConfig(wind=CALM, start_position_ned_m=(0.0, 0.0, -10.0)), fc)
    roll = []
    for k in range(int(seconds / DT_S)):
        cmd = fc.update(vehicle.sim.measure(), DT_S)
        if k >= 1000:
            b = thrust_shift_n
            cmd = (cmd[0] - b, cmd[1] + b, cmd[2] + b, cmd[3] - b)  # PX4 X order: FR, RL, FL, RR
            roll.append(vehicle.sim.truth.euler_rad[0])
        vehicle.sim.step(cmd)
    return np.array(roll), fc


def _torque_step_response(observer: str, compensation: bool, thrust_shift_n: float = 0.25):
    """|roll with the step − roll without it| (rad), the same seed and noise: the step's own response."""
    stepped, fc = _roll_after_torque_step(observer, compensation, thrust_shift_n)
    calm, _ = _roll_after_torque_step(observer, compensation, 0.0)
    return np.abs(stepped - calm), fc


@pytest.mark.slow
def test_indi_rejects_a_step_disturbance_torque_within_a_bounded_time():
    """A 0.16 N·m roll torque step (δ ≈ 10 rad/s²): INDI's roll moves by under 1° and is back within
    0.25° (what the position loop then asks) 0.3 s after the step, with no integrator (H(0) = 1:
    δ̂ → δ); the PID, whose integrator has to wind up to the torque, is thrown 2.5 times as far
    and is still more than 0.5° off at that time (measured: 0.78° and 0.19° against 2.16°)."""
    indi, fc = _torque_step_response("indi", True)
    pid, _ = _torque_step_response("dhgo", False)
    assert not fc.faults_seen
    settle = int(0.3 / DT_S)
    assert math.radians(0.2) < np.max(indi) < math.radians(1.0), math.degrees(np.max(indi))
    assert np.max(indi[settle:]) < math.radians(0.25), math.degrees(np.max(indi[settle:]))
    assert np.max(pid) > 2.5 * np.max(indi)
    assert pid[settle] > math.radians(0.5)
    # what INDI cancels is the torque: δ̂ = τ_d / J_nom (the motors' model is all it knows)
    torque_n_m = 4.0 * (NominalModel().arm_m / math.sqrt(2.0)) * 0.25
    assert fc.estimate[0] == pytest.approx(torque_n_m / NominalModel().inertia_xx_kg_m2, rel=0.1)


def _worst_roll_rate_deg_s(plant: PlantMismatch, seconds: float = 5.0) -> float:
    """Hover in calm air after a roll-rate kick with INDI; the worst true roll rate in the last second
    (a loop past its margin settles into an oscillation bounded by the motors' saturation: its
    rate, not its angle, is what stands out)."""
    fc = FlightController(gains=default_gains(), observer="indi")
    fc.setpoint = Setpoint(position_ned_m=(0.0, 0.0, -10.0))
    vehicle = SimVehicle(SimConfig(wind=CALM, plant=plant, start_position_ned_m=(0.0, 0.0, -10.0)), fc)
    vehicle.sim.state[10] = 0.3  # rad/s
    n = int(seconds / DT_S)
    worst = 0.0
    for k in range(n):
        vehicle.tick()
        if k >= n - 1000:
            worst = max(worst, abs(vehicle.sim.state[10]))
    return math.degrees(worst)


def _indi_roll_margins(plant: PlantMismatch = PlantMismatch()):
    m = NominalModel()
    return any_controller_margins(default_gains(), "indi", True, sim_plant_view(plant), m.inertia_kg_m2,
                                  m.motor_tau_s)["roll"]


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["delay", "lag"])
def test_indis_predicted_margin_is_where_the_flown_loop_goes_unstable(kind):
    """The airframe delay margin (and the motor-lag limit) of margins_indi, flown at 0.8× (it holds)
    and 1.2× (it oscillates)."""
    m = _indi_roll_margins()
    predicted = {"delay": m.delay_margin_s, "lag": m.motor_lag_limit_s}[kind]
    assert m.stable and predicted is not None and predicted > 0.005
    field = {"delay": "sensor_delay_s", "lag": "motor_tau_s"}[kind]
    inside, beyond = (PlantMismatch(**{field: f * predicted}) for f in (0.8, 1.2))
    assert _worst_roll_rate_deg_s(inside) < 15.0  # 20 % inside: it holds (measured ~5 °/s)
    assert _worst_roll_rate_deg_s(beyond) > 60.0  # 20 % beyond: it oscillates (measured ~120 °/s)


def test_with_an_exact_model_indis_filter_drops_out_of_the_loop():
    """k = 1, τ_p = τ_n, no delays, no synchronisation lag: L is the PD loop's whatever the cutoff
    (INDI only rejects); a synchronisation lag or a motor-lag error brings H(s) into the loop."""
    w = np.geomspace(0.1, 1e4, 400)
    pd = IndiAxisLoop(6.0, 20.0, 0.0, False, plant_motor_tau_s=0.02, model_motor_tau_s=0.02)
    for cutoff in (10.0, 60.0):
        indi = IndiAxisLoop(6.0, 20.0, 0.0, True, cutoff_hz=cutoff, plant_motor_tau_s=0.02,
                            model_motor_tau_s=0.02, observer_input_delay_s=0.0, sync_s=0.0)
        np.testing.assert_allclose(indi.response(w), pd.response(w), rtol=1e-9)
    for off in (IndiAxisLoop(6.0, 20.0, 0.0, True, plant_motor_tau_s=0.03, model_motor_tau_s=0.02, sync_s=0.0),
                IndiAxisLoop(6.0, 20.0, 0.0, True, plant_motor_tau_s=0.02, model_motor_tau_s=0.02, sync_s=0.02,
                             observer_input_delay_s=0.0)):
        assert np.max(np.abs(off.response(w) - pd.response(w)) / np.abs(pd.response(w))) > 0.05


@pytest.mark.parametrize("bad", [0.0, 5.0, 500.0, math.nan, math.inf, -30.0])
def test_a_cutoff_outside_the_operators_range_is_refused_naming_it(bad):
    with pytest.raises(ParamError, match=r"indi_fc_hz"):
        updated_gains(default_gains(), {"indi_fc_hz": bad})


@pytest.mark.parametrize("bad", [0.0, -30.0, math.nan, math.inf, 1000.0, "30"])
def test_a_cutoff_no_filter_can_have_is_refused_by_the_firmware_and_the_margins(bad):
    with pytest.raises(ValueError, match=r"indi_fc_hz"):
        FlightController(gains={**default_gains(), "indi_fc_hz": bad}, observer="indi")
    with pytest.raises(ValueError, match=r"indi_fc_hz"):
        Indi(cutoff_hz=bad)
    if not isinstance(bad, str) and not 0.0 < bad < math.inf:
        with pytest.raises(ValueError, match=r"cutoff_hz"):
            IndiAxisLoop(6.0, 20.0, 0.0, True, cutoff_hz=bad)


def test_margins_refuse_a_bad_cutoff_on_the_command_line(capsys):
    from app.cli.main import main

    assert main(["margins", "--observer", "indi", "--gain", "indi_fc_hz=-5", "--json"]) == 2
    assert "indi_fc_hz" in capsys.readouterr().err


@pytest.mark.parametrize("bad", [-1.0, 31.0, math.nan])
def test_a_bad_synchronisation_lag_is_refused_naming_it(bad):
    with pytest.raises(ParamError, match=r"indi_sync_ms"):
        updated_gains(default_gains(), {"indi_sync_ms": bad})
    if not 0.0 <= bad <= 200.0:
        with pytest.raises(ValueError, match=r"indi_sync_ms"):
            FlightController(gains={**default_gains(), "indi_sync_ms": bad}, observer="indi")


def test_indi_is_an_attitude_law_only():
    with pytest.raises(ValueError, match="attitude law"):
        FlightController(observer="dhgo", pos_observer="indi")
    assert FlightController(observer="indi").pos_observer.kind == "dhgo-sat"
