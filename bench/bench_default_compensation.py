"""How the default compensated configuration is chosen: every candidate's margins on the nominal
airframe, and its attitude RMS flown over several seeds in the seed's wind (sines and Dryden).

A candidate qualifies when its worst roll/pitch airframe delay margin is >= 25 ms, its motor-lag
limit is >= 100 ms and its phase margin >= 45° (DESIGN's field practice) (``app/control/margins.py``
on the simulator's airframe as flown, 22 ms motors);
among those the one with the lowest median attitude RMS is the default (``app/control/params.py``
obs_h/obs_c and DEFAULT_OBSERVER). References that do not qualify (the paper's
DHGO h 30, the PID) are flown beside them.

Usage: python bench/bench_default_compensation.py [--seeds 4] [--duration 20] [--json out.json]
"""
from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from app.control.margins_report import margins_report, sim_plant_view  # noqa: E402
from app.control.params import default_gains, study_gains  # noqa: E402
from app.headless.fly import fly_hover_batch  # noqa: E402
from bench.bench_robustness import StudyConfig  # noqa: E402
from sim.plant_mismatch import PlantMismatch  # noqa: E402

DELAY_FLOOR_MS, LAG_FLOOR_MS, PHASE_FLOOR_DEG = 25.0, 100.0, 45.0
# name, observer, compensation, gain changes
REFERENCES = [("PID kd 30 (default gains)", "dhgo", False, {}),
              ("PID kd 25", "dhgo", False, {"rate_kd": 25.0}),
              ("PID kd 20 (the earlier default)", "dhgo", False, {"rate_kd": 20.0}),
              ("DHGO h 30 c 1 kd 20 (paper; earlier default)", "dhgo", True,
               {"obs_h": 30.0, "obs_c": 1.0, "rate_kd": 20.0}),
              ("DHGO h 30 c 1 kd 30", "dhgo", True, {"obs_h": 30.0, "obs_c": 1.0}),
              ("DHGO h 10 c 1 kd 20", "dhgo", True, {"obs_h": 10.0, "obs_c": 1.0, "rate_kd": 20.0}),
              ("DHGO-lag h 30 c 1 kd 20", "dhgo-lag", True, {"obs_h": 30.0, "obs_c": 1.0, "rate_kd": 20.0})]
# the searched grid: the lag-learning DHGO and the ESO (the only families whose motor-lag limit can reach
# 100 ms: the plain DHGO's stays below 95 ms at every h, c here), at the angle/rate gains an operator may set
GRID = ([("dhgo-lag", {"obs_h": h, "obs_c": c, "att_kp": kp, "rate_kd": kd})
         for kp in (6.0, 8.0) for kd in (20.0, 25.0, 30.0, 35.0)
         for h in (12.0, 14.0, 16.0, 18.0, 20.0, 24.0, 30.0) for c in (0.25, 0.35, 0.5, 0.7, 1.0)]
        + [("eso", {"obs_h": h, "att_kp": kp, "rate_kd": kd})
           for kp in (6.0, 8.0) for kd in (20.0, 25.0, 30.0, 35.0) for h in (10.0, 12.0, 14.0, 16.0, 20.0)])


def _label(observer: str, ch: dict) -> str:
    name = {"dhgo-lag": "DHGO-lag", "eso": "ESO"}[observer]
    parts = [f"h {ch['obs_h']:g}"] + ([f"c {ch['obs_c']:g}"] if "obs_c" in ch else [])
    parts += [f"kp {ch['att_kp']:g}", f"kd {ch['rate_kd']:g}"]
    return f"{name} " + " ".join(parts)


WINDS = ("sines", "dryden")


def candidate_margins(observer: str, compensation: bool, changes: dict) -> dict:
    """Worst roll/pitch airframe delay margin and motor-lag limit (ms; None: beyond the scan)."""
    rep = margins_report(study_gains(default_gains(), changes), observer, compensation,
                         sim_plant_view(PlantMismatch()))
    rp = [rep["roll"], rep["pitch"]]
    lag = [m["motor_lag_limit_s"] for m in rp]
    return {"stable": all(m["stable"] for m in rp),
            "delay_margin_ms": 1e3 * min(m["delay_margin_s"] or 0.0 for m in rp),
            "motor_lag_limit_ms": None if all(v is None for v in lag) else 1e3 * min(v for v in lag if v is not None),
            "phase_margin_deg": min(m["phase_margin_deg"] or 0.0 for m in rp)}


