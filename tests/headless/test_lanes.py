"""Four vehicles in lanes (sim/lanes.py, app/headless/lanes_loop.py) are the four scalar flights to the bit.

The same kernels compile for float64 and for ``Lane4``/``LaneRows``; every lane operation must be the
scalar IEEE operation, so the tests compare bits (``assert_array_equal`` and the sign of zeros and
NaNs), never closeness.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from numba import njit
from numba.core.errors import TypingError

from sim import rigid_body as rb
from sim.airframe import Airframe
from sim.lane_rows import rows_of
from sim.lanes import all_lanes, any_lane, lane, lane_count, lane_set, lanes, select

from app.control.kernels.layout import (F_ATT_DIVERGED, F_SENSOR, N_M, O_EST, P_OBS_KIND, P_POS_KIND, X_EST, X_OBS,
                                        X_REINIT)
from app.control.kernels.tick import tick
from app.control.kernels.tick_lanes import SAVED_ROWS, tick_lanes
from app.headless import fly as fly_module
from app.headless.fly import FlyConfig, build_vehicle, fly_hover, fly_hover_batch
from app.headless import hover_loop, lanes_loop
from app.sweep.grid import StudyFlyConfig

from tests.support.lanes_support import ticks_apart  # noqa: F401  (a fixture)


def _assert_same_bits(got: np.ndarray, want: np.ndarray) -> None:
    np.testing.assert_array_equal(got, want)  # NaN where NaN
    np.testing.assert_array_equal(np.signbit(got), np.signbit(want))  # -0.0 where -0.0


# -- the lane type ---------------------------------------------------------------------------------
@njit(cache=True)
def _lane_ops(a, b, out):
    """Row k of ``out``: operation k of a (4,) against b (4,), in lanes."""
    x, y = lanes(a[0], a[1], a[2], a[3]), lanes(b[0], b[1], b[2], b[3])
    results = (x + y, x - y, x * y, x / y, -x, abs(x), math.sqrt(x), 2.5 * x, x / 3.0, x - 1.0,
               math.sin(x), math.cos(x), math.tan(x), math.asin(y), math.exp(x), math.atan2(y, x),
               math.hypot(x, y), math.copysign(x, y), math.copysign(2.0, x), math.copysign(x, -1.0))
    for k in range(len(results)):
        for j in range(4):
            out[k, j] = lane(results[k], j)


@njit(cache=True, error_model="numpy")  # IEEE division by zero (inf, NaN), as in lanes; numba's default raises
def _scalar_ops(a, b, out):
    for j in range(4):
        x, y = a[j], b[j]
        results = (x + y, x - y, x * y, x / y, -x, abs(x), math.sqrt(x), 2.5 * x, x / 3.0, x - 1.0,
                   math.sin(x), math.cos(x), math.tan(x), math.asin(y), math.exp(x), math.atan2(y, x),
                   math.hypot(x, y), math.copysign(x, y), math.copysign(2.0, x), math.copysign(x, -1.0))
        for k in range(len(results)):
            out[k, j] = results[k]


@pytest.mark.parametrize("a, b", [
    ((0.3, -1.7, 2.0e-310, 7.25), (0.9, 0.4, -0.5, 1.0e300)),  # a subnormal, a huge value
    ((-0.0, 0.0, math.inf, math.nan), (-0.0, -0.0, 0.5, 0.1)),  # signed zeros, inf, NaN
    ((1.0e-8, 3.14159, -2.5, 700.0), (1.0, -1.0, 0.999999, 0.0)),  # exp near its overflow, asin's ends
])
def test_lane_arithmetic_and_functions_are_the_scalar_ones_lane_by_lane(a, b):
    a, b = np.array(a), np.array(b)
    got, want = np.empty((20, 4)), np.empty((20, 4))
    with np.errstate(all="ignore"):
        _lane_ops(a, b, got)
        _scalar_ops(a, b, want)
    _assert_same_bits(got, want)


def test_a_branch_on_a_lane_value_does_not_compile():
    """Four lanes have no one truth value: such a kernel must fail to compile, not pick one."""
    @njit
    def branchy(v):
        x = lanes(v, v, v, v)
        if x > 0.0:
            return 1.0
        return 0.0

    with pytest.raises(TypingError):
        branchy(1.0)


def test_rows_of_refuses_an_array_without_four_columns():
    @njit
    def first_row(array):
        return lane(rows_of(array)[0], 0)

    assert first_row(np.arange(8.0).reshape(2, 4)) == 0.0
    with pytest.raises(ValueError, match="4 columns"):
        first_row(np.zeros((4, 3)))


# -- the rigid body in lanes ---------------------------------------------------------------------------
@njit(cache=True)
def _rk4_in_lanes(rows, total, tx, ty, tz, wn, we, wd, dt, p, n):
    s = rows_of(rows)
    t4, x4 = lanes(total[0], total[1], total[2], total[3]), lanes(tx[0], tx[1], tx[2], tx[3])
    y4, z4 = lanes(ty[0], ty[1], ty[2], ty[3]), lanes(tz[0], tz[1], tz[2], tz[3])
    n4, e4, d4 = lanes(wn[0], wn[1], wn[2], wn[3]), lanes(we[0], we[1], we[2], we[3]), lanes(wd[0], wd[1], wd[2], wd[3])
    for _ in range(n):
        k1 = rb.rates(s, t4, x4, y4, z4, n4, e4, d4, p)
        rb.body_step(s, k1, t4, x4, y4, z4, n4, e4, d4, dt, p)


def test_four_rigid_bodies_stepped_in_lanes_are_the_four_scalar_ones_to_the_bit():
    """rb.rates and rb.body_step, the kernels every flight uses, compiled for lanes: each vehicle its
    own state, wrench and wind (a tumbling one among them), 3,000 RK4 steps."""
    rng = np.random.default_rng(7)
    p = rb.pack_airframe(Airframe())
    states = np.zeros((4, rb.N_STATE))
    states[:, 0:3] = rng.normal(0.0, 5.0, (4, 3))
    states[:, 3:6] = rng.normal(0.0, 2.0, (4, 3))
    states[:, 10:13] = rng.normal(0.0, 0.5, (4, 3))
    states[3, 10:13] = (6.0, -4.0, 2.0)
    q = rng.normal(0.0, 0.3, (4, 4))
    q[:, 0] += 1.0
    states[:, 6:10] = q / np.linalg.norm(q, axis=1)[:, None]
    args = [rng.uniform(5.0, 25.0, 4), *rng.normal(0.0, 0.05, (3, 4)), *rng.normal(0.0, 4.0, (3, 4))]
    rows = np.ascontiguousarray(states.T)
    _rk4_in_lanes(rows, *args, 0.001, p, 3000)
    for v in range(4):
        s = states[v]
        wrench_wind = [a[v] for a in args]
        for _ in range(3000):
            k1 = rb.rates(s, *wrench_wind, p)
            rb.body_step(s, k1, *wrench_wind, 0.001, p)
    _assert_same_bits(rows.T, states)
    assert np.abs(states[:, 0:3]).max() > 1.0  # they flew somewhere


# -- sweep flights in lanes --------------------------------------------------------------------------
def _summary(d: dict) -> dict:
    return {k: d[k] for k in ("attitude_rms_deg", "position_rms_m", "alerts")}


@pytest.mark.parametrize("turbulence", ["sines", "dryden"])
def test_sweep_flights_in_lanes_are_each_its_own_flight(turbulence, monkeypatch):
    """Six controller cases of one seed and wind (the PID among them, one observer diverging on every
    tick, past the loop's alert room): four fly in lanes, two alone; each summary is the flight's own."""
    lane_calls = []
    real = lanes_loop.fly_lanes
    monkeypatch.setattr(lanes_loop, "fly_lanes", lambda *a: lane_calls.append(1) or real(*a))
    common = {"duration_s": 7.0, "seed": 4, "turbulence": turbulence, "wind_speed_m_s": 10.0}
    runs = [(StudyFlyConfig(h=600.0, c=3.0, **common), True, False),  # diverges again and again
            (StudyFlyConfig(h=30.0, c=1.0, **common), False, False),
            (StudyFlyConfig(h=30.0, c=3.0, **common), True, False),
            (StudyFlyConfig(h=60.0, c=0.5, **common), True, True),
            (StudyFlyConfig(h=10.0, c=1.0, **common), True, False),
            (StudyFlyConfig(h=45.0, c=1.5, **common), True, False)]
    batch = fly_hover_batch(runs, workers=1, with_margins=False, summary_only=True)
    assert lane_calls == [1]
    assert len(batch[0]["alerts"]) > hover_loop.MAX_ALERT_EVENTS
    for (config, comp, pos), got in zip(runs, batch):
        assert _summary(got) == _summary(fly_hover(config, comp, pos, with_margins=False))


def test_flights_of_other_seeds_and_winds_share_lanes_and_stay_their_own(ticks_apart):
    """Lanes need one airframe, not one draw: four seeds, two winds and both turbulence models in one
    group, on two threads beside a second group; each flight is still its own, and its firmware
    ticks in lanes (tick_lanes) but for a few ticks at the start."""
    runs = [(FlyConfig(duration_s=6.0, seed=s, turbulence=t, wind_speed_m_s=w), comp, False)
            for s, t, w, comp in ((0, "sines", 6.1, True), (1, "dryden", 12.0, False), (2, "sines", 2.0, True),
                                  (3, "dryden", 4.0, True), (5, "gust", 8.0, False), (0, "sines", 6.1, False),
                                  (1, "dryden", 12.0, True), (2, "sines", 9.0, False))]
    batch = fly_hover_batch(runs, workers=2, with_margins=False, summary_only=True)
    for (config, comp, pos), got in zip(runs, batch):
        assert _summary(got) == _summary(fly_hover(config, comp, pos, with_margins=False))
    assert len(ticks_apart) == 2 and all(0 < a < 20 for a in ticks_apart), ticks_apart


def test_flights_of_other_observer_kinds_share_lanes_with_each_firmware_ticking_alone(ticks_apart):
    """tick_lanes runs one observer kind for the four lanes: a group that mixes kinds flies its RK4 in
    lanes but every tick of each firmware on its own, and each flight is still its own."""
    runs = [(FlyConfig(duration_s=6.0, seed=2, observer=kind), True, False)
            for kind in ("dhgo", "eso", "dhgo", "dhgo-sat")]
    batch = fly_hover_batch(runs, workers=1, with_margins=False, summary_only=True)
    for (config, comp, pos), got in zip(runs, batch):
        assert _summary(got) == _summary(fly_hover(config, comp, pos, with_margins=False))
    assert ticks_apart == [6000]


def test_only_flights_of_one_airframe_and_length_fly_in_lanes():
    from sim.plant_mismatch import PlantMismatch

    heavy = PlantMismatch(mass_scale=1.2)
    runs = [(FlyConfig(duration_s=6.0, seed=0), True, False), (FlyConfig(duration_s=6.0, seed=1), True, False),
            (FlyConfig(duration_s=6.0, seed=0, plant=heavy), True, False),  # another airframe
            (FlyConfig(duration_s=7.0, seed=0), True, False),  # another length
            (FlyConfig(duration_s=6.0, seed=2), False, False), (FlyConfig(duration_s=6.0, seed=3), True, True),
            (FlyConfig(duration_s=6.0, seed=0, plant=heavy), False, False)]
    flights = [fly_module._start(c, comp, pos, lean=True) for c, comp, pos in runs]
    cache = hover_loop.InputCache()
    jobs = [fly_module._compiled_job(c, f, cache) for (c, _, _), f in zip(runs, flights)]
    groups, alone = fly_module._lane_groups(jobs)
    assert groups == [[0, 1, 4, 5]] and alone == [2, 3, 6]
    mixed = [jobs[i] for i in (0, 1, 2, 4)]
    with pytest.raises(ValueError, match="one airframe"):
        lanes_loop.fly_lanes([j.inputs for j in mixed], [j.x for j in mixed], [j.p for j in mixed],
                             [j.s for j in mixed], mixed[0].settle, len(mixed[0].flight.rec),
                             [j.flight.rec for j in mixed])


# -- masks, select, min/max and the other branch-free operations --------------------------------------
@njit(cache=True)
def _mask_ops_lanes(a, b, out):
    """Row k of ``out``: branch-free operation k of a (4,) against b (4,), in lanes."""
    x, y = lanes(a[0], a[1], a[2], a[3]), lanes(b[0], b[1], b[2], b[3])
    results = (select(x < y, x, y), select(x <= y, 1.0, 0.0), select(x > y, x, -1.0), select(x >= 0.5, 2.0, y),
               select(x == y, 1.0, 0.0), select(x != y, 1.0, 0.0), select((x > 0.0) & (y > 0.0), x, y),
               select((x > 0.0) | (y > 0.0), x, y), select(math.isfinite(x), x, 7.0), math.ceil(x),
               x % 6.283185307179586, max(x, y), min(x, y), max(-1.0, min(1.0, x)), max(x, 0.5, y), min(y, x, 0.25),
               select(3 < x, 1.0, 0.0))
    for k in range(len(results)):
        for j in range(4):
            out[k, j] = lane(results[k], j)


@njit(cache=True)
def _mask_ops_scalar(a, b, out):
    for j in range(4):
        x, y = a[j], b[j]
        results = (x if x < y else y, 1.0 if x <= y else 0.0, x if x > y else -1.0, 2.0 if x >= 0.5 else y,
                   1.0 if x == y else 0.0, 1.0 if x != y else 0.0, x if x > 0.0 and y > 0.0 else y,
                   x if x > 0.0 or y > 0.0 else y, x if math.isfinite(x) else 7.0,
                   math.copysign(float(math.ceil(x)), x) if math.isfinite(x) else x,  # IEEE ceil keeps -0.0
                   x % 6.283185307179586, max(x, y), min(x, y), max(-1.0, min(1.0, x)),
                   max(x, 0.5, y), min(y, x, 0.25), 1.0 if 3 < x else 0.0)
        for k in range(len(results)):
            out[k, j] = results[k]


@pytest.mark.parametrize("a, b", [
    ((0.3, -1.7, 2.0, 7.25), (0.9, -1.7, -0.5, 1.0e300)),
    ((-0.0, 0.0, math.inf, math.nan), (0.0, -0.0, 0.5, 0.1)),  # signed zeros (min/max keep the first), inf, NaN
    ((-7.5, 13.0, -1.0e-300, 3.5), (math.nan, math.nan, -1.0e-300, 3.5)),  # NaN on the other side, wrap-arounds
])
def test_selects_masks_and_min_max_in_lanes_are_the_scalar_branches_lane_by_lane(a, b):
    a, b = np.array(a), np.array(b)
    got, want = np.empty((20, 4)), np.empty((20, 4))
    with np.errstate(all="ignore"):
        _mask_ops_lanes(a, b, got)
        _mask_ops_scalar(a, b, want)
    _assert_same_bits(got, want)


@njit(cache=True)
def _lane_reads(a, b):
    x, y = lanes(a[0], a[1], a[2], a[3]), lanes(b[0], b[1], b[2], b[3])
    m = x < y
    return any_lane(m), all_lanes(m), lane_set(m, 2), lane_count(x), any_lane(x > 1e9), all_lanes(x == x)


def test_reading_a_mask_and_a_loop_count_from_lanes():
    assert _lane_reads(np.array([1.0, 5.0, 0.0, 3.0]), np.array([2.0, 1.0, 1.0, 1.0])) == (True, False, True, 5,
                                                                                             False, True)
    assert _lane_reads(np.array([1.0, 2.0, 3.0, 4.0]), np.array([9.0, 9.0, 9.0, 9.0])) == (True, True, True, 4,
                                                                                             False, True)
    assert _lane_reads(np.array([1.0, 2.0, math.nan, 4.0]), np.array([0.0, 0.0, 0.0, 0.0]))[:2] == (False, False)


# -- the firmware's tick in lanes ------------------------------------------------------------------------
TICKS = 3000
NAN_TICKS = range(300, 305)  # lane 1 reads a NaN roll: its sensor fault path
DIVERGE_TICK = 600  # lane 2's roll δ̂ is forced far past its limit: the observer's divergence path
REINIT_TICK = 900  # lane 3 gets new observer gains: the first tick re-initialises on the measurement


def _measurements(dt: float) -> np.ndarray:
    """(TICKS, 4, N_M): four hovering vehicles' readings, each its own wobble; lane 0's yaw swings
    across ±π (the observers' and the loop's angle wrap)."""
    t = np.arange(TICKS) * dt
    m = np.zeros((TICKS, 4, N_M))
    for v in range(4):
        w = 2.0 + v
        m[:, v, 0] = t
        m[:, v, 1] = 0.05 * np.sin(w * t + v)
        m[:, v, 2] = -0.04 * np.cos(1.3 * w * t)
        m[:, v, 3] = (math.pi - 0.01 + 0.03 * np.sin(0.7 * w * t)) if v == 0 else 0.2 * v
        m[:, v, 4] = 0.05 * w * np.cos(w * t + v)
        m[:, v, 5] = 0.052 * w * np.sin(1.3 * w * t)
        m[:, v, 6] = 0.021 * w * np.cos(0.7 * w * t) if v == 0 else 0.0
        m[:, v, 7:10] = (0.3 * np.sin(0.5 * t + v))[:, None] * np.array([1.0, -0.5, 0.2])
        m[:, v, 10:13] = (0.15 * np.cos(0.5 * t + v))[:, None] * np.array([1.0, -0.5, 0.2])
    m[NAN_TICKS.start:NAN_TICKS.stop, 1, 1] = math.nan
    return m


@njit(cache=True)
def _ticks_in_lanes(x_rows, p_cols, s_cols, m_seq, dt, att_kind, pos_kind, flags_out):
    """The lanes loop's firmware flow (app/headless/lanes_loop.py) over a measurement sequence; how
    many ticks tick_lanes took."""
    p_rows, s_rows = np.ascontiguousarray(p_cols.T), np.ascontiguousarray(s_cols.T)
    m_rows, saved, x_one = np.empty((N_M, 4)), np.empty((SAVED_ROWS, 4)), np.empty(x_rows.shape[0])
    x, p, s, m, kept = rows_of(x_rows), rows_of(p_rows), rows_of(s_rows), rows_of(m_rows), rows_of(saved)
    taken = 0
    for k in range(m_seq.shape[0]):
        if k == DIVERGE_TICK:
            x_rows[X_OBS + O_EST, 2] = 1.0e6
        if k == REINIT_TICK:
            x_rows[X_REINIT, 3] = 1.0
        for v in range(4):
            for i in range(N_M):
                m_rows[i, v] = m_seq[k, v, i]
        if tick_lanes(x, p, s, m, dt, att_kind, pos_kind, kept):
            taken += 1
            continue
        for v in range(4):
            for i in range(x_rows.shape[0]):
                x_one[i] = x_rows[i, v]
            flags_out[k, v] = tick(x_one, p_cols[v], s_cols[v], m_seq[k, v], dt, False)
            for i in range(x_rows.shape[0]):
                x_rows[i, v] = x_one[i]
    return taken


@njit(cache=True)
def _ticks_alone(x, p, s, m_seq, dt, v, flags_out):
    for k in range(m_seq.shape[0]):
        if k == DIVERGE_TICK and v == 2:
            x[X_OBS + O_EST] = 1.0e6
        if k == REINIT_TICK and v == 3:
            x[X_REINIT] = 1.0
        flags_out[k, v] = tick(x, p, s, m_seq[k, v], dt, False)


@pytest.mark.parametrize("observer", ["dhgo", "dhgo-sat", "eso", "dhgo-lag"])
def test_four_firmware_ticks_in_lanes_are_the_four_scalar_ticks_to_the_bit(observer):
    """The PID, three observer gains of 1 to 3 Euler sub-steps a tick, position compensation on one;
    a sensor fault, a divergence and a re-initialisation in one lane each: tick_lanes does the
    common ticks, the scalar tick the others, and every lane is its vehicle's own 3,000 ticks."""
    runs = [(30.0, False, False), (10.0, True, False), (60.0, True, True), (130.0, True, False)]
    fcs = [build_vehicle(StudyFlyConfig(observer=observer, h=h, duration_s=10.0), comp, pos).fc
           for h, comp, pos in runs]
    xs, ps, ss = (np.stack([getattr(fc, a) for fc in fcs]) for a in ("x", "p", "s"))
    dt = 0.001
    m_seq = _measurements(dt)
    flags_lanes, flags_alone = np.zeros((TICKS, 4), dtype=np.int64), np.zeros((TICKS, 4), dtype=np.int64)
    x_rows = np.ascontiguousarray(xs.T)
    att_kind, pos_kind = int(ps[0, P_OBS_KIND]), int(ps[0, P_POS_KIND])
    with np.errstate(all="ignore"):
        taken = _ticks_in_lanes(x_rows, ps, ss, m_seq, dt, att_kind, pos_kind, flags_lanes)
        for v in range(4):
            _ticks_alone(xs[v], ps[v], ss[v], m_seq, dt, v, flags_alone)
    _assert_same_bits(x_rows.T, xs)
    np.testing.assert_array_equal(flags_lanes, flags_alone)
    assert flags_alone[NAN_TICKS.start, 1] & F_SENSOR and flags_alone[DIVERGE_TICK, 2] & F_ATT_DIVERGED
    assert np.abs(xs[:, X_EST:X_EST + 3]).max() > 0.01  # the observers estimate something
    # the common path is the rule: apart are the first ticks (observers fresh, what a tick derives
    # not kept yet), the faults and what follows them (a fade back in, new gains)
    assert TICKS - 60 < taken < TICKS - len(NAN_TICKS) - 1
