"""sim/lane_math.py: sin, cos, tan, asin, atan2 and hypot in lane operations — close to libm, and the
same bits for one vehicle and for four lanes.

The reference is numba's own ``math.*`` (glibc's libm, what a kernel called before), compiled over the
same samples; the error is counted in ulp of the reference.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from numba import njit

from sim import lane_math
from sim.lanes import lane, lanes

FUNCTIONS = ("sin", "cos", "tan", "atan2", "asin", "hypot")
ULP_BOUND = {"sin": 1, "cos": 1, "tan": 3, "atan2": 2, "asin": 2, "hypot": 1}


@njit(cache=True)
def _ours(xs, ys, out):
    for i in range(xs.size):
        out[0, i], out[1, i] = lane_math.sin_cos(xs[i])
        out[2, i] = lane_math.tan(xs[i])
        out[3, i] = lane_math.atan2(ys[i], xs[i])
        out[4, i] = lane_math.asin(ys[i])
        out[5, i] = lane_math.hypot(xs[i], ys[i])


@njit(cache=True)
def _ours_in_lanes(xs, ys, out):
    for i in range(0, xs.size, 4):
        x = lanes(xs[i], xs[i + 1], xs[i + 2], xs[i + 3])
        y = lanes(ys[i], ys[i + 1], ys[i + 2], ys[i + 3])
        s, c = lane_math.sin_cos(x)
        results = (s, c, lane_math.tan(x), lane_math.atan2(y, x), lane_math.asin(y), lane_math.hypot(x, y))
        for k in range(len(results)):
            for j in range(4):
                out[k, i + j] = lane(results[k], j)


@njit(cache=True, error_model="numpy")
def _libm(xs, ys, out):
    for i in range(xs.size):
        out[0, i], out[1, i] = math.sin(xs[i]), math.cos(xs[i])
        out[2, i] = math.tan(xs[i])
        out[3, i] = math.atan2(ys[i], xs[i])
        out[4, i] = math.asin(ys[i]) if abs(ys[i]) <= 1.0 else math.nan
        out[5, i] = math.hypot(xs[i], ys[i])


def _run(fn, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
    out = np.empty((len(FUNCTIONS), xs.size))
    with np.errstate(all="ignore"):
        fn(np.ascontiguousarray(xs, dtype=float), np.ascontiguousarray(ys, dtype=float), out)
    return out


def _ulp(got: np.ndarray, want: np.ndarray) -> np.ndarray:
    """|got − want| in ulp of want; 0 where both are NaN or equal, inf where only one is NaN."""
    with np.errstate(all="ignore"):
        err = np.abs(got - want) / np.spacing(np.abs(want))
    err[(got == want) | (np.isnan(got) & np.isnan(want))] = 0.0
    err[np.isnan(got) != np.isnan(want)] = np.inf
    return err


def _samples() -> dict[str, tuple[np.ndarray, np.ndarray]]:
    rng = np.random.default_rng(14)
    n = 40_000
    signs = np.where(rng.random(n) < 0.5, -1.0, 1.0)
    return {
        "attitude": (rng.uniform(-4.0, 4.0, n), rng.uniform(-1.0, 1.0, n)),
        "wide": (rng.uniform(-lane_math.REDUCED_MAX, lane_math.REDUCED_MAX, n), rng.uniform(-3.0, 3.0, n)),
        "tiny": (rng.uniform(-1e-3, 1e-3, n), rng.uniform(-1e-5, 1e-5, n)),
        "scales": (np.ldexp(rng.uniform(-1.0, 1.0, n), rng.integers(-80, 11, n)),
                   np.ldexp(rng.uniform(-1.0, 1.0, n), rng.integers(-80, 1, n))),
        # a multiple of π/2 plus a little: the reduction's cancellation, each quadrant
        "quadrants": ((rng.integers(-1000, 1000, n) * (math.pi / 2)) + rng.normal(0.0, 1e-7, n),
                      signs * (1.0 - rng.uniform(0.0, 1e-6, n))),  # asin near ±1
    }


@pytest.mark.parametrize("name", list(_samples()))
def test_each_function_is_within_its_ulp_bound_of_libm(name):
    xs, ys = _samples()[name]
    ours, libm = _run(_ours, xs, ys), _run(_libm, xs, ys)
    for k, fn in enumerate(FUNCTIONS):
        err = _ulp(ours[k], libm[k])
        assert err.max() <= ULP_BOUND[fn], (fn, name, err.max(), xs[err.argmax()], ys[err.argmax()])
    # not libm itself (a test that would pass on math.* unchanged says nothing), but close to it
    assert any((ours[k] != libm[k]).any() for k in range(len(FUNCTIONS)))


SPECIAL = [0.0, -0.0, math.inf, -math.inf, math.nan, 5e-324, -5e-324, 2.2e-308, 1e-300, 0.5, -0.5, 1.0, -1.0,
           math.pi / 2, -math.pi, 1599.9, 1600.1, -1e6, 1e200, -1e305, 1.7976931348623157e308]


def _special_pairs() -> tuple[np.ndarray, np.ndarray]:
    xs = np.array([a for a in SPECIAL for _ in SPECIAL])
    ys = np.array([b for _ in SPECIAL for b in SPECIAL])
    pad = (-xs.size) % 4
    return np.concatenate([xs, np.zeros(pad)]), np.concatenate([ys, np.zeros(pad)])


def test_zeros_infinities_nan_and_the_ranges_beyond_the_reduction_are_libms_or_within_the_bound():
    """atan2's octants and signs of zero, NaN and ±inf in any place, subnormals, arguments past
    REDUCED_MAX (libm's own) and at the largest doubles."""
    xs, ys = _special_pairs()
    ours, libm = _run(_ours, xs, ys), _run(_libm, xs, ys)
    for k, fn in enumerate(FUNCTIONS):
        err = _ulp(ours[k], libm[k])
        i = int(err.argmax())
        assert err[i] <= ULP_BOUND[fn], (fn, xs[i], ys[i], ours[k, i], libm[k, i])
        zero = libm[k] == 0.0
        np.testing.assert_array_equal(np.signbit(ours[k][zero]), np.signbit(libm[k][zero]))
    zeros = _run(_ours, np.array([-0.0, -0.0, 0.0, 0.0]), np.array([0.0, -0.0, -0.0, 0.0]))[3]
    assert list(zeros) == [math.pi, -math.pi, 0.0, 0.0] and list(np.signbit(zeros)) == [False, True, True, False]
    beyond = np.abs(xs) > lane_math.REDUCED_MAX
    np.testing.assert_array_equal(ours[0][beyond], libm[0][beyond])
    np.testing.assert_array_equal(ours[1][beyond], libm[1][beyond])


def test_exact_values_where_libm_gives_them():
    xs = np.array([0.0, -0.0, 1.0, -1.0])
    ours = _run(_ours, xs, np.array([1.0, -1.0, 0.0, -0.0]))
    assert list(ours[0, :2]) == [0.0, -0.0] and math.copysign(1.0, ours[0, 1]) < 0  # sin ±0 = ±0
    assert list(ours[1, :2]) == [1.0, 1.0]
    assert list(ours[4, :2]) == [math.pi / 2, -math.pi / 2]  # asin ±1
    assert list(ours[3]) == [math.pi / 2, -math.pi / 2, 0.0, -math.pi]  # atan2(1, 0), (−1, −0), (0, 1), (−0, −1)
    assert ours[5, 0] == 1.0 and ours[5, 2] == 1.0


@pytest.mark.parametrize("name", list(_samples()) + ["special"])
def test_four_lanes_are_the_scalar_results_to_the_bit(name):
    xs, ys = _special_pairs() if name == "special" else _samples()[name]
    scalar, in_lanes = _run(_ours, xs, ys), _run(_ours_in_lanes, xs, ys)
    np.testing.assert_array_equal(in_lanes.view(np.int64), scalar.view(np.int64))  # NaN payloads and −0 too


def test_the_constants_are_the_doubles_of_pi_and_atan():
    assert lane_math.PIO2_HI == math.pi / 2 and lane_math.PI_HI == math.pi and lane_math.ATAN_ONE_HI == math.pi / 4
    assert lane_math.ATAN_HALF_HI == math.atan(0.5) and lane_math.ATAN_QUARTER_HI == math.atan(0.25)
    assert lane_math.ATAN_3_QUARTERS_HI == math.atan(0.75)
    assert lane_math.TWO_OVER_PI == 2 / math.pi
    # π/2 in three parts, the first two of at most 33 significant bits (k × part exact for k < 2²⁰)
    for part in (lane_math.PIO2_1, lane_math.PIO2_2):
        mantissa, _ = math.frexp(part)
        assert (mantissa * 2 ** 33).is_integer()
    assert lane_math.PIO2_1 + lane_math.PIO2_2 == math.pi / 2
    assert abs(lane_math.PIO2_3) < 1e-20 and abs(lane_math.PIO2_LO) < 1e-16