def qualifies(m: dict) -> bool:
    lag = m["motor_lag_limit_ms"]
    return (m["stable"] and m["delay_margin_ms"] >= DELAY_FLOOR_MS and (lag is None or lag >= LAG_FLOOR_MS)
            and m["phase_margin_deg"] >= PHASE_FLOOR_DEG)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=4, help="seeds 0..N-1 per wind")
    ap.add_argument("--duration", type=float, default=20.0, help="s per hover (first 5 s are settling)")
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args()
    t0 = time.perf_counter()
    grid_margins = [(obs, ch, candidate_margins(obs, True, ch)) for obs, ch in GRID]
    qualified = [(_label(obs, ch), obs, True, ch) for obs, ch, m in grid_margins if qualifies(m)]
    print(f"{len(GRID)} compensated configurations searched, {len(qualified)} keep >= {DELAY_FLOOR_MS:g} ms "
          f"and >= {LAG_FLOOR_MS:g} ms and >= {PHASE_FLOOR_DEG:g}° ({time.perf_counter() - t0:.0f} s of margins)")
    candidates = REFERENCES + qualified
    runs, index = [], []
    for i, (_, obs, comp, ch) in enumerate(candidates):
        for wind in WINDS:
            for seed in range(args.seeds):
                runs.append((StudyConfig(ch, duration_s=args.duration, observer=obs, seed=seed, turbulence=wind,
                                     compensation="on" if comp else "off"), comp, False))
                index.append((i, wind))
    results = fly_hover_batch(runs, with_margins=False, summary_only=True)
    rows = []
    for i, (name, obs, comp, ch) in enumerate(candidates):
        per_wind = {w: [r["attitude_rms_deg"] for r, (j, ww) in zip(results, index) if j == i and ww == w]
                    for w in WINDS}
        alerts = sum(len(r["alerts"]) for r, (j, _) in zip(results, index) if j == i)
        m = candidate_margins(obs, comp, ch)
        rows.append({"name": name, "observer": obs, "compensation": comp, "changes": ch, **m,
                     "qualifies": qualifies(m), "alerts": alerts,
                     **{f"rms_{w}_median_deg": statistics.median(v) for w, v in per_wind.items()},
                     "rms_median_deg": statistics.median(per_wind["sines"] + per_wind["dryden"])})
    print(f"candidates on the nominal airframe; attitude RMS median over seeds 0..{args.seeds - 1}, "
          f"{args.duration:g} s hovers, seed's wind (6.1 m/s, 5.6 m/s gusts)")
    print(f"{'candidate':<44}{'DM ms':>7}{'lag lim ms':>11}{'PM °':>6}{'sines °':>9}{'Dryden °':>9}{'both °':>8}"
          f"{'alerts':>7}  qualifies")
    for r in sorted(rows, key=lambda r: (r["qualifies"] and r["compensation"], -r["rms_median_deg"])):
        lag = "—" if r["motor_lag_limit_ms"] is None else f"{r['motor_lag_limit_ms']:.1f}"
        print(f"{r['name']:<44}{r['delay_margin_ms']:7.1f}{lag:>11}{r['phase_margin_deg']:6.1f}"
              f"{r['rms_sines_median_deg']:9.2f}{r['rms_dryden_median_deg']:9.2f}{r['rms_median_deg']:8.2f}"
              f"{r['alerts']:7d}  {'yes' if r['qualifies'] else 'no'}")
    ok = [r for r in rows if r["qualifies"] and r["compensation"]]
    best = min(ok, key=lambda r: r["rms_median_deg"]) if ok else None
    if best:
        print(f"lowest RMS that keeps >= {DELAY_FLOOR_MS:g} ms, >= {LAG_FLOOR_MS:g} ms and >= {PHASE_FLOOR_DEG:g}°: "
              f"{best['name']} "
              f"({best['rms_median_deg']:.2f}°)")
    print(f"{len(runs)} flights in {time.perf_counter() - t0:.0f} s wall")
    if args.json:
        grid = [{"observer": o, "changes": ch, **m} for o, ch, m in grid_margins]
        args.json.write_text(json.dumps({"seeds": args.seeds, "duration_s": args.duration, "rows": rows,
                                         "grid": grid}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
