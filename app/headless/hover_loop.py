"""A whole headless hover flight in one compiled loop: sensors, wind, physics, the firmware's tick
and the recording, with no Python between the ticks.

The same kernels as the per-tick path (``SimVehicle.tick``): ``sim.sensors.sensors_*``,
``sim.rigid_body.step``, ``sim.dryden.advance`` and ``app.control.kernels.tick.tick``; the noise
streams and the wind are drawn beforehand, in numpy, from the very generators and wind model the
``Simulator`` would use (the Dryden wind's normals, its filter stepped in the loop at the altitude
flown), so a flight is the per-tick flight to the bit. ``prepare`` says when that cannot hold (a
sensor delay, a wind model the loop does not know): the caller then flies the per-tick path.
"""
from __future__ import annotations

import dataclasses
import functools
from collections import OrderedDict
from dataclasses import dataclass
from typing import Callable

import numpy as np
from numba import njit
from sim import rigid_body as rb
from sim.kernel import kernel
from sim.noise import GaussianStream
from sim.rigid_body import B_PD, B_PE, B_PN, B_QW, B_QX, B_QY, B_QZ, B_VD, B_VE, B_VN, B_WX, B_WY, B_WZ, N_MOTORS
from sim.slots import Layout
from sim.sensors import N_SENSOR_STATE, pack_sensors, sensors_advance, sensors_measure, sensors_reset
from sim.simulator import SimConfig, Simulator
from sim import wind_series
from sim.wind_series import WIND_D, WIND_E, WIND_N
from sim.dryden import N_DW, advance
from sim.wind import ConstantWind, DrydenWind, GustWind, SinesWind

from app.control.kernels.layout import (F_ATT_DIVERGED, F_POS_DIVERGED, F_SENSOR, M_PE, M_PN, N_M, X_CMD, X_EST,
                                        X_ETA_REF)
from app.control.kernels.tick import tick, wind_estimate

# wind models whose output is a function of time alone (their ``step`` ignores the position)
POSITION_FREE_WINDS = (ConstantWind, SinesWind, GustWind)
# fly_hover's per-tick record row (app/headless/fly.py)
RECORD = Layout("hover record row")
R_REF = RECORD.slot("R_REF", parts=("R_ROLL_REF", "R_PITCH_REF"))  # η_ref roll, pitch (rad)
R_NAV = RECORD.slot("R_NAV", parts=("R_NAV_N", "R_NAV_E"))  # navigation position north, east (m)
R_TRUE = RECORD.slot("R_TRUE", parts=("R_TRUE_N", "R_TRUE_E"))  # true position north, east (m)
R_EST = RECORD.slot("R_EST", 3)  # δ̂ roll, pitch, yaw (rad/s²)
R_RATE = RECORD.slot("R_RATE", 3)  # true body rates p, q, r (rad/s)
R_ROLL_REF, R_PITCH_REF = RECORD.parts("R_REF")
R_NAV_N, R_NAV_E = RECORD.parts("R_NAV")
R_TRUE_N, R_TRUE_E = RECORD.parts("R_TRUE")
REC_COLUMNS = RECORD.size
# the lean record: attitude error roll, pitch (η_ref − true η, rad), nav position north, east (m)
LEAN = Layout("lean record row")
L_ERR = LEAN.slot("L_ERR", parts=("L_ROLL_ERR", "L_PITCH_ERR"))
L_NAV = LEAN.slot("L_NAV", parts=("L_NAV_N", "L_NAV_E"))
L_ROLL_ERR, L_PITCH_ERR = LEAN.parts("L_ERR")
L_NAV_N, L_NAV_E = LEAN.parts("L_NAV")
LEAN_COLUMNS = LEAN.size
# a wind sample row: the estimate (north, east; m/s), the true wind, whether the estimate was valid
WIND_SAMPLE = Layout("wind sample row")
WS_EST_N, WS_EST_E, WS_TRUE_N, WS_TRUE_E, WS_VALID = WIND_SAMPLE.slots(
    "WS_EST_N", "WS_EST_E", "WS_TRUE_N", "WS_TRUE_E", "WS_VALID")
