"""Four lean hover flights flown together in the lanes of one AVX register (sim/lanes.py): the
sweep's flights, four at a time.

The four flights have the same airframe, plant thrust gain, sensors, step and length; each has its
own controller, drawn inputs (noise rows, wind series or Dryden normals: often the same arrays, as
``hover_loop.InputCache`` hands them to a sweep's controller cases of one seed and wind), sensor
state, motors, Dryden filter and record. Each step, the four flights' sensors (``sim.sensors``) read
their true states in lanes, on each flight's own noise row; the four firmware ticks run at once
(``app.control.kernels.tick_lanes``: the firmware's own kernels compiled for lanes) whenever all
four are on the tick's common path, else each flight's scalar tick; the motors and the rigid bodies
(``sim.rigid_body.motors_step``, ``rates``, ``body_step``) step in lanes; each flight's wind is
stepped on its own (``hover_loop.next_wind``: a series row, or its Dryden filter). Every lane
operation is the scalar IEEE one, so each flight is its ``fly_loop`` flight to the bit
(``tests/headless/test_lanes.py``). The controller state of the four is kept as rows (a slot a row, a flight
a lane). Only the lean record (hover_loop.LEAN_COLUMNS) is kept.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from sim import rigid_body as rb
from sim.kernel import kernel
from sim.lane_rows import rows_of
from sim.lanes import LANES, lane
from sim.rigid_body import B_PD, B_PE, B_PN, B_QW, B_QX, B_QY, B_QZ, B_VD, B_VE, B_VN, B_WX, B_WY, B_WZ, N_MOTORS
from sim.sensors import NOISE_WIDTH, sensors_advance, sensors_measure
from sim.wind_series import WIND, WIND_D, WIND_E, WIND_N

from app.control.kernels.layout import M_PE, M_PN, N_M, N_X, P_OBS_KIND, P_POS_KIND, X_ETA_REF
from app.control.kernels.tick import tick
from app.control.kernels.tick_lanes import SAVED_ROWS, tick_lanes
from app.headless.hover_loop import (ALERT_COLUMNS, MAX_ALERT_EVENTS, WIND_SAMPLE_COLUMNS, HoverInputs, fly,
                                     log_faults, motor_commands, next_wind, record_lean)

WIND_ROWS = WIND.size  # wind north/east/down (sim.wind_series.WIND): one row a quantity, a lane a flight
NOISE_ROWS = NOISE_WIDTH  # a row of the sensors' normals (nav or measurement noise)


def compatible(a: HoverInputs, b: HoverInputs) -> bool:
    """Whether two flights' inputs let them fly in lanes together: the same airframe (the RK4 reads
    one), plant thrust gain, sensors and step."""
    return (a.thrust_gain == b.thrust_gain and a.dt_s == b.dt_s and np.array_equal(a.airframe, b.airframe)
            and np.array_equal(a.sensor_config, b.sensor_config))


def fly_lanes(inputs: list[HoverInputs], xs: list[np.ndarray], ps: list[np.ndarray], ss: list[np.ndarray],
              settle: int, n: int, recs: list[np.ndarray], stats: dict | None = None) -> list[np.ndarray]:
    """Four lean flights (``hover_loop.fly`` with ``lean``) whose inputs are ``compatible``: writes each
    flight's ``xs[v]``, ``ss[v]`` and ``recs[v]`` as its own flight would, and returns each one's alert
    events (tick, flags) rows. A flight with more alert events than the loop has room for is flown
    again alone with hover_loop.fly from its start (the same flight). ``stats``, if given, gets
    ``ticks_apart``: how many of the settle + n ticks ran each flight's firmware on its own (off
    tick_lanes's common path)."""
    if len(inputs) != LANES or not all(compatible(inputs[0], i) for i in inputs[1:]):
        raise ValueError(f"fly_lanes needs {LANES} flights of one airframe, sensors and step")
    if any(len(i.nav_noise) < settle + n + 1 or len(i.meas_noise) < settle + n + 1 for i in inputs):
        raise ValueError(f"fly_lanes: every flight's inputs must cover its {settle + n} ticks")
    first = inputs[0]
    x_rows = np.ascontiguousarray(np.stack(xs).T)
    p_cols, s_cols = np.stack(ps), np.stack(ss)
    kinds = {(p[P_OBS_KIND], p[P_POS_KIND]) for p in ps}
    att_kind, pos_kind = (int(k) for k in next(iter(kinds)))
    state_rows = np.ascontiguousarray(np.stack([i.state for i in inputs]).T)
    motor_rows = np.ascontiguousarray(np.stack([i.motors for i in inputs]).T)
    sensor_state = np.stack([i.sensor_state for i in inputs])
    dryden = np.stack([i.dryden for i in inputs])
    rec = np.empty((LANES, n, recs[0].shape[1]))
    alerts = np.zeros((LANES, MAX_ALERT_EVENTS, ALERT_COLUMNS), dtype=np.int64)
    n_alerts = np.zeros(LANES, dtype=np.int64)
    apart = _lanes_loop(x_rows, p_cols, s_cols, len(kinds) == 1, att_kind, pos_kind, state_rows, motor_rows,
                        first.airframe, first.sensor_config, sensor_state, tuple(i.nav_noise for i in inputs),
                        tuple(i.meas_noise for i in inputs), tuple(i.wind for i in inputs),
                        tuple(i.wind_noise for i in inputs), dryden, first.thrust_gain, first.dt_s, settle, n, rec,
                        alerts, n_alerts)
    if stats is not None:
        stats["ticks_apart"] = int(apart)
    out = []
    for v in range(LANES):
        if n_alerts[v] > alerts.shape[1]:
            _, events = fly(inputs[v], xs[v], ps[v], ss[v], settle, n, 1, recs[v], np.empty((1, rb.N_TRUTH)),
                            np.empty((1, WIND_SAMPLE_COLUMNS)), True)
            out.append(events)
            continue
        xs[v][:], ss[v][:], recs[v][:] = x_rows[:, v], s_cols[v], rec[v]
        out.append(alerts[v, :n_alerts[v]].copy())
    return out


