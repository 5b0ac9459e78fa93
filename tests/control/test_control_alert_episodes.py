"""Alert episodes are opened and closed by the one rule (app/control/faults.py), from the controller's
fault flags: the operator's rule (LIVE) and a recorded flight's (RECORD, the compiled loops' log),
fed flag sequences and real faults flown through the tick driver."""
from __future__ import annotations

import math

from sim.simulator import SimConfig
from sim.wind import WindConfig

from app.control.faults import (ALERT_EPISODE_S, ATT_OFF, ATTITUDE_DIVERGED, LIVE, POS_OFF, POSITION_DIVERGED,
                                RECORD, SENSOR_FAULT, AlertLog, Fault)
from app.control.firmware import FlightController, Setpoint
from app.control.params import default_gains, updated_gains
from app.vehicles.sim_vehicle import SimVehicle

DT_S = 0.001
S, A, P = Fault.SENSOR, Fault.ATTITUDE_DIVERGED, Fault.POSITION_DIVERGED


def _feed(log: AlertLog, ticks) -> list[tuple[float, Fault]]:
    """Feed (tick index, flags) pairs at 1 kHz; the (time, kind) of every episode opened."""
    for k, flags in ticks:
        log.feed(flags, k * DT_S)
    return [(round(e.t_s, 6), e.kind) for e in log.episodes]


def _run(k0: int, n: int, flags) -> list[tuple[int, Fault]]:
    return [(k, flags) for k in range(k0, k0 + n)]


def test_live_a_fault_that_persists_is_one_episode_and_the_same_fault_after_the_window_another():
    log = AlertLog(LIVE)
    gap = int(ALERT_EPISODE_S / DT_S)
    got = _feed(log, _run(0, 500, S) + _run(500 + gap - 10, 5, S) + _run(1000 + 3 * gap, 5, S))
    # the second burst began within the window of the first's last tick: the same episode
    assert got == [(0.0, S), (round((1000 + 3 * gap) * DT_S, 6), S)]


def test_live_a_fault_that_switches_compensation_off_is_always_news():
    """The operator turned compensation back on during a fault; the firmware turned it off again."""
    log = AlertLog(LIVE)
    got = _feed(log, _run(0, 100, S | Fault.ATT_COMP_OFF)[:1] + _run(1, 99, S)
                + [(100, S | Fault.ATT_COMP_OFF)] + _run(101, 50, S))
    assert got == [(0.0, S), (0.1, S)]
    assert [e.flags & Fault.ATT_COMP_OFF for e in log.episodes] == [Fault.ATT_COMP_OFF] * 2


def test_another_kind_of_fault_ends_an_episode_but_both_divergences_together_go_on():
    log = AlertLog(LIVE)
    got = _feed(log, _run(0, 10, S) + [(10, A)] + _run(11, 10, S) + _run(30, 20, A | P))
    assert got == [(0.0, S), (0.01, A), (0.011, S), (0.03, A), (0.03, P)]  # then A|P continues


def test_record_a_bad_data_episode_lasts_until_another_fault_and_every_divergence_is_an_alert():
    """As the compiled loops log them (hover_loop.log_faults): the equality of compiled and per-tick
    flights rests on it."""
    log = AlertLog(RECORD)
    got = _feed(log, _run(0, 5, S) + _run(5000, 5, S) + _run(9000, 3, A) + _run(9003, 2, S)
                + [(9100, Fault.OSCILLATION)] + _run(9200, 2, S))
    assert got == [(0.0, S), (9.0, A), (9.001, A), (9.002, A), (9.003, S), (9.1, Fault.OSCILLATION)]


def test_take_hands_over_the_new_episodes_once():
    log = AlertLog(LIVE)
    log.feed(S, 0.0)
    assert [e.kind for e in log.take()] == [S]
    log.feed(S, 0.001)
    assert log.take() == [] and log.episodes == []


def _vehicle(episodes, compensation: bool = True) -> SimVehicle:
    gains = updated_gains(default_gains(), {"comp_en": float(compensation), "comp_pos": 1.0})
    fc = FlightController(gains=gains)
    fc.setpoint = Setpoint(position_ned_m=(0.0, 0.0, -10.0))
    return SimVehicle(SimConfig(wind=WindConfig(), start_position_ned_m=(0.0, 0.0, -10.0), seed=1), fc,
                      episodes=episodes)


def _fly(v: SimVehicle, seconds: float, bad_roll: bool = False) -> None:
    override = (lambda m: m._replace(roll_rad=math.nan)) if bad_roll else None
    for _ in range(int(round(seconds / v.dt_s))):
        v.tick(override=override)


def test_a_nan_roll_flown_through_the_driver_alerts_once_per_episode_with_the_operators_text():
    v = _vehicle(LIVE)
    _fly(v, 1.0)
    _fly(v, 0.1, bad_roll=True)  # 100 faulty ticks
    _fly(v, 0.3)
    assert v.alert_texts() == [SENSOR_FAULT + ATT_OFF + POS_OFF]
    assert not v.fc.compensation and v.fc.gains["comp_en"] == 0.0 and v.fc.gains["comp_pos"] == 0.0
    _fly(v, 0.05, bad_roll=True)  # again within the window: the same episode
    assert len(v.alerts.episodes) == 1
    v.fc.set_gains(updated_gains(v.fc.gains, {"comp_en": 1.0}))  # the operator turns it back on
    _fly(v, 0.05, bad_roll=True)  # the fault turns it off again: news, though within the window
    assert v.alert_texts()[1:] == [SENSOR_FAULT + ATT_OFF]
    _fly(v, ALERT_EPISODE_S + 0.5)
    _fly(v, 0.05, bad_roll=True)  # a new fault after the window: a new episode (nothing left to switch off)
    assert v.alert_texts()[2:] == [SENSOR_FAULT]
    assert v.fc.faults_seen & Fault.SENSOR and not v.fc.faults_seen & Fault.ATTITUDE_DIVERGED


def test_a_diverged_observer_is_one_alert_that_names_what_it_switched_off():
    v = _vehicle(LIVE)
    _fly(v, 1.0)
    v.fc.observers[0].estimate = 1e6
    _fly(v, 0.1)
    v.fc.pos_observer.axes[0].estimate = 1e6
    _fly(v, 0.1)
    assert v.alert_texts() == [ATTITUDE_DIVERGED + ATT_OFF + POS_OFF, POSITION_DIVERGED]
    assert not v.fc.compensation and not v.fc.position_compensation
