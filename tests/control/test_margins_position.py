"""The position loop's margins (app/control/position_margins.py): reported by `margins` and `fly`, and
the predicted navigation-delay margin against the simulated onset of instability."""
import collections

import pytest
from sim.plant_mismatch import PlantMismatch
from sim.simulator import SimConfig
from sim.wind import WindConfig

from app.control.firmware import FlightController, Setpoint
from app.control.margins_report import margins_report, sim_plant_view
from app.control.params import DEFAULT_OBSERVER, default_gains, updated_gains
from app.vehicles.sim_vehicle import SimVehicle

CALM = WindConfig(model="constant", speed_m_s=0.0, gust_m_s=0.0)
NAV_FIELDS = ("pos_n_m", "pos_e_m", "pos_d_m", "vel_n_m_s", "vel_e_m_s", "vel_d_m_s")


def _position_margins(changes: dict, pos_observer_kind: str | None = None) -> dict:
    gains = updated_gains(default_gains(), changes)
    report = margins_report(gains, DEFAULT_OBSERVER, True, sim_plant_view(PlantMismatch()))["position"]
    if pos_observer_kind is None:
        return report
    from app.control.margins import axis_loops
    from app.control.nominal import NominalModel
    from app.control.position_margins import position_report

    m = NominalModel()
    pitch = axis_loops(gains, DEFAULT_OBSERVER, True, sim_plant_view(PlantMismatch()), m.inertia_kg_m2,
                       m.motor_tau_s)["pitch"]
    return position_report(gains, pitch, pos_observer_kind)


def _worst_nav_error_m(changes: dict, nav_delay_s: float, pos_observer: str | None = None,
                       seconds: float = 20.0, step_m: float = 1.0) -> float:
    """Calm hover, a 1 m position step; the navigation solution (position and velocity) alone handed
    to the controller ``nav_delay_s`` late. The worst nav error from the setpoint in the last 3 s."""
    fc = FlightController(gains=updated_gains(default_gains(), changes), pos_observer=pos_observer)
    fc.setpoint = Setpoint(position_ned_m=(step_m, 0.0, -10.0))
    vehicle = SimVehicle(SimConfig(wind=CALM, start_position_ned_m=(0.0, 0.0, -10.0)), fc)
    past = collections.deque(maxlen=int(round(nav_delay_s * 1000)) + 1)
    n, worst = int(seconds * 1000), 0.0
    for k in range(n):
        m = vehicle.sim.measure()
        past.append(m)
        late = m._replace(**{f: getattr(past[0], f) for f in NAV_FIELDS})
        vehicle.sim.step(fc.update(late, vehicle.dt_s))
        if k >= n - 3000:
            worst = max(worst, abs(m.pos_n_m - step_m))
    return worst


def test_margins_json_carries_the_position_loop(capsys):
    import json

    from app.cli.main import main

    assert main(["margins", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    for run in doc["runs"]:
        pos = run["margins"]["position"]
        assert pos["stable"] and pos["compensation"] is False
        assert pos["phase_margin_deg"] > 30 and 0.3 < pos["crossover_rad_s"] < 5
        assert pos["gain_margin_db"] > 6 and pos["delay_margin_s"] > 0.1
        # the PID's one path through the nav solution: its nav-delay margin is the classic PM/ωc
        assert pos["delay_margin_s"] == pytest.approx(pos["loop_delay_margin_s"], rel=0.02)


def test_position_compensation_pays_for_its_rejection_with_nav_delay_margin():
    pid, comp = _position_margins({}), _position_margins({"comp_pos": 1.0})
    assert comp["compensation"] and comp["observer"] == "dhgo-sat"
    assert comp["stable"] and comp["delay_margin_s"] < 0.5 * pid["delay_margin_s"]
    # a stiffer position PID has less margin than the default one
    stiff = _position_margins({"pos_kp": 3.0, "pos_kd": 4.0, "pos_ki": 0.3})
    assert stiff["crossover_rad_s"] > pid["crossover_rad_s"] and stiff["delay_margin_s"] < pid["delay_margin_s"]


def test_an_unstable_attitude_loop_makes_the_position_loop_unstable():
    g = default_gains()
    view = sim_plant_view(PlantMismatch(sensor_delay_s=0.06))
    assert not margins_report(g, DEFAULT_OBSERVER, True, view)["position"]["stable"]


@pytest.mark.slow
@pytest.mark.parametrize("changes,pos_observer", [
    ({}, None),  # the default position PID
    ({"comp_pos": 1.0}, "dhgo"),  # position compensation with the DHGO the describing function models
])
def test_predicted_nav_delay_margin_matches_the_simulated_onset(changes, pos_observer):
    report = _position_margins(changes, pos_observer)
    predicted = report["delay_margin_s"]
    assert report["stable"] and predicted is not None
    inside = _worst_nav_error_m(changes, 0.8 * predicted, pos_observer)
    beyond = _worst_nav_error_m(changes, 1.2 * predicted, pos_observer)
    assert inside < 0.4  # 20 % inside: it settles on the step (nav noise left)
    assert beyond > 2.0 * inside and beyond > 0.5  # 20 % beyond: it oscillates


@pytest.mark.slow
def test_the_boundary_layer_observer_is_treated_conservatively():
    """The default translational observer (dhgo-sat) is computed as the DHGO: inside its boundary layer
    it corrects less, so it still settles 20 % past the DHGO's predicted nav-delay margin."""
    predicted = _position_margins({"comp_pos": 1.0})["delay_margin_s"]
    assert _worst_nav_error_m({"comp_pos": 1.0}, 1.2 * predicted) < 0.4
