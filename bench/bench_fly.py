"""Benchmark: a headless 60 s hover at 1 kHz (observer, controllers, physics) on one core.

Prints the real-time factor and µs per step for DHGO with compensation, the PID baseline and
the ESO, and — as the same-process baseline — the per-step cost with the physics step run as
plain Python (numba's ``py_func``) instead of compiled. Target (issue 2): ≥ 20× real time.

    python bench/bench_fly.py [--duration 60]
"""
from __future__ import annotations

import argparse
import time

from sim import rigid_body

from app.headless import FlyConfig, build_vehicle, fly_hover


COMPILED = ("step", "derivative", "rotor_wrench", "quat_to_euler", "euler_rates_and_accel")


def us_per_tick(config: FlyConfig, ticks: int) -> float:
    v = build_vehicle(config, True)
    for _ in range(200):
        v.tick()
    t0 = time.perf_counter()
    for _ in range(ticks):
        v.tick()
    return (time.perf_counter() - t0) / ticks * 1e6


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--duration", type=float, default=60.0)
    args = ap.parse_args()
    fly_hover(FlyConfig(duration_s=6.0), True)  # warm up: numba cache load, imports
    print(f"headless hover, {args.duration:g} s simulated at 1 kHz (metrics recorded at every step)")
    print(f"{'case':<28}{'wall s':>8}{'× real time':>13}{'µs/step':>9}")
    for label, observer, comp in (("DHGO, compensation on", "dhgo", True), ("PID baseline", "dhgo", False),
                                  ("ESO, compensation on", "eso", True)):
        cfg = FlyConfig(duration_s=args.duration, observer=observer)
        run = fly_hover(cfg, comp)
        recorded = args.duration - 5.0  # fly_hover times the recorded part after settling
        wall = run["wall_seconds"] * args.duration / recorded
        print(f"{label:<28}{wall:8.2f}{args.duration / wall:13.1f}{wall / args.duration * 1e3:9.1f}")
    cfg = FlyConfig(duration_s=10.0)
    compiled = us_per_tick(cfg, 5000)
    compiled_fns = {name: getattr(rigid_body, name) for name in COMPILED}
    for name, fn in compiled_fns.items():
        setattr(rigid_body, name, fn.py_func)  # the same physics, interpreted
    try:
        interpreted = us_per_tick(cfg, 1000)
    finally:
        for name, fn in compiled_fns.items():
            setattr(rigid_body, name, fn)
    print(f"tick loop only: compiled physics {compiled:.1f} µs/step, interpreted physics {interpreted:.1f} µs/step "
          f"(compiling the physics is {interpreted / compiled:.1f}× faster)")


if __name__ == "__main__":
    main()
