"""Robustness study: which controller keeps flying well when the airframe is not what it thinks,
and who wins *at equal delay margin* (issue 15).

1. Plant motor lag sweep (the controller always assumes 20 ms): attitude RMS / nav-position RMS of
   the default PID, a strong-integrator PID, the paper's DHGO, the ESO and the lag-learning DHGO.
2. Equal delay margin: a grid of PIDs (rate_ki, rate_kd) and DHGOs (h, c) — and the lag-learning
   DHGO — each with its airframe delay margin from ``app/control/margins.py`` (the extra sensor/ESC
   delay the linearised loop tolerates, on the nominal plant) and its attitude RMS flown in the
   seed's wind; for each margin floor, the best of each family that keeps at least that margin.

Usage: python bench/bench_robustness.py [--seed 5] [--duration 30] [--workers 2] [--json out.json]
(about 70 hover flights; a few minutes on two free cores).
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from sim.plant_mismatch import PlantMismatch  # noqa: E402

from app.control.firmware import FlightController  # noqa: E402
from app.control.params import default_gains, study_gains  # noqa: E402
from app.headless.fly import FlyConfig, fly_hover  # noqa: E402
from app.control.margins_report import margins_report, sim_plant_view  # noqa: E402

LAGS_MS = (15.0, 22.0, 35.0, 50.0)
SWEEP = (  # name, observer, compensation, gain changes
    ("PID rate_ki 30 (default)", "dhgo", False, {}),
    ("PID rate_ki 300", "dhgo", False, {"rate_ki": 300.0}),
    ("DHGO h 30 (paper)", "dhgo", True, {}),
    ("ESO h 30", "eso", True, {}),
    ("DHGO-lag h 30 (learns the lag)", "dhgo-lag", True, {}),
)
PID_GRID = [{"rate_ki": ki, "rate_kd": kd} for ki in (30.0, 100.0, 200.0, 300.0, 400.0, 500.0)
            for kd in (16.0, 20.0, 25.0, 30.0)]
DHGO_GRID = [{"obs_h": h, "obs_c": c} for h in (8.0, 12.0, 16.0, 20.0, 30.0, 40.0) for c in (0.25, 0.5, 1.0)]
LAG_GRID = [{"obs_h": h, "obs_c": c} for h in (12.0, 20.0, 30.0) for c in (0.25, 0.5, 1.0)]
FLOORS_MS = (5.0, 10.0, 20.0, 30.0)


class StudyConfig(FlyConfig):
    """FlyConfig with any gain set, study ranges allowed (``fly`` only exposes h and c); bench_default_compensation
    uses it too."""

    def __init__(self, changes: dict, **kw) -> None:
        super().__init__(**kw)
        object.__setattr__(self, "_changes", changes)

    def flight_controller(self, compensation: bool) -> FlightController:
        gains = study_gains(default_gains(), {**self._changes, "comp_en": float(compensation)})
        return FlightController(gains=gains, observer=self.observer)


def _fly(job: tuple) -> dict:
    observer, compensation, changes, lag_ms, seed, duration_s = job
    plant = PlantMismatch(motor_tau_s=None if lag_ms is None else lag_ms / 1000.0)
    config = StudyConfig(changes, duration_s=duration_s, observer=observer, seed=seed, plant=plant,
                     compensation="on" if compensation else "off")
    r = fly_hover(config, compensation, with_margins=False)
    return {"attitude_rms_deg": r["attitude_rms_deg"], "position_rms_m": r["position_rms_m"],
            "alerts": r["alerts"], "wall_seconds": r["wall_seconds"]}


def _delay_margin_ms(observer: str, compensation: bool, changes: dict, lag_ms: float | None = None) -> float:
    gains = study_gains(default_gains(), changes)
    plant = PlantMismatch(motor_tau_s=None if lag_ms is None else lag_ms / 1000.0)
    w = margins_report(gains, observer, compensation, sim_plant_view(plant))["worst_roll_pitch"]
    return 1e3 * w["delay_margin_s"] if w["stable"] else 0.0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=5, help="held-out seed (README tables use 0-3)")
    ap.add_argument("--duration", type=float, default=30.0)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--json", type=Path, default=None, help="also write the results here")
    args = ap.parse_args()
    t0 = time.perf_counter()

    sweep_jobs = [(obs, comp, ch, lag, args.seed, args.duration) for _, obs, comp, ch in SWEEP for lag in LAGS_MS]
    grid = ([("PID", "dhgo", False, ch) for ch in PID_GRID] + [("DHGO", "dhgo", True, ch) for ch in DHGO_GRID]
            + [("DHGO-lag", "dhgo-lag", True, ch) for ch in LAG_GRID])
    grid_jobs = [(obs, comp, ch, None, args.seed, args.duration) for _, obs, comp, ch in grid]
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        sweep_runs = list(pool.map(_fly, sweep_jobs))
        grid_runs = list(pool.map(_fly, grid_jobs))

    print(f"1. plant motor lag sweep (controller assumes 20 ms), seed {args.seed}, seed's wind, "
          f"{args.duration:g} s hovers: attitude RMS / nav-position RMS [airframe delay margin]")
    print(f"{'controller':<32}" + "".join(f"{f'{lag:g} ms':>24}" for lag in LAGS_MS))
    sweep_out = []
    for i, (name, obs, comp, ch) in enumerate(SWEEP):
        cells = []
        for j, lag in enumerate(LAGS_MS):
            r = sweep_runs[i * len(LAGS_MS) + j]
            dm = _delay_margin_ms(obs, comp, ch, lag)
            cells.append(f"{r['attitude_rms_deg']:.2f}° / {r['position_rms_m']:.2f} m [{dm:.1f}]")
            sweep_out.append({"controller": name, "lag_ms": lag, "delay_margin_ms": dm, **r})
        print(f"{name:<32}" + "".join(f"{c:>24}" for c in cells))

    print(f"\n2. equal delay margin (nominal plant, 22 ms motors), seed {args.seed}: the best of each family "
          f"whose airframe delay margin is at least the floor")
    rows = []
    for (family, obs, comp, ch), r in zip(grid, grid_runs):
        rows.append({"family": family, "gains": ch, "delay_margin_ms": _delay_margin_ms(obs, comp, ch), **r})
    families = ("PID", "DHGO", "DHGO-lag")
    print(f"{'floor':>6}" + "".join(f"{f:>36}" for f in families))
    best_out = []
    for floor in FLOORS_MS:
        cells = []
        for f in families:
            ok = [r for r in rows if r["family"] == f and r["delay_margin_ms"] >= floor and not r["alerts"]]
            if not ok:
                cells.append("none keeps it")
                continue
            b = min(ok, key=lambda r: r["attitude_rms_deg"])
            best_out.append({"floor_ms": floor, **b})
            g = ", ".join(f"{k.split('_')[-1]} {v:g}" for k, v in b["gains"].items())
            cells.append(f"{b['attitude_rms_deg']:.2f}° ({g}; {b['delay_margin_ms']:.1f} ms)")
        print(f"{floor:>4g}ms" + "".join(f"{c:>36}" for c in cells))
    print(f"\n{len(sweep_jobs) + len(grid_jobs)} flights in {time.perf_counter() - t0:.0f} s wall")
    if args.json:
        args.json.write_text(json.dumps({"seed": args.seed, "duration_s": args.duration, "sweep": sweep_out,
                                         "grid": rows, "best": best_out}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
