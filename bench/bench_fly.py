"""Benchmark: a headless hover at 1 kHz (observer, controllers, physics, recording).

Prints, side by side in one run, for DHGO with compensation, the PID baseline and the ESO:
- the compiled loop (app/headless/hover_loop.py, what ``gustguard fly`` runs): the loop alone and the whole
  ``fly_hover`` (wind/noise drawn beforehand, metrics after; margins off), × real time, µs/step;
- the per-tick path (``fly_hover(per_tick=True)``: ``SimVehicle.tick`` from Python per tick, the
  same compiled tick kernel), the baseline the compiled loop is measured against;
- ``fly_hover_batch``: vehicle-steps per second with the flights on all cores.
Wall and CPU time are both printed: on a shared box the wall time is the CPU time stretched by
the other jobs. Target: ≥ 100× real time; the batch ≥ 5 M vehicle-steps/s.

    python bench/bench_fly.py [--duration 60] [--batch 8] [--batch-duration 20]
"""
from __future__ import annotations

import argparse
import os
import time

from app.headless.fly import FlyConfig, fly_hover, fly_hover_batch


def timed(fn):
    w0, c0 = time.perf_counter(), time.process_time()
    out = fn()
    return out, time.perf_counter() - w0, time.process_time() - c0


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--per-tick-duration", type=float, default=10.0, help="simulated s of the per-tick baseline")
    ap.add_argument("--batch", type=int, default=8, help="flights in the batch")
    ap.add_argument("--batch-duration", type=float, default=20.0)
    args = ap.parse_args()
    fly_hover(FlyConfig(duration_s=6.0), True, with_margins=False)  # warm up: numba cache load, imports
    fly_hover(FlyConfig(duration_s=6.0), True, with_margins=False, per_tick=True)
    steps = args.duration * 1000.0
    print(f"headless hover at 1 kHz, {args.duration:g} s simulated (per-tick baseline: {args.per_tick_duration:g} s)")
    print(f"{'case':<24}{'path':<22}{'wall s':>8}{'cpu s':>8}{'× real (wall)':>15}{'× real (cpu)':>14}"
          f"{'µs/step cpu':>13}")
    for label, observer, comp in (("DHGO, compensation on", "dhgo", True), ("PID baseline", "dhgo", False),
                                  ("ESO, compensation on", "eso", True)):
        cfg = FlyConfig(duration_s=args.duration, observer=observer)
        run, wall, cpu = timed(lambda: fly_hover(cfg, comp, with_margins=False))
        loop = run["wall_seconds"]
        print(f"{label:<24}{'compiled, fly_hover':<22}{wall:8.2f}{cpu:8.2f}{args.duration / wall:15.1f}"
              f"{args.duration / cpu:14.1f}{cpu / steps * 1e6:13.2f}")
        print(f"{'':<24}{'compiled, loop only':<22}{loop:8.2f}{'':>8}{args.duration / loop:15.1f}")
        ptc = FlyConfig(duration_s=args.per_tick_duration, observer=observer)
        _, pwall, pcpu = timed(lambda: fly_hover(ptc, comp, with_margins=False, per_tick=True))
        psteps = args.per_tick_duration * 1000.0
        print(f"{'':<24}{'per tick (baseline)':<22}{pwall:8.2f}{pcpu:8.2f}{args.per_tick_duration / pwall:15.1f}"
              f"{args.per_tick_duration / pcpu:14.1f}{pcpu / psteps * 1e6:13.2f}"
              f"   compiled is {(pcpu / psteps) / (cpu / steps):.1f}× faster (cpu)")
    runs = [(FlyConfig(duration_s=args.batch_duration, seed=s), s % 2 == 0, False) for s in range(args.batch)]
    _, wall, cpu = timed(lambda: fly_hover_batch(runs, with_margins=False))
    vsteps = args.batch * args.batch_duration * 1000.0
    print(f"fly_hover_batch: {args.batch} flights × {args.batch_duration:g} s on {os.cpu_count()} CPUs: "
          f"{vsteps / wall / 1e6:.2f} M vehicle-steps/s wall, {vsteps / cpu / 1e6:.2f} M per CPU-second")


if __name__ == "__main__":
    main()