@njit(cache=True, nogil=True)
def _lanes_loop(x_rows, p_cols, s_cols, lanes_tick, att_kind, pos_kind, state_rows, motor_rows, airframe,
                sensor_config, sensor_state, navs, meass, winds, wind_noises, dryden, thrust_gain, dt, settle, n, rec,
                alerts, n_alerts):
    """The four flights' ticks (navs, meass, winds, wind_noises: each flight's drawn inputs, a tuple of
    four; ``lanes_tick``: the four share their observer kinds ``att_kind``, ``pos_kind``, so their
    firmware can tick in lanes); counts each one's alert events into ``n_alerts``. Returns how many
    ticks ran each vehicle's firmware apart (tick_lanes off its common path)."""
    return _lanes_ticks(x_rows, p_cols, s_cols, np.ascontiguousarray(p_cols.T), np.ascontiguousarray(s_cols.T),
                        lanes_tick, att_kind, pos_kind, state_rows, motor_rows, airframe, sensor_config,
                        np.ascontiguousarray(sensor_state.T), navs, meass, winds, wind_noises, dryden, thrust_gain,
                        dt, settle, n, rec, alerts, n_alerts, np.empty(N_M), np.empty((N_M, LANES)), np.empty(N_X),
                        np.empty((SAVED_ROWS, LANES)), np.empty((N_MOTORS, LANES)), np.empty((WIND_ROWS, LANES)),
                        np.empty((NOISE_ROWS, LANES)), np.zeros(LANES, dtype=np.bool_))


@kernel(nogil=True)
def _gather(rows, arrays, k):
    """Row k of each flight's array (a tuple of four) into ``rows``, a column a flight."""
    for v in range(LANES):
        a = arrays[v]
        for j in range(a.shape[1]):
            rows[j, v] = a[k, j]


