"""Benchmark: sweep throughput in vehicle-steps per second, measured side by side in one run —
one process, the local pool on all cores, and (with --ray) a local Ray — on the same grid, and
whether the three give the same cases. Target: ≥ 5 M vehicle-steps/s on a 2-core
machine (needs the compiled, batched tick; the per-tick Python path gives thousands).

    python bench/bench_sweep.py [--grid small|default] [--seeds N] [--duration 30] [--hs 30] [--cs 1] [--ray]
                                [--repeat N]

``--grid default`` (the figure to quote) flies ``gustguard sweep``'s own default grid — 6 wind
speeds × 2 turbulence models × (the PID + 15 DHGO (h, c) cases) — with ``--seeds`` (default 2)
seeds per case: 384 runs, 11.5 M vehicle-steps, whose 16 controller cases per (wind, seed) share
that seed's noise and wind as a real sweep's do. ``--grid small`` (the default, quick): one wind,
``--hs`` × ``--cs`` DHGO cases and the PID, ``--seeds`` (default 8) each.

(A short sweep measures the pool's start-up more than the flights: 8 seeds of 30 s are 480 k steps.)
"""
from __future__ import annotations

import argparse
import statistics

from app.sweep.cli import sweep_result
from app.sweep.grid import SweepOptions
from app.sweep.runner import default_workers

TARGET_STEPS_PER_S = 5.0e6  # the target on this 2-core machine


def _floats(text: str) -> tuple[float, ...]:
    return tuple(float(v) for v in text.split(","))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--grid", choices=("small", "default"), default="small",
                   help="small: one wind, --hs × --cs; default: gustguard sweep's default grid")
    p.add_argument("--seeds", type=int, default=None,
                   help="seeds per case (default 8 on the small grid, 2 on the default grid)")
    p.add_argument("--hs", type=_floats, default=(30.0,), help="observer h values, comma-separated (default 30)")
    p.add_argument("--cs", type=_floats, default=(1.0,), help="observer c values, comma-separated (default 1)")
    p.add_argument("--duration", type=float, default=30.0)
    p.add_argument("--ray", action="store_true", help="also on a local Ray started for the benchmark")
    p.add_argument("--repeat", type=int, default=1,
                   help="fly each mode this many times, the modes in turn (a shared box's speed wanders: the "
                        "rates of every round and each mode's median and best are printed)")
    args = p.parse_args()
    if args.repeat < 1:
        p.error("--repeat must be at least 1")
    if args.grid == "default":
        options = SweepOptions(seeds=args.seeds or 2, duration_s=args.duration)
    else:
        options = SweepOptions(wind_speeds_m_s=(6.0,), turbulences=("sines",), seeds=args.seeds or 8, hs=args.hs,
                               cs=args.cs, duration_s=args.duration)
    modes = [("1 process", dict(workers=1, ray=None)),
             (f"pool, {default_workers()} workers", dict(workers=default_workers(), ray=None))]
    if args.ray:
        modes.append(("Ray (local)", dict(workers=None, ray="local")))
    # numba loads its cached machine code on a process's first flight: fly once untimed, so that the
    # first mode measured does not carry it (forked pool workers inherit the loaded code)
    sweep_result(SweepOptions(wind_speeds_m_s=(2.0,), turbulences=("sines", "dryden"), seeds=1, hs=(30.0,),
                              cs=(1.0,), duration_s=5.5), workers=1, ray=None)
    results: dict[str, list[dict]] = {label: [] for label, _ in modes}
    for round_ in range(args.repeat):
        for label, kw in modes:
            r = sweep_result(options, **kw)
            results[label].append(r)
            rate = r["vehicle_steps"] / r["wall_seconds"]
            print(f"{label:>22}: {r['vehicle_steps']:,} vehicle-steps in {r['wall_seconds']:.1f} s = {rate:,.0f}/s"
                  + (f"  (round {round_ + 1})" if args.repeat > 1 else ""))
    rates = {label: sorted(r["vehicle_steps"] / r["wall_seconds"] for r in rs) for label, rs in results.items()}
    if args.repeat > 1:
        for label, rs in rates.items():
            print(f"{label:>22}: median {statistics.median(rs):,.0f}/s, best {rs[-1]:,.0f}/s over {len(rs)} rounds")
    best = max(rs[-1] for rs in rates.values())
    print(f"{'goal':>22}: 5,000,000/s; the fastest mode's best reaches {100 * best / TARGET_STEPS_PER_S:.1f} % of it")
    first_label = modes[0][0]
    base = statistics.median(rates[first_label])
    for label, _ in modes[1:]:
        same = all(r["cases"] == results[first_label][0]["cases"] for r in results[label])
        print(f"{label:>22}: {statistics.median(rates[label]) / base:.2f}× one process (medians); "
              f"cases identical: {same}")

if __name__ == "__main__":
    main()