WIND_SAMPLE_COLUMNS = WIND_SAMPLE.size
# an alert event row: the tick and its fault flags
ALERT = Layout("alert event row")
A_TICK, A_FLAGS = ALERT.slot("A_TICK"), ALERT.slot("A_FLAGS")
ALERT_COLUMNS = ALERT.size
MAX_ALERT_EVENTS = 256


@dataclass
class HoverInputs:
    """Everything one compiled flight reads, drawn in advance.

    ``nav_noise``, ``meas_noise``, ``wind`` and ``wind_noise`` are read-only (``writeable`` off):
    with an ``InputCache`` they are shared by every flight whose key is equal. The rest is this
    flight's own: ``state``, ``motors``, ``sensor_state`` and ``dryden`` are written by the loop."""

    state: np.ndarray  # rigid-body state (13)
    motors: np.ndarray  # motor thrusts (4)
    airframe: np.ndarray  # rb.pack_airframe
    sensor_config: np.ndarray
    sensor_state: np.ndarray
    nav_noise: np.ndarray  # rows for advance (row k after step k)
    meas_noise: np.ndarray  # rows for measure (row 0 = the vehicle's first measurement)
    # (steps + 1, 3): the wind at the start of each step; Dryden: its first row only, the rest stepped
    # in the loop (next_wind) from the filter ``dryden`` and the normals ``wind_noise``
    wind: np.ndarray
    wind_noise: np.ndarray  # Dryden: 5 normals a step (sim.wind.DrydenWind.hand_over); else empty
    dryden: np.ndarray  # Dryden: the filter's state and tuning (sim.dryden's DW_* layout); else zeros
    thrust_gain: float
    dt_s: float


def _exact(v) -> object:
    """A hashable key equal only for values the draws cannot tell apart: floats by their bits
    (0.0 and -0.0 differ, and so do 1 and 1.0), dataclasses field by field."""
    t = type(v)
    if t is float:
        return "f", v.hex()
    if t is int or t is str or t is bool or v is None:
        return t.__qualname__, v
    if hasattr(t, "__dataclass_fields__"):
        return t.__qualname__, tuple(_exact(getattr(v, name)) for name in _field_names(t))
    if isinstance(v, (tuple, list)):
        return tuple(_exact(x) for x in v)
    if isinstance(v, (float, np.floating)):
        return "f", float(v).hex()
    return t.__qualname__, v


@functools.cache
def _field_names(t: type) -> tuple[str, ...]:
    return tuple(f.name for f in dataclasses.fields(t))


def input_keys(config: SimConfig, steps: int) -> tuple[tuple, tuple]:
    """(noise key, wind key): everything ``steps`` ticks' noise rows (the seed) and wind series (the
    wind, the step, the start position) are drawn from; ``prepare`` adds the wind model's type."""
    n = int(steps)
    return (("noise", _exact(config.seed), n),
            ("wind", _exact(config.wind), _exact(config.dt_s), n, _exact(tuple(config.start_position_ned_m))))


def _read_only(*arrays: np.ndarray) -> None:
    for a in arrays:
        a.flags.writeable = False


def _draw_noise(seed: int, steps: int) -> tuple[np.ndarray, np.ndarray]:
    """The sensors' two streams (Sensors: nav = seed, measure = seed + 1) for ``steps`` ticks."""
    nav = GaussianStream.rows_for(seed, 6, steps + 1)
    meas = GaussianStream.rows_for(seed + 1, 6, steps + 1)
    _read_only(nav, meas)
    return nav, meas


