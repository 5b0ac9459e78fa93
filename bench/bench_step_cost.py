"""Benchmark: where one vehicle-step's time goes in a compiled hover flight, measured side by side
in one run — the whole loop (app/headless/hover_loop.fly_loop, full record and the sweep's lean record;
four sweep flights of one seed and wind in lanes, app/headless/lanes_loop.py), and each part alone in a compiled loop of the same length: the sensors, the firmware's tick, the
rigid-body step (with the wind), and the inputs drawn beforehand (noise rows; the wind's series, or
the Dryden wind's normals). Printed in µs of CPU per step and against the budget of the sweep goal
(5 M vehicle-steps/s on 2 cores = 0.4 µs per step per core).

    python bench/bench_step_cost.py [--duration 30] [--turbulence sines|dryden]
"""
from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np
from numba import njit

from app.control.kernels.layout import N_M
from app.control.kernels.tick import tick
from app.headless import hover_loop
from app.headless.fly import FlyConfig, _compiled_job, _fly_lane_group, _start
from sim import rigid_body as rb
from sim.noise import GaussianStream
from sim.sensors import sensors_advance, sensors_measure

SHARED_CASES = 16  # the default sweep grid's controller cases of one seed and wind (the PID, 5 h × 3 c)
BUDGET_US = 2 / 5.0e6 * 1e6  # µs per step per core at 5 M steps/s on 2 cores


@njit(cache=True)
def _physics_only(state, motors, airframe, wind, wind_noise, dryden, dt, n):
    cmd = motors.copy()
    wn, we, wd = wind[0, 0], wind[0, 1], wind[0, 2]
    for k in range(n):
        rb.step_untracked(state, motors, cmd, wn, we, wd, dt, airframe)
        wn, we, wd = hover_loop.next_wind(wind, wind_noise, dryden, k, -state[2])
    return state[0]


@njit(cache=True)
def _sensors_only(sensor_state, sensor_config, meas, nav, state, dt, n):
    m = np.empty(N_M)
    t = 0.0
    for k in range(n):
        roll, pitch, yaw = rb.quat_to_euler(state[6], state[7], state[8], state[9])
        sensors_measure(sensor_state, sensor_config, meas[k + 1], t, roll, pitch, yaw, state[10], state[11],
                        state[12], state[0], state[1], state[2], state[3], state[4], state[5], m)
        sensors_advance(sensor_state, sensor_config, nav[k + 1], dt)
        t += dt
    return m


@njit(cache=True)
def _tick_only(x, p, s, m, dt, n):
    flags = 0
    for _ in range(n):
        flags |= tick(x, p, s, m, dt, False)
    return flags


REPEATS = 3  # each figure is the best of this many runs, in CPU time of the calling thread


def _per_step_us(fn, steps: int) -> float:
    """µs of this thread's CPU per step (the best of REPEATS runs: other jobs on the box stretch the
    wall clock, not the CPU time)."""
    best = float("inf")
    for _ in range(REPEATS):
        t0 = time.thread_time()
        fn()
        best = min(best, time.thread_time() - t0)
    return best / steps * 1e6


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=30.0)
    ap.add_argument("--turbulence", default="sines", choices=("sines", "dryden"))
    args = ap.parse_args()
    config = FlyConfig(duration_s=args.duration, turbulence=args.turbulence)
    steps = int(round(config.duration_s * config.rate_hz))

    def whole_loop(lean: bool) -> float:
        f = _start(config, True, False, lean=lean)
        _compiled_job(config, f)()  # compiles or loads the cache
        jobs = iter([_compiled_job(config, _start(config, True, False, lean=lean)) for _ in range(REPEATS)])
        return _per_step_us(lambda: next(jobs)(), steps)

    def four_in_lanes() -> float:
        """Four lean flights of one seed and wind (the PID and three DHGO gains) flown in lanes, per
        vehicle-step (app/headless/lanes_loop.py)."""
        def group():
            cache = hover_loop.InputCache()
            runs = [(dataclasses.replace(config, h=h), comp) for h, comp in ((30.0, False), (10.0, True),
                                                                              (30.0, True), (45.0, True))]
            return [_compiled_job(c, _start(c, comp, False, lean=True), cache) for c, comp in runs]

        _fly_lane_group(group())  # compiles or loads the cache
        groups = iter([group() for _ in range(REPEATS)])
        return _per_step_us(lambda: _fly_lane_group(next(groups)), 4 * steps)

    full, lean, lanes = whole_loop(False), whole_loop(True), four_in_lanes()
    sim = _start(config, True, False).vehicle.sim
    inputs = hover_loop.prepare(sim, steps)
    fc = _start(config, True, False).vehicle.fc
    hover = sim.state.copy()
    m = _sensors_only(inputs.sensor_state.copy(), inputs.sensor_config, inputs.meas_noise, inputs.nav_noise, hover,
                      inputs.dt_s, 1)
    _physics_only(hover.copy(), inputs.motors.copy(), inputs.airframe, inputs.wind, inputs.wind_noise,
                  inputs.dryden.copy(), inputs.dt_s, 1)
    _tick_only(fc.x.copy(), fc.p, fc.s, m, inputs.dt_s, 1)
    n = steps - 1
    parts = {
        "sensors (measure + advance)": _per_step_us(lambda: _sensors_only(
            inputs.sensor_state.copy(), inputs.sensor_config, inputs.meas_noise, inputs.nav_noise, hover.copy(),
            inputs.dt_s, n), n),
        "firmware tick": _per_step_us(lambda: _tick_only(fc.x.copy(), fc.p, fc.s, m, inputs.dt_s, n), n),
        "rigid body + motors (RK4), wind": _per_step_us(lambda: _physics_only(
            hover.copy(), inputs.motors.copy(), inputs.airframe, inputs.wind, inputs.wind_noise,
            inputs.dryden.copy(), inputs.dt_s, n), n),
        "noise rows (drawn before)": _per_step_us(lambda: (GaussianStream.rows_for(1, 6, steps + 1),
                                                           GaussianStream.rows_for(2, 6, steps + 1)), steps),
        f"wind ({args.turbulence}, drawn before)": _per_step_us(lambda: hover_loop._draw_wind(
            type(sim._wind), sim.config, steps), steps),
    }
    print(f"{steps:,} steps of a {args.turbulence} hover at 1 kHz, µs per vehicle-step (one core):")
    print(f"  {'whole loop, full record':<38} {full:6.2f}")
    print(f"  {'whole loop, the sweep record':<38} {lean:6.2f}")
    print(f"  {'four sweep flights in lanes, each':<38} {lanes:6.2f}  ({lean / lanes:.2f}× the one-flight loop)")
    for label, us in parts.items():
        print(f"  {label:<38} {us:6.2f}")
    inputs_us = parts["noise rows (drawn before)"] + parts[f"wind ({args.turbulence}, drawn before)"]
    total = lanes + inputs_us / SHARED_CASES
    label = f"a sweep flight (lanes + inputs / {SHARED_CASES})"
    print(f"  {label:<38} {total:6.2f}  = {2 / total:.2f} M steps/s on 2 cores"
          f" at best (the inputs drawn once for the {SHARED_CASES} controller cases of a seed and wind; the Python"
          " around each run not counted)")
    print(f"  {'goal budget (5 M/s on 2 cores)':<38} {BUDGET_US:6.2f}  ({total / BUDGET_US:.2f}× it)")


if __name__ == "__main__":
    main()
