"""Four lean hover flights flown together with the rigid body's RK4 in the lanes of one AVX register
(sim/lanes.py): the sweep's flights, four at a time.

The four flights have the same airframe, plant thrust gain, sensors, step and length; each has its
own controller, drawn inputs (noise rows, wind series or Dryden normals: often the same arrays, as
``hover_loop.InputCache`` hands them to a sweep's controller cases of one seed and wind), sensor
state, motors, Dryden filter and record. Each step, every flight's sensors, firmware tick and motors run as in
``hover_loop.fly_loop`` (the scalar kernels, a flight at a time), and then ``sim.rigid_body.rates``
and ``body_step`` step the four rigid bodies at once — the same kernels compiled for lanes, IEEE
operation for operation — so each flight is its ``fly_loop`` flight to the bit
(``tests/test_lanes.py``). Only the lean record (hover_loop.LEAN_COLUMNS) is kept.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from sim import rigid_body as rb
from sim.kernel import kernel
from sim.lanes import LANES, rows_of
from sim.sensors import sensors_advance, sensors_measure

from app.control.kernels.layout import N_M
from app.control.kernels.tick import tick
from app.headless.hover_loop import (MAX_ALERT_EVENTS, HoverInputs, fly, log_faults, motor_commands, next_wind,
                                     record_lean)

WRENCH_AND_WIND_ROWS = 7  # total thrust, torque x/y/z, wind north/east/down: one row a quantity, a lane a flight


def compatible(a: HoverInputs, b: HoverInputs) -> bool:
    """Whether two flights' inputs let them fly in lanes together: the same airframe (the RK4 reads
    one), plant thrust gain, sensors and step."""
    return (a.thrust_gain == b.thrust_gain and a.dt_s == b.dt_s and np.array_equal(a.airframe, b.airframe)
            and np.array_equal(a.sensor_config, b.sensor_config))


def fly_lanes(inputs: list[HoverInputs], xs: list[np.ndarray], ps: list[np.ndarray], ss: list[np.ndarray],
              settle: int, n: int, recs: list[np.ndarray]) -> list[np.ndarray]:
    """Four lean flights (``hover_loop.fly`` with ``lean``) whose inputs are ``compatible``: writes each
    flight's ``xs[v]``, ``ss[v]`` and ``recs[v]`` as its own flight would, and returns each one's alert
    events (tick, flags) rows. A flight with more alert events than the loop has room for is flown
    again alone with hover_loop.fly from its start (the same flight)."""
    if len(inputs) != LANES or not all(compatible(inputs[0], i) for i in inputs[1:]):
        raise ValueError(f"fly_lanes needs {LANES} flights of one airframe, sensors and step")
    if any(len(i.nav_noise) < settle + n + 1 or len(i.meas_noise) < settle + n + 1 for i in inputs):
        raise ValueError(f"fly_lanes: every flight's inputs must cover its {settle + n} ticks")
    first = inputs[0]
    x, s = np.stack(xs), np.stack(ss)
    state_rows = np.ascontiguousarray(np.stack([i.state for i in inputs]).T)
    motors = np.stack([i.motors for i in inputs])
    sensor_state = np.stack([i.sensor_state for i in inputs])
    dryden = np.stack([i.dryden for i in inputs])
    rec = np.empty((LANES, n, recs[0].shape[1]))
    alerts = np.zeros((LANES, MAX_ALERT_EVENTS, 2), dtype=np.int64)
    n_alerts = _lanes_loop(x, np.stack(ps), s, state_rows, motors, first.airframe, first.sensor_config, sensor_state,
                           tuple(i.nav_noise for i in inputs), tuple(i.meas_noise for i in inputs),
                           tuple(i.wind for i in inputs), tuple(i.wind_noise for i in inputs), dryden,
                           first.thrust_gain, first.dt_s, settle, n, rec, alerts)
    out = []
    for v in range(LANES):
        if n_alerts[v] > alerts.shape[1]:
            _, events = fly(inputs[v], xs[v], ps[v], ss[v], settle, n, 1, recs[v], np.empty((1, rb.N_TRUTH)),
                            np.empty((1, 5)), True)
            out.append(events)
            continue
        xs[v][:], ss[v][:], recs[v][:] = x[v], s[v], rec[v]
        out.append(alerts[v, :n_alerts[v]].copy())
    return out


@njit(cache=True, nogil=True)
def _lanes_loop(x, p, s, state_rows, motors, airframe, sensor_config, sensor_state, navs, meass, winds, wind_noises,
                dryden, thrust_gain, dt, settle, n, rec, alerts):
    """The four flights' ticks (navs, meass, winds, wind_noises: each flight's drawn inputs, a tuple of four);
    returns each one's number of alert events."""
    n_alerts = np.zeros(LANES, dtype=np.int64)
    _lanes_ticks(x, p, s, state_rows, motors, airframe, sensor_config, sensor_state, navs, meass, winds,
                 wind_noises, dryden, thrust_gain, dt, settle, n, rec, alerts, n_alerts, np.empty((LANES, N_M)),
                 np.empty((LANES, 4)), np.empty((WRENCH_AND_WIND_ROWS, LANES)), np.zeros(LANES, dtype=np.bool_))
    return n_alerts


@kernel(nogil=True)
def _lanes_ticks(x, p, s, state_rows, motors, airframe, sensor_config, sensor_state, navs, meass, winds,
                 wind_noises, dryden, thrust_gain, dt, settle, n, rec, alerts, n_alerts, m, cmd, ww, sensor_repeat):
    """_lanes_loop's ticks on its scratch arrays: measurements ``m``, motor commands ``cmd`` (a row a
    flight), the wrench and wind ``ww`` (a row a quantity, a lane a flight)."""
    body = rows_of(state_rows)
    t = 0.0
    for v in range(LANES):
        ww[4, v], ww[5, v], ww[6, v] = winds[v][0, 0], winds[v][0, 1], winds[v][0, 2]
    for k in range(settle + n):
        for v in range(LANES):
            st = state_rows  # row i: state element i of the four flights
            roll, pitch, yaw = rb.quat_to_euler(st[6, v], st[7, v], st[8, v], st[9, v])
            mv = m[v]
            sensors_measure(sensor_state[v], sensor_config, meass[v][k + 1], t, roll, pitch, yaw, st[10, v],
                            st[11, v], st[12, v], st[0, v], st[1, v], st[2, v], st[3, v], st[4, v], st[5, v], mv)
            xv = x[v]
            flags = tick(xv, p[v], s[v], mv, dt, sensor_repeat[v])
            sensor_repeat[v], n_alerts[v] = log_faults(flags, k, sensor_repeat[v], alerts[v], n_alerts[v])
            motor_commands(xv, thrust_gain, cmd[v])
            ww[0, v], ww[1, v], ww[2, v], ww[3, v] = rb.motors_step(motors[v], cmd[v], dt, airframe)
            if k >= settle:
                record_lean(rec[v], k - settle, xv, roll, pitch, mv)
        w = rows_of(ww)
        total, tx, ty, tz, wn, we, wd = w[0], w[1], w[2], w[3], w[4], w[5], w[6]
        k1 = rb.rates(body, total, tx, ty, tz, wn, we, wd, airframe)
        rb.body_step(body, k1, total, tx, ty, tz, wn, we, wd, dt, airframe)
        for v in range(LANES):
            sensors_advance(sensor_state[v], sensor_config, navs[v][k + 1], dt)
            ww[4, v], ww[5, v], ww[6, v] = next_wind(winds[v], wind_noises[v], dryden[v], k, -state_rows[2, v])
        t += dt

