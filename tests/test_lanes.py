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
from sim.lanes import lane, lanes, rows_of

from app.headless import fly as fly_module
from app.headless.fly import FlyConfig, fly_hover, fly_hover_batch
from app.headless import hover_loop, lanes_loop
from app.sweep.grid import StudyFlyConfig


def _assert_same_bits(got: np.ndarray, want: np.ndarray) -> None:
    np.testing.assert_array_equal(got, want)  # NaN where NaN
    np.testing.assert_array_equal(np.signbit(got), np.signbit(want))  # -0.0 where -0.0


# -- the lane type ---------------------------------------------------------------------------------
@njit
def _lane_ops(a, b, out):
    """Row k of ``out``: operation k of a (4,) against b (4,), in lanes."""
    x, y = lanes(a[0], a[1], a[2], a[3]), lanes(b[0], b[1], b[2], b[3])
    results = (x + y, x - y, x * y, x / y, -x, abs(x), math.sqrt(x), 2.5 * x, x / 3.0, x - 1.0,
               math.sin(x), math.cos(x), math.tan(x), math.asin(y), math.exp(x), math.atan2(y, x),
               math.hypot(x, y))
    for k in range(len(results)):
        for j in range(4):
            out[k, j] = lane(results[k], j)


@njit(error_model="numpy")  # IEEE division by zero (inf, NaN), as in lanes; numba's default raises
def _scalar_ops(a, b, out):
    for j in range(4):
        x, y = a[j], b[j]
        results = (x + y, x - y, x * y, x / y, -x, abs(x), math.sqrt(x), 2.5 * x, x / 3.0, x - 1.0,
                   math.sin(x), math.cos(x), math.tan(x), math.asin(y), math.exp(x), math.atan2(y, x),
                   math.hypot(x, y))
        for k in range(len(results)):
            out[k, j] = results[k]


@pytest.mark.parametrize("a, b", [
    ((0.3, -1.7, 2.0e-310, 7.25), (0.9, 0.4, -0.5, 1.0e300)),  # a subnormal, a huge value
    ((-0.0, 0.0, math.inf, math.nan), (-0.0, -0.0, 0.5, 0.1)),  # signed zeros, inf, NaN
    ((1.0e-8, 3.14159, -2.5, 700.0), (1.0, -1.0, 0.999999, 0.0)),  # exp near its overflow, asin's ends
])
def test_lane_arithmetic_and_functions_are_the_scalar_ones_lane_by_lane(a, b):
    a, b = np.array(a), np.array(b)
    got, want = np.empty((17, 4)), np.empty((17, 4))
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
@njit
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


def test_flights_of_other_seeds_and_winds_share_lanes_and_stay_their_own():
    """Lanes need one airframe, not one draw: four seeds, two winds and both turbulence models in one
    group, on two threads beside a second group; each flight is still its own."""
    runs = [(FlyConfig(duration_s=6.0, seed=s, turbulence=t, wind_speed_m_s=w), comp, False)
            for s, t, w, comp in ((0, "sines", 6.1, True), (1, "dryden", 12.0, False), (2, "sines", 2.0, True),
                                  (3, "dryden", 4.0, True), (5, "gust", 8.0, False), (0, "sines", 6.1, False),
                                  (1, "dryden", 12.0, True), (2, "sines", 9.0, False))]
    batch = fly_hover_batch(runs, workers=2, with_margins=False, summary_only=True)
    for (config, comp, pos), got in zip(runs, batch):
        assert _summary(got) == _summary(fly_hover(config, comp, pos, with_margins=False))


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
