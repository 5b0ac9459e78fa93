"""Benchmark: four vehicles in the lanes of one AVX register (sim/lanes.py) against one vehicle after
another, side by side in one run.

1. The rigid body's RK4 step (``sim.rigid_body.rates`` + ``body_step``, the kernels every flight
   uses, compiled once for float64 and once for ``LaneRows``): ns per vehicle-step, the ratio, and
   whether the four lanes are the four scalar flights to the bit (each lane its own wind and wrench).
2. The transcendental functions a vehicle-step calls (sin, cos, tan, asin, atan2, hypot) on four lanes:
   the scalar libm once a lane (what ``math.sin`` on a Lane4 does), ``sim/lane_math.py`` (what the
   kernels call: the same bits for one vehicle and for four lanes) and glibc's 4-lane AVX2 versions in
   ``libmvec`` (``_ZGVdN4v_sin``, …, called here from numba): ns per value, the ratios, and how far the
   last two are from the scalar libm (in ulp).

    python bench/bench_lanes.py [--steps 20000]
"""
from __future__ import annotations

import argparse
import ctypes.util
import math
import time

import numpy as np
from llvmlite import binding as llvm
from llvmlite import ir
from numba import njit
from numba.core import cgutils
from numba.core.typing import signature
from numba.extending import intrinsic

from sim import lane_math
from sim import rigid_body as rb
from sim.airframe import Airframe
from sim.lane_rows import rows_of
from sim.lanes import lane, lane4, lanes

_V4 = ir.VectorType(ir.DoubleType(), 4)


# -- 1. the RK4 step -------------------------------------------------------------------------------
@njit
def _rk4_lanes(rows, total, tx, ty, tz, wn, we, wd, dt, p, n):
    s = rows_of(rows)
    t4, x4 = lanes(total[0], total[1], total[2], total[3]), lanes(tx[0], tx[1], tx[2], tx[3])
    y4, z4 = lanes(ty[0], ty[1], ty[2], ty[3]), lanes(tz[0], tz[1], tz[2], tz[3])
    n4 = lanes(wn[0], wn[1], wn[2], wn[3])
    e4, d4 = lanes(we[0], we[1], we[2], we[3]), lanes(wd[0], wd[1], wd[2], wd[3])
    for _ in range(n):
        k1 = rb.rates(s, t4, x4, y4, z4, n4, e4, d4, p)
        rb.body_step(s, k1, t4, x4, y4, z4, n4, e4, d4, dt, p)


@njit
def _rk4_scalar(states, total, tx, ty, tz, wn, we, wd, dt, p, n):
    for v in range(states.shape[0]):
        s = states[v]
        for _ in range(n):
            k1 = rb.rates(s, total[v], tx[v], ty[v], tz[v], wn[v], we[v], wd[v], p)
            rb.body_step(s, k1, total[v], tx[v], ty[v], tz[v], wn[v], we[v], wd[v], dt, p)


def _vehicles(rng: np.random.Generator) -> tuple[np.ndarray, list[np.ndarray]]:
    states = np.zeros((4, rb.N_STATE))
    states[:, 3:6] = rng.normal(0.0, 1.0, (4, 3))
    states[:, 10:13] = rng.normal(0.0, 0.3, (4, 3))
    q = rng.normal(0.0, 0.1, (4, 4))
    q[:, 0] += 1.0
    states[:, 6:10] = q / np.linalg.norm(q, axis=1)[:, None]
    wrench_and_wind = [rng.uniform(10.0, 20.0, 4), *(rng.normal(0.0, 0.02, (2, 4))), rng.normal(0.0, 0.005, 4),
                       *(rng.normal(0.0, 3.0, (2, 4))), rng.normal(0.0, 0.3, 4)]
    return states, wrench_and_wind


def _best_ns(run, values: int, repeats: int = 5) -> float:
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        run()
        best = min(best, (time.perf_counter() - t0) / values * 1e9)
    return best


def bench_rk4(steps: int) -> None:
    p = rb.pack_airframe(Airframe())
    states, args = _vehicles(np.random.default_rng(2))
    rows = np.ascontiguousarray(states.T)
    a, b = rows.copy(), states.copy()
    _rk4_lanes(a, *args, 0.001, p, 2000)
    _rk4_scalar(b, *args, 0.001, p, 2000)
    same = np.array_equal(a.T, b)
    t_lanes = _best_ns(lambda: _rk4_lanes(rows.copy(), *args, 0.001, p, steps), 4 * steps)
    t_scalar = _best_ns(lambda: _rk4_scalar(states.copy(), *args, 0.001, p, steps), 4 * steps)
    print(f"RK4 step of the rigid body, 4 vehicles, {steps:,} steps each, ns per vehicle-step:")
    print(f"  one vehicle after another  {t_scalar:7.1f}")
    print(f"  four in lanes              {t_lanes:7.1f}   {t_scalar / t_lanes:.2f}x faster")
    print(f"  after 2,000 steps the lanes are the scalar flights to the bit: {same}")