@kernel(nogil=True)
def _lanes_ticks(x_rows, p_cols, s_cols, p_rows, s_rows, lanes_tick, att_kind, pos_kind, state_rows, motor_rows,
                 airframe, sensor_config, sensor_rows, navs, meass, winds, wind_noises, dryden, thrust_gain, dt,
                 settle, n, rec, alerts, n_alerts, m_one, m_rows, x_one, saved, cmd_rows, wind_rows, noise_rows,
                 sensor_repeat):
    """_lanes_loop's ticks on its scratch arrays, a row a quantity and a lane a flight: the
    measurements ``m_rows``, the sensors' state ``sensor_rows``, the observers' slots ``saved``, the
    motor commands ``cmd_rows``, the wind ``wind_rows``, a noise row of each flight ``noise_rows``;
    one flight's measurement and state (``m_one``, ``x_one``) for its scalar tick."""
    body, motors, cmds, ws = rows_of(state_rows), rows_of(motor_rows), rows_of(cmd_rows), rows_of(wind_rows)
    x, p, s, m, kept = rows_of(x_rows), rows_of(p_rows), rows_of(s_rows), rows_of(m_rows), rows_of(saved)
    sensors, noise = rows_of(sensor_rows), rows_of(noise_rows)
    apart = 0
    t = 0.0
    for v in range(LANES):
        first = winds[v]
        wind_rows[WIND_N, v], wind_rows[WIND_E, v] = first[0, WIND_N], first[0, WIND_E]
        wind_rows[WIND_D, v] = first[0, WIND_D]
    for k in range(settle + n):
        roll, pitch, yaw = rb.quat_to_euler(body[B_QW], body[B_QX], body[B_QY], body[B_QZ])
        _gather(noise_rows, meass, k + 1)
        sensors_measure(sensors, sensor_config, noise, t, roll, pitch, yaw, body[B_WX], body[B_WY], body[B_WZ],
                        body[B_PN], body[B_PE], body[B_PD], body[B_VN], body[B_VE], body[B_VD], m)
        if not (lanes_tick and tick_lanes(x, p, s, m, dt, att_kind, pos_kind, kept)):
            apart += 1
            for v in range(LANES):
                for i in range(N_X):
                    x_one[i] = x_rows[i, v]
                for i in range(N_M):
                    m_one[i] = m_rows[i, v]
                flags = tick(x_one, p_cols[v], s_cols[v], m_one, dt, sensor_repeat[v])
                for i in range(N_X):
                    x_rows[i, v] = x_one[i]
                sensor_repeat[v], n_alerts[v] = log_faults(flags, k, sensor_repeat[v], alerts[v], n_alerts[v])
        if k >= settle:
            for v in range(LANES):
                record_lean(rec[v], k - settle, x_rows[X_ETA_REF, v], x_rows[X_ETA_REF + 1, v], lane(roll, v),
                            lane(pitch, v), m_rows[M_PN, v], m_rows[M_PE, v])
        motor_commands(x, thrust_gain, cmds)
        total, tx, ty, tz = rb.motors_step(motors, cmds, dt, airframe)
        wn, we, wd = ws[WIND_N], ws[WIND_E], ws[WIND_D]
        k1 = rb.rates(body, total, tx, ty, tz, wn, we, wd, airframe)
        rb.body_step(body, k1, total, tx, ty, tz, wn, we, wd, dt, airframe)
        _gather(noise_rows, navs, k + 1)
        sensors_advance(sensors, sensor_config, noise, dt)
        for v in range(LANES):
            wind_rows[WIND_N, v], wind_rows[WIND_E, v], wind_rows[WIND_D, v] = next_wind(
                winds[v], wind_noises[v], dryden[v], k, -state_rows[B_PD, v])
        t += dt
    return apart
