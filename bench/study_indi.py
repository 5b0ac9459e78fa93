"""INDI (observer ``indi``) against the default PID and the default compensation, paired over seeds.

For each wind model (sines, Dryden; the seed's 22 km/h mean, 20 km/h gusts) and each extra sensor
delay (0, +10, +20 ms: ``--plant-sensor-delay-ms``), every seed is flown once by each controller:

- ``indi``: INDI at the spec's defaults (indi_fc_hz, indi_sync_ms, and the attitude gains every
  controller shares); ``indi0``: the same without the synchronisation lag (indi_sync_ms 0);
- ``pid``: the default PID (compensation off, default gains);
- ``comp``: the default compensated configuration (params.DEFAULT_OBSERVER if the tree defines
  one, else the DHGO; the spec's default h and c).

It prints, per case, each controller's median attitude RMS (°), and INDI's paired improvement over
each baseline (``app.paired_stats``: median, bootstrap 95 % interval, wins/losses); then each
controller's roll margins on the simulator's airframe. ``--json FILE`` writes it all.

Usage: python bench/study_indi.py [--seeds 8] [--seed 100] [--duration 30] [--workers 2] [--json out.json]
(2 × 3 × 4 × seeds hover flights; a few minutes on two busy cores for 8 seeds.)
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from sim.plant_mismatch import PlantMismatch  # noqa: E402

from app import paired_stats  # noqa: E402
from app.control import params  # noqa: E402
from app.control.margins_indi import any_controller_margins  # noqa: E402
from app.control.margins_report import sim_plant_view  # noqa: E402
from app.control.nominal import NominalModel  # noqa: E402
from app.headless.fly import fly_hover_batch  # noqa: E402
from app.sweep.grid import StudyFlyConfig  # noqa: E402

WINDS = ("sines", "dryden")
DELAYS_MS = (0.0, 10.0, 20.0)


def default_compensated_observer() -> str:
    return getattr(params, "DEFAULT_OBSERVER", "dhgo")


def controllers() -> dict[str, tuple[str, bool, tuple]]:
    """name -> (observer, compensation, gain changes)."""
    return {"indi": ("indi", True, ()), "indi0": ("indi", True, (("indi_sync_ms", 0.0),)),
            "pid": ("dhgo", False, ()), "comp": (default_compensated_observer(), True, ())}


def run(seeds: int, first_seed: int, duration_s: float, workers: int) -> dict:
    g = params.default_gains()
    ctl = controllers()
    runs, keys = [], []
    for wind in WINDS:
        for delay_ms in DELAYS_MS:
            plant = PlantMismatch(sensor_delay_s=delay_ms / 1000.0)
            for seed in range(first_seed, first_seed + seeds):
                for name, (observer, comp, changes) in ctl.items():
                    runs.append((StudyFlyConfig(duration_s=duration_s, seed=seed, turbulence=wind, observer=observer,
                                                h=g["obs_h"], c=g["obs_c"], plant=plant, gain_changes=changes),
                                 comp, False))
                    keys.append((wind, delay_ms, name))
    t0 = time.perf_counter()
    out = fly_hover_batch(runs, workers=workers, with_margins=False, summary_only=True)
    wall_s = time.perf_counter() - t0
    rms: dict = {}
    for (wind, delay_ms, name), r in zip(keys, out):
        rms.setdefault((wind, delay_ms), {}).setdefault(name, []).append(r["attitude_rms_deg"])
    seeds_list = list(range(first_seed, first_seed + seeds))
    cases = []
    for (wind, delay_ms), by in rms.items():
        arr = {k: np.array(v) for k, v in by.items()}
        cases.append({"wind": wind, "sensor_delay_ms": delay_ms,
                      "median_attitude_rms_deg": {k: float(np.median(v)) for k, v in arr.items()},
                      "indi_vs_pid": paired_stats.paired_comparison(arr["pid"], arr["indi"], seeds_list),
                      "indi_vs_comp": paired_stats.paired_comparison(arr["comp"], arr["indi"], seeds_list),
                      "indi0_vs_pid": paired_stats.paired_comparison(arr["pid"], arr["indi0"], seeds_list),
                      "attitude_rms_deg": {k: v.tolist() for k, v in arr.items()}})
    m = NominalModel()
    view = sim_plant_view(PlantMismatch())
    margins = {}
    for name, (observer, comp, changes) in ctl.items():
        roll = any_controller_margins(params.updated_gains(g, dict(changes)), observer, comp, view, m.inertia_kg_m2,
                                      m.motor_tau_s)["roll"]
        margins[name] = {k: roll.as_dict()[k] for k in ("stable", "gain_margin_db", "phase_margin_deg",
                                                        "delay_margin_s", "motor_lag_limit_s", "disk_alpha",
                                                        "disk_phase_margin_deg")}
    return {"config": {"seeds": list(range(first_seed, first_seed + seeds)), "duration_s": duration_s,
                       "controllers": {k: {"observer": o, "compensation": c, "gain_changes": dict(ch)}
                                       for k, (o, c, ch) in ctl.items()},
                       "gains": dict(g)},
            "cases": cases, "roll_margins_sim_airframe": margins, "flights": len(runs), "wall_s": wall_s}


def print_report(r: dict) -> None:
    c = r["config"]["controllers"]
    print(f"{len(r['config']['seeds'])} paired seeds {r['config']['seeds'][0]}..{r['config']['seeds'][-1]}, "
          f"{r['config']['duration_s']:g} s; comp = {c['comp']['observer']} (h {r['config']['gains']['obs_h']:g}, "
          f"c {r['config']['gains']['obs_c']:g}); rate_kd {r['config']['gains']['rate_kd']:g}, "
          f"indi_fc_hz {r['config']['gains']['indi_fc_hz']:g}")
    print(f"{'wind':>7} {'+delay':>6} | {'INDI °':>7} {'INDI0 °':>7} {'PID °':>7} {'comp °':>7} | "
          f"{'INDI vs PID (CI95) w/l':>30} | {'INDI vs comp (CI95) w/l':>30}")
    for case in r["cases"]:
        med = case["median_attitude_rms_deg"]

        def imp(k):
            return f"{paired_stats.format_ci(case[k], '+.0f')} {case[k]['wins']}/{case[k]['losses']}"

        print(f"{case['wind']:>7} {case['sensor_delay_ms']:4.0f}ms | {med['indi']:7.2f} {med['indi0']:7.2f} "
              f"{med['pid']:7.2f} "
              f"{med['comp']:7.2f} | {imp('indi_vs_pid'):>30} | {imp('indi_vs_comp'):>30}")
    print("roll margins on the simulator's airframe:")
    for name, m in r["roll_margins_sim_airframe"].items():
        fmt = (lambda v, s=1.0: "—" if v is None else f"{v * s:.1f}")
        print(f"  {name:>5}: stable {m['stable']}, GM {fmt(m['gain_margin_db'])} dB, PM {fmt(m['phase_margin_deg'])}°,"
              f" airframe delay margin {fmt(m['delay_margin_s'], 1e3)} ms, motor-lag limit "
              f"{fmt(m['motor_lag_limit_s'], 1e3)} ms, disk α {m['disk_alpha']:.2f}")
    print(f"{r['flights']} flights in {r['wall_s']:.1f} s")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=8)
    ap.add_argument("--seed", type=int, default=100, help="first seed")
    ap.add_argument("--duration", type=float, default=30.0)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args()
    r = run(args.seeds, args.seed, args.duration, args.workers)
    print_report(r)
    if args.json:
        args.json.write_text(json.dumps(paired_stats.json_safe(r), indent=1))


if __name__ == "__main__":
    main()