# -- 2. transcendental functions ---------------------------------------------------------------------
def _libmvec_call(symbol: str, n_args: int):
    """A numba intrinsic calling glibc's 4-lane AVX2 function ``symbol`` on Lane4 arguments."""
    def codegen(context, builder, sig, args):
        fn = cgutils.get_or_insert_function(builder.module, ir.FunctionType(_V4, [_V4] * n_args), symbol)
        return builder.call(fn, list(args))

    if n_args == 1:
        def typer(typingctx, a):
            return signature(lane4, lane4), codegen
    else:
        def typer(typingctx, a, b):
            return signature(lane4, lane4, lane4), codegen
    return intrinsic(typer)


_FUNCTIONS = (("sin", 1), ("cos", 1), ("tan", 1), ("asin", 1), ("atan2", 2), ("hypot", 2))


def _libmvec_available() -> bool:
    path = ctypes.util.find_library("mvec")
    if path is None or "avx2" not in llvm.get_host_cpu_features().flatten():
        return False
    llvm.load_library_permanently(path)
    return True


@njit
def _per_lane(x, y, out):
    for i in range(0, x.shape[0], 4):
        a, b = lanes(x[i], x[i + 1], x[i + 2], x[i + 3]), lanes(y[i], y[i + 1], y[i + 2], y[i + 3])
        r = (math.sin(a), math.cos(a), math.tan(a), math.asin(b), math.atan2(b, a), math.hypot(a, b))
        for k in range(len(r)):
            for j in range(4):
                out[k, i + j] = lane(r[k], j)


@njit
def _lane_math(x, y, out):
    for i in range(0, x.shape[0], 4):
        a, b = lanes(x[i], x[i + 1], x[i + 2], x[i + 3]), lanes(y[i], y[i + 1], y[i + 2], y[i + 3])
        s, c = lane_math.sin_cos(a)
        r = (s, c, lane_math.tan(a), lane_math.asin(b), lane_math.atan2(b, a), lane_math.hypot(a, b))
        for k in range(len(r)):
            for j in range(4):
                out[k, i + j] = lane(r[k], j)


def _libmvec_kernel():
    vec = {name: _libmvec_call(f"_ZGVdN4{'v' * n}_{name}", n) for name, n in _FUNCTIONS}
    sin4, cos4, tan4, asin4, atan24, hypot4 = (vec[name] for name, _ in _FUNCTIONS)

    @njit
    def vector(x, y, out):
        for i in range(0, x.shape[0], 4):
            a, b = lanes(x[i], x[i + 1], x[i + 2], x[i + 3]), lanes(y[i], y[i + 1], y[i + 2], y[i + 3])
            r = (sin4(a), cos4(a), tan4(a), asin4(b), atan24(b, a), hypot4(a, b))
            for k in range(len(r)):
                for j in range(4):
                    out[k, i + j] = lane(r[k], j)
    return vector


def bench_transcendental() -> None:
    rng = np.random.default_rng(1)
    x, y = rng.uniform(-3.0, 3.0, 4096), rng.uniform(-1.0, 1.0, 4096)
    variants = [("scalar libm, lane by lane (numba's math.*)", _per_lane),
                ("sim/lane_math.py, 4 lanes at once", _lane_math)]
    if _libmvec_available():
        variants.append(("glibc's libmvec, 4 lanes a call (AVX2)", _libmvec_kernel()))
    else:
        print("libmvec or AVX2 not on this machine: its comparison is left out")
    outs, times = [], []
    for _, kernel in variants:
        out = np.empty((len(_FUNCTIONS), x.size))
        kernel(x, y, out)
        outs.append(out)
        times.append(_best_ns(lambda: [kernel(x, y, out) for _ in range(50)], 50 * len(_FUNCTIONS) * x.size))
    print(f"{', '.join(name for name, _ in _FUNCTIONS)} on 4,096 values each, ns per value:")
    for i, ((label, _), t) in enumerate(zip(variants, times)):
        print(f"  {label:<44} {t:6.2f}" + (f"   {times[0] / t:.2f}x faster" if i else ""))
    for (label, _), got_all in list(zip(variants, outs))[1:]:
        print(f"  {label.split(',')[0]} against the scalar libm:")
        for k, (name, _) in enumerate(_FUNCTIONS):
            ref, got = outs[0][k], got_all[k]
            ulp = np.abs(got - ref) / np.spacing(np.abs(ref))
            print(f"    {name:6s} {np.mean(got != ref) * 100:5.1f} % of values differ, at most {ulp.max():.0f} ulp")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=20000, help="RK4 steps a vehicle")
    args = ap.parse_args()
    if args.steps < 1:
        ap.error("--steps must be at least 1")
    bench_rk4(args.steps)
    bench_transcendental()


if __name__ == "__main__":
    main()
