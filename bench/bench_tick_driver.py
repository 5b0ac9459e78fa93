"""What the one tick driver costs: ``SimVehicle.tick`` (app/control/tick_driver.py, with and without
its hooks) against the same measure → control → step written inline, in the same process, on two
vehicles of one configuration (the seed's wind, 1 kHz), interleaved in blocks so that load falls on
both alike. Prints µs per tick (median of the blocks) and the ratios to the inline sequence.

    PYTHONPATH=. nice -n 10 python bench/bench_tick_driver.py [--blocks 15] [--ticks 2000]
"""
from __future__ import annotations

import argparse
import os
import statistics
import time

from app.control.firmware import Setpoint
from app.headless.fly import FlyConfig, build_vehicle


def _inline(v, n: int) -> None:
    sim, fc, dt = v.sim, v.fc, v.dt_s
    for _ in range(n):
        m = sim.measure()
        v.measurement = m
        sim.step(fc.update(m, dt))


def _driver(v, n: int) -> None:
    tick = v.tick
    for _ in range(n):
        tick()


def _hooks(v, n: int) -> None:
    sp = v.fc.setpoint
    reference, override, recorder = (lambda: sp), (lambda m: m), (lambda m: None)
    tick = v.tick
    for _ in range(n):
        tick(reference, override, recorder)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--blocks", type=int, default=15)
    ap.add_argument("--ticks", type=int, default=2000)
    args = ap.parse_args()
    cfg = FlyConfig(duration_s=60.0)
    ways = {"inline": _inline, "driver": _driver, "driver+hooks": _hooks}
    vehicles = {name: build_vehicle(cfg, True) for name in ways}
    for name, v in vehicles.items():  # warm: compiled code loaded, the start-up transient flown
        v.fc.setpoint = Setpoint(position_ned_m=(0.0, 0.0, -10.0))
        ways[name](v, 2000)
    us: dict[str, list[float]] = {name: [] for name in ways}
    for _ in range(args.blocks):
        for name, fly in ways.items():
            t0 = time.perf_counter()
            fly(vehicles[name], args.ticks)
            us[name].append((time.perf_counter() - t0) / args.ticks * 1e6)
    base = statistics.median(us["inline"])
    print(f"load average {os.getloadavg()[0]:.1f}; {args.blocks} blocks of {args.ticks} ticks each")
    for name, xs in us.items():
        med = statistics.median(xs)
        print(f"{name:>13}: {med:6.1f} µs/tick (blocks {min(xs):.1f}..{max(xs):.1f})  ×{med / base:.3f} of inline")


if __name__ == "__main__":
    main()