def _draw_wind(model: type, config: SimConfig, steps: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(wind, wind_noise, dryden) as HoverInputs holds them: a position-free wind's series, or the
    Dryden wind's first sample, normals and filter (a template: each flight steps its own copy)."""
    wind_model = model(config.wind)
    if isinstance(wind_model, DrydenWind):
        wind, dryden, noise = wind_series.dryden_hand_over(wind_model, config.dt_s, steps,
                                                           config.start_position_ned_m)
    else:
        wind = wind_series.series(wind_model, config.dt_s, steps, config.start_position_ned_m)
        dryden, noise = np.zeros(N_DW), np.empty(0)
    _read_only(wind, noise, dryden)
    return wind, noise, dryden


class InputCache:
    """What ``prepare`` drew that depends on the seed alone (the noise rows) or on the wind alone
    (its series, or the Dryden wind's normals and filter), handed to the next ``prepare`` whose key is equal (``input_keys``
    and the wind model's type): read-only arrays, shared by the flights that read them.

    Explicit: the caller makes one for a batch of flights and drops it with them
    (``app.headless.fly.fly_hover_batch``), or keeps a small one for the batches a thread flies one after
    another (``app.sweep.runner._drawn_here``). At most ``max_entries`` of each kind are kept, the least
    recently used dropped first; a flight's own ``HoverInputs`` keep theirs alive meanwhile. Not for
    several threads at once. ``drawn``: how many of each kind were drawn (the rest were shared)."""

    def __init__(self, max_entries: int = 16) -> None:
        self.max_entries = max_entries
        self._tables: dict[str, OrderedDict] = {"noise": OrderedDict(), "wind": OrderedDict()}
        self.drawn = {"noise": 0, "wind": 0}

    def get(self, kind: str, key: tuple, draw: Callable[[], tuple]) -> tuple:
        table = self._tables[kind]
        if key in table:
            table.move_to_end(key)
            return table[key]
        value = draw()
        self.drawn[kind] += 1
        table[key] = value
        while len(table) > self.max_entries:
            table.popitem(last=False)
        return value


def prepare(sim: Simulator, steps: int, cache: InputCache | None = None) -> HoverInputs | None:
    """The inputs for ``steps`` ticks of a freshly built ``sim`` (None: fly the per-tick path).
    ``cache``: take the noise and the wind from there when an earlier call drew them for an equal key."""
    cfg = sim.config
    if cfg.plant.delay_steps(cfg.dt_s):
        return None
    model = type(sim._wind)
    if model not in (*POSITION_FREE_WINDS, DrydenWind):
        return None
    dt = cfg.dt_s
    seed = cfg.seed * 7919 + 1

    def noise():
        return _draw_noise(seed, steps)

    def wind():
        return _draw_wind(model, cfg, steps)

    if cache is None:
        (nav, meas), (series, wind_noise, dryden) = noise(), wind()
    else:
        noise_key, wind_key = input_keys(cfg, steps)
        nav, meas = cache.get("noise", noise_key, noise)
        series, wind_noise, dryden = cache.get("wind", (model, wind_key), wind)
    # this flight's own: the loop writes the state, the motors and the sensors' state
    sensor_config = pack_sensors(cfg.true_sensors)
    sensor_state = np.zeros(N_SENSOR_STATE)
    sensors_reset(sensor_state, sensor_config, nav[0])
    return HoverInputs(sim.state.copy(), sim.motor_thrust_n.copy(), sim._params.copy(), sensor_config, sensor_state,
                       nav, meas, series, wind_noise, dryden.copy(), float(cfg.plant.thrust_gain), dt)


@kernel(nogil=True)
def log_faults(flags, k, sensor_repeat, alerts, n_alerts):
    """Log tick ``k``'s fault flags into ``alerts`` (rows of tick, flags) where they may open an alert
    episode of a recorded flight (``app.control.faults.RECORD``, applied to the rows by
    ``faults.record_events``): the first tick of a run of bad sensor data (a divergence ends the run),
    every divergence. Returns (sensor_repeat, n_alerts) for the next tick."""
    if flags & F_SENSOR:
        if sensor_repeat:
            return True, n_alerts
        sensor_repeat = True
    elif flags & (F_ATT_DIVERGED | F_POS_DIVERGED):
        sensor_repeat = False
    else:
        return sensor_repeat, n_alerts
    if n_alerts < alerts.shape[0]:
        alerts[n_alerts, A_TICK], alerts[n_alerts, A_FLAGS] = k, flags
    return sensor_repeat, n_alerts + 1


@kernel(nogil=True)
def motor_commands(x, thrust_gain, cmd):
    """The tick's motor commands (x[X_CMD:+N_MOTORS], N) as the plant delivers them (× its thrust gain) into
    ``cmd``."""
    for i in range(N_MOTORS):
        cmd[i] = x[X_CMD + i]
        if thrust_gain != 1.0:
            cmd[i] *= thrust_gain


@kernel(nogil=True)
def record_lean(rec, r, roll_ref, pitch_ref, roll, pitch, north_m, east_m):
    """Row ``r`` of the lean record (LEAN_COLUMNS): η_ref − true η (roll, pitch; rad), nav north, east."""
    rec[r, L_ROLL_ERR], rec[r, L_PITCH_ERR] = roll_ref - roll, pitch_ref - pitch
    rec[r, L_NAV_N], rec[r, L_NAV_E] = north_m, east_m


@kernel(nogil=True)
def plant_step(x, thrust_gain, state, motors, wn, we, wd, dt, airframe, sensor_state, sensor_config, nav_row,
               tracked, cmd, tv):
    """Simulator.step up to its wind: the tick's motor commands (× the plant's thrust gain) through the
    rigid body in the wind (``wn, we, wd``, NED m/s; ``tracked``: the truth vector into ``tv``), then
    the sensors' slow states."""
    motor_commands(x, thrust_gain, cmd)
    if tracked:
        rb.step(state, motors, cmd, wn, we, wd, dt, airframe, tv)
    else:
        rb.step_untracked(state, motors, cmd, wn, we, wd, dt, airframe)
    sensors_advance(sensor_state, sensor_config, nav_row, dt)


@kernel(nogil=True)
def next_wind(wind, wind_noise, dryden, k, altitude_m):
    """Simulator.step's last line: the wind after step ``k`` (for step k + 1) at the altitude reached:
    the drawn series' row k + 1, or the Dryden filter stepped (HoverInputs)."""
    if wind_noise.shape[0] == 0:
        return wind[k + 1, WIND_N], wind[k + 1, WIND_E], wind[k + 1, WIND_D]
    return advance(dryden, wind_noise, 5 * k, altitude_m)


def fly(inputs: HoverInputs, x: np.ndarray, p: np.ndarray, s: np.ndarray, settle: int, n: int, every: int,
        rec: np.ndarray, truth: np.ndarray, wind_rec: np.ndarray, lean: bool) -> tuple[int, np.ndarray]:
    """One compiled flight (fly_loop) from ``inputs``: (wind samples, alert events (tick, flags) rows).
    A flight with more alert events than MAX_ALERT_EVENTS (a diverging one logs one a tick) is flown
    again from the same start with room for all of them: the same flight, still compiled."""
    start = [a.copy() for a in (x, s, inputs.state, inputs.motors, inputs.sensor_state, inputs.dryden)]
    alerts = np.zeros((MAX_ALERT_EVENTS, ALERT_COLUMNS), dtype=np.int64)
    while True:
        j, n_alerts = fly_loop(x, p, s, inputs.state, inputs.motors, inputs.airframe, inputs.sensor_config,
                               inputs.sensor_state, inputs.nav_noise, inputs.meas_noise, inputs.wind,
                               inputs.wind_noise, inputs.dryden, inputs.thrust_gain, inputs.dt_s, settle, n, every,
                               rec, truth, wind_rec, alerts, lean)
        if n_alerts <= len(alerts):
            return j, alerts[:n_alerts]
        for a, a0 in zip((x, s, inputs.state, inputs.motors, inputs.sensor_state, inputs.dryden), start):
            a[:] = a0
        alerts = np.zeros((n_alerts, ALERT_COLUMNS), dtype=np.int64)


@njit(cache=True, nogil=True)
def fly_loop(x, p, s, state, motors, airframe, sensor_config, sensor_state, nav_noise, meas_noise, wind, wind_noise,
             dryden, thrust_gain, dt, settle, n, every, rec, truth, wind_rec, alerts, lean):
    """``settle`` + ``n`` ticks; the last n recorded (rows as app/headless/fly.py fly_hover). Returns
    (wind samples, alert events: all of them, even those past the room in ``alerts``).
    ``lean``: record only what the sweep keeps (LEAN_COLUMNS), no truth and no wind samples."""
    return _fly_ticks(x, p, s, state, motors, airframe, sensor_config, sensor_state, nav_noise, meas_noise, wind,
                      wind_noise, dryden, thrust_gain, dt, settle, n, every, rec, truth, wind_rec, alerts, lean,
                      np.empty(N_M), np.empty(4), np.empty(rb.N_TRUTH))


@kernel(nogil=True)
def _fly_ticks(x, p, s, state, motors, airframe, sensor_config, sensor_state, nav_noise, meas_noise, wind, wind_noise,
               dryden, thrust_gain, dt, settle, n, every, rec, truth, wind_rec, alerts, lean, m, cmd, tv):
    """fly_loop's ticks on its scratch arrays (measurement ``m``, motor commands ``cmd``, truth ``tv``)."""
    t = 0.0
    n_alerts = 0
    sensor_repeat = False
    j = 0
    wn, we, wd = wind[0, WIND_N], wind[0, WIND_E], wind[0, WIND_D]
    for k in range(settle + n):
        # measure (Simulator.measure: the true state through the sensors)
        roll, pitch, yaw = rb.quat_to_euler(state[B_QW], state[B_QX], state[B_QY], state[B_QZ])
        sensors_measure(sensor_state, sensor_config, meas_noise[k + 1], t, roll, pitch, yaw, state[B_WX], state[B_WY],
                        state[B_WZ], state[B_PN], state[B_PE], state[B_PD], state[B_VN], state[B_VE], state[B_VD], m)
        flags = tick(x, p, s, m, dt, sensor_repeat)
        sensor_repeat, n_alerts = log_faults(flags, k, sensor_repeat, alerts, n_alerts)
        plant_step(x, thrust_gain, state, motors, wn, we, wd, dt, airframe, sensor_state, sensor_config,
                   nav_noise[k + 1], not lean, cmd, tv)
        wn, we, wd = next_wind(wind, wind_noise, dryden, k, -state[B_PD])
        t += dt
        if k >= settle and lean:
            record_lean(rec, k - settle, x[X_ETA_REF], x[X_ETA_REF + 1], roll, pitch, m[M_PN], m[M_PE])
        elif k >= settle:
            r = k - settle
            rec[r, R_ROLL_REF], rec[r, R_PITCH_REF] = x[X_ETA_REF], x[X_ETA_REF + 1]
            rec[r, R_NAV_N], rec[r, R_NAV_E] = m[M_PN], m[M_PE]
            rec[r, R_TRUE_N], rec[r, R_TRUE_E] = state[B_PN], state[B_PE]
            rec[r, R_EST], rec[r, R_EST + 1], rec[r, R_EST + 2] = x[X_EST], x[X_EST + 1], x[X_EST + 2]
            rec[r, R_RATE], rec[r, R_RATE + 1], rec[r, R_RATE + 2] = state[B_WX], state[B_WY], state[B_WZ]
            for i in range(rb.N_TRUTH):
                truth[r, i] = tv[i]
            if r % every == 0:
                est_n, est_e, valid = wind_estimate(x, p, s)
                wind_rec[j, WS_EST_N], wind_rec[j, WS_EST_E] = est_n, est_e
                wind_rec[j, WS_TRUE_N], wind_rec[j, WS_TRUE_E] = wn, we
                wind_rec[j, WS_VALID] = 1.0 if valid else 0.0
                j += 1
    return j, n_alerts
