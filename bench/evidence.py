"""Every number of the README's result tables, regenerated: ``python -m bench.evidence``.

    python -m bench.evidence [--quick] [--only control,position,dem,speed] [--seeds N] [--dem-seeds N]
                             [--tune-budget-s S] [--workers N] [--render-only] [--check]

Sections (each written into ``bench/evidence.json`` under its name, with the command and the time it took):

* ``control`` — attitude RMS in the seed's wind (6.1 m/s, 5.6 m/s gusts, ``sines`` and ``dryden``, 30 s)
  over ``--seeds`` held-out seeds (100..; the tuning used 0..3): the compensated default (the flight
  options' observer, h and c), INDI and the PID tuned at equal margin (``app.tune``: the PID's attitude
  gains and INDI's parameters searched at an airframe delay margin >= the compensated default's own), and
  the PID at its default gains; the paired comparisons (median improvement, bootstrap 95 % CI, wins) of
  the default against the tuned PID and against INDI (``app.headless.seeds``).
* ``position`` — nav and true position RMS: the compensated default with position compensation against
  the PID tuned at equal margins (attitude and position loop: the position loop's margin >= the
  compensated default's with position compensation), same seeds and winds.
* ``dem`` — ``survey --seeds`` (``--dem-seeds``, default 12) with standard GNSS (σ 1 m) and RTK (σ 2 cm),
  each flight assessed with self-calibrated and fixed camera parameters: absolute and relative vertical
  RMSE, paired (``app.survey.seeds``).
* ``speed`` — ``gustguard sweep``'s default grid (2 seeds) on the local pool: vehicle-steps per second,
  with the machine's load average beside it.

``--only`` runs some sections and keeps the others from the file. Then the README's blocks between
``<!-- evidence:NAME -->`` and ``<!-- /evidence:NAME -->`` are rewritten from the file
(``bench.evidence_tables``); ``--render-only`` does only that, ``--check`` only compares (exit 1 if a
block differs). ``--quick``: 4 seeds, 3 survey seeds on standard GNSS only, a 60 s tune — a smoke run,
not evidence (the file records that it was quick).
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

from bench.evidence_tables import EVIDENCE_PATH, README_PATH, render_all, rewrite_readme

SECTIONS = ("control", "position", "dem", "speed")
WINDS = ("sines", "dryden")
EVAL_SEED0 = 100  # evaluation seeds start here: the tuning's seeds (0..) are not reused
DURATION_S = 30.0


def _log(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


def _tune(budget_s: float, workers: int | None) -> dict:
    """The PID and INDI tuned at the compensated default's margins (``gustguard tune``)."""
    from app.tune.cli import default_floors
    from app.tune.run import tune
    from app.tune.search import TuneOptions

    att, pos = default_floors()
    opts = TuneOptions(margin_floor_ms=att, position_margin_floor_ms=pos, winds=WINDS, seeds=4, duration_s=20.0,
                       budget_s=budget_s, tune=("pid", "compensated"), observers=("indi",), workers=workers)
    result = tune(opts, _log)
    result.pop("document", None)
    return result


def _configs(tuned: dict) -> dict:
    """label → (FlyConfig, compensation, position compensation, margins) of the control section."""
    from app.flight_options import FlightOptions
    from app.headless.fly import FlyConfig
    from app.tune.gains_file import GainSet
    from app.tune.run import default_candidate
    from app.tune.search import Candidate, candidate_margins

    d = FlightOptions()
    base = dict(duration_s=DURATION_S, compensation="both")
    pid = tuned["configs"]["pid"]
    indi = tuned["configs"].get("indi", {})
    indi_gains = indi.get("attitude_gains") if indi.get("feasible") else {}
    pid_gains = pid["attitude_gains"] if pid.get("feasible") else {}
    out = {
        "compensated default": (FlyConfig(**base), True, False, candidate_margins(default_candidate(d.observer))),
        "INDI": (FlyConfig(**base, gains=GainSet(every_run=tuple(sorted(indi_gains.items())), observer="indi")),
                 True, False, candidate_margins(Candidate("indi", tuple(sorted(indi_gains.items()))))),
        "PID tuned at equal margin": (FlyConfig(**base, gains=GainSet(every_run=tuple(sorted(pid_gains.items())))),
                                      False, False, candidate_margins(Candidate(None, tuple(sorted(pid_gains.items()))))),
        "PID default gains": (FlyConfig(**base), False, False, candidate_margins(Candidate(None, ()))),
    }
    return out


def _fly_compare(configs: dict, seeds: list[int], workers: int | None, comparisons: list[tuple[str, str]],
                 metrics) -> dict:
    import dataclasses

    from app.headless.seeds import compare, fly_over_seeds

    labels = list(configs)
    per_wind = {}
    for wind in WINDS:
        runs = [(dataclasses.replace(configs[k][0], turbulence=wind), configs[k][1], configs[k][2]) for k in labels]
        flown = dict(zip(labels, fly_over_seeds(runs, seeds, workers)))
        per_wind[wind] = {
            "per_seed": {k: {m: [r[m] for r in flown[k]] for m, _ in metrics} for k in labels},
            "comparisons": [{"treatment": t, "baseline": b, "metrics": compare(flown[b], flown[t], seeds, metrics)}
                            for t, b in comparisons]}
    return per_wind


def control_section(seeds: list[int], tuned: dict, workers: int | None) -> dict:
    from app.flight_options import FlightOptions
    from app.paired_stats import json_safe

    configs = _configs(tuned)
    metrics = (("attitude_rms_deg", "attitude RMS °"),)
    comps = [("compensated default", "PID tuned at equal margin"), ("compensated default", "INDI"),
             ("INDI", "PID tuned at equal margin")]
    d = FlightOptions()
    return json_safe({"seeds": seeds, "duration_s": DURATION_S, "winds": list(WINDS),
                      "default": {"observer": d.observer, "h": d.h, "c": d.c},
                      "configs": {k: {"compensation": v[1], "observer": v[0].observer_for(v[1]) if v[1] else None,
                                      "gains": dict(v[0].gains.every_run), "margins": v[3]} for k, v in configs.items()},
                      "tuned_for": tuned["tuned_for"],
                      "wind": _fly_compare(configs, seeds, workers, comps, metrics)})


def position_section(seeds: list[int], tuned: dict, workers: int | None) -> dict:
    from app.headless.fly import FlyConfig
    from app.paired_stats import json_safe
    from app.tune.gains_file import GainSet
    from app.tune.run import default_candidate
    from app.tune.search import Candidate, candidate_margins
    from app.flight_options import FlightOptions

    pid = tuned["configs"]["pid"]
    gains = tuple(sorted(pid["gains"].items())) if pid.get("feasible") else ()
    d = default_candidate(FlightOptions().observer)
    configs = {"PID tuned at equal margins": (FlyConfig(duration_s=DURATION_S, gains=GainSet(every_run=gains)),
                                               False, False, candidate_margins(Candidate(None, gains))),
               "compensated default + position compensation": (FlyConfig(duration_s=DURATION_S), True, True,
                                                               candidate_margins(Candidate(d.observer, d.changes, True)))}
    metrics = (("position_rms_m", "nav position RMS m"), ("true_position_rms_m", "true position RMS m"))
    comps = [("compensated default + position compensation", "PID tuned at equal margins")]
    return json_safe({"seeds": seeds, "duration_s": DURATION_S, "winds": list(WINDS),
                      "configs": {k: {"gains": dict(v[0].gains.every_run), "margins": v[3],
                                      "position_compensation": v[2]} for k, v in configs.items()},
                      "wind": _fly_compare(configs, seeds, workers, comps, metrics)})


def _dem_cache(path: Path) -> dict:
    """{(σ, observer, h, c, seed, compensation): per-variant results} of the flights already flown."""
    out = {}
    if path.exists():
        for line in path.read_text(encoding="utf-8").splitlines():
            try:
                row = json.loads(line)
                out[tuple(row["key"])] = row["result"]
            except (ValueError, KeyError, TypeError):
                continue  # a line cut by an interruption
    return out


def dem_section(n_seeds: int, workers: int | None, quick: bool, cache_path: Path, from_cache: bool,
                sigmas: tuple[float, ...] = (1.0, 0.02)) -> dict:
    """``survey --seeds`` for standard GNSS and RTK, every flight assessed with both camera models. Each
    flight's result is appended to ``cache_path`` as it finishes, and flights found there are not flown
    again; ``from_cache``: fly nothing, use the seeds whose two runs are both there."""
    from app.flight_options import FlightOptions
    from app.survey.config import SurveyConfig
    from app.survey.seeds import survey_seed_report

    d = FlightOptions()
    cache = _dem_cache(cache_path)
    cases, seeds_used = [], {}
    for sigma in ((1.0,) if quick else sigmas):
        prefix = (sigma, d.observer, d.h, d.c)
        done = {(k[4], k[5]): v for k, v in cache.items() if k[:4] == prefix}
        seeds = list(range(n_seeds))
        if from_cache:
            seeds = [s for s in seeds if (s, False) in done and (s, True) in done]
            if not seeds:
                continue

        def keep(key, result, prefix=prefix):
            with cache_path.open("a", encoding="utf-8") as f:
                f.write(json.dumps({"key": [*prefix, key[0], key[1]], "result": result}) + "\n")

        t0 = time.perf_counter()
        report = survey_seed_report(SurveyConfig(nav_sigma_m=sigma), seeds, (False, True), workers, done, keep)
        _log(f"dem: nav σ {sigma:g} m, {len(seeds)} seeds in {time.perf_counter() - t0:.0f} s")
        cases += report["cases"]
        seeds_used[str(sigma)] = seeds
    all_seeds = sorted({s for v in seeds_used.values() for s in v})
    # what the flights cost, whenever they were flown (a run from the cache takes seconds)
    # a run's wall_seconds is the whole run; cached runs without flight_wall_seconds timed the flight alone
    work = sum((r.get("wall_seconds") or 0.0) + (0.0 if "flight_wall_seconds" in r else (r.get("sfm_seconds") or 0.0))
               for c in cases for runs in c["runs"].values() for r in runs)
    return {"seeds": all_seeds, "seeds_by_nav_sigma_m": seeds_used, "work_seconds": work,
            "config": "the default survey (400 x 300 m at 80 m, sfm, 33 ms readout, fixed mount)",
            "compensation": {"observer": d.observer, "h": d.h, "c": d.c}, "cases": cases}


def speed_section(workers: int | None) -> dict:
    from app.sweep.cli import sweep_result
    from app.sweep.grid import SweepOptions
    from app.sweep.runner import default_workers

    w = workers or default_workers()
    sweep_result(SweepOptions(wind_speeds_m_s=(2.0,), turbulences=("sines",), seeds=1, hs=(30.0,), cs=(1.0,),
                              duration_s=5.5), workers=1, ray=None)  # numba's cache loaded before timing
    load = os.getloadavg()
    r = sweep_result(SweepOptions(seeds=2), workers=w, ray=None)
    return {"grid": "gustguard sweep's default grid, 2 seeds, 30 s", "workers": w, "runs": len(r["cases"]) * 2,
            "vehicle_steps": r["vehicle_steps"], "wall_seconds": r["wall_seconds"],
            "vehicle_steps_per_s": r["vehicle_steps"] / r["wall_seconds"],
            "load_average_1min_before": load[0], "load_average_1min_after": os.getloadavg()[0]}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m bench.evidence", description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="a smoke run: 4 seeds, 3 survey seeds (standard GNSS), 60 s tune")
    p.add_argument("--only", default=",".join(SECTIONS), help=f"sections to run, of {','.join(SECTIONS)}")
    p.add_argument("--seeds", type=int, default=None, help="control/position seeds (default 12; quick 4)")
    p.add_argument("--dem-seeds", type=int, default=None, help="survey seeds (default 12; quick 3)")
    p.add_argument("--tune-budget-s", type=float, default=None, help="tune's budget (default 420 s; quick 60)")
    p.add_argument("--workers", type=int, default=None, help="processes (default: the CPUs)")
    p.add_argument("--dem-cache", type=Path, default=Path("/tmp/gustguard-evidence-dem.jsonl"),
                   help="the survey flights' results, appended as each finishes and reused (default %(default)s)")
    p.add_argument("--dem-nav-sigmas", type=lambda t: tuple(float(x) for x in t.split(",")), default=(1.0, 0.02),
                   help="dem: the GNSS σ values, m (default 1,0.02: standard and RTK)")
    p.add_argument("--dem-from-cache", action="store_true",
                   help="dem: fly nothing, use the seeds whose two runs are in --dem-cache")
    p.add_argument("--render-only", action="store_true", help="rewrite the README blocks from the file, fly nothing")
    p.add_argument("--check", action="store_true", help="compare the README blocks with the file (exit 1 if not equal)")
    p.add_argument("--evidence", type=Path, default=EVIDENCE_PATH, help=argparse.SUPPRESS)
    p.add_argument("--readme", type=Path, default=README_PATH, help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    only = [s.strip() for s in args.only.split(",") if s.strip()]
    bad = [s for s in only if s not in SECTIONS]
    if bad:
        p.error(f"unknown section {bad[0]!r} (choose from {', '.join(SECTIONS)})")
    if args.check or args.render_only:
        evidence = json.loads(args.evidence.read_text(encoding="utf-8"))
        changed = rewrite_readme(args.readme, render_all(evidence), write=not args.check)
        if args.check:
            print("README blocks differ from the evidence: " + ", ".join(changed) if changed else "README blocks match")
            return 1 if changed else 0
        print(f"rewrote {', '.join(changed) or 'nothing (already equal)'} in {args.readme}")
        return 0
    t0 = time.perf_counter()
    evidence = json.loads(args.evidence.read_text(encoding="utf-8")) if args.evidence.exists() else {}
    seeds_n = args.seeds or (4 if args.quick else 12)
    seeds = list(range(EVAL_SEED0, EVAL_SEED0 + seeds_n))
    tuned = None
    if "control" in only or "position" in only:
        t = time.perf_counter()
        tuned = _tune(args.tune_budget_s or (60.0 if args.quick else 420.0), args.workers)
        _log(f"tune: {tuned['flights']} flights in {time.perf_counter() - t:.0f} s")
    for name in only:
        t = time.perf_counter()
        if name == "control":
            section = control_section(seeds, tuned, args.workers)
        elif name == "position":
            section = position_section(seeds, tuned, args.workers)
        elif name == "dem":
            section = dem_section(args.dem_seeds or (3 if args.quick else 12), args.workers, args.quick,
                                  args.dem_cache, args.dem_from_cache, args.dem_nav_sigmas)
        else:
            section = speed_section(args.workers)
        section["wall_seconds"] = time.perf_counter() - t
        section["quick"] = bool(args.quick)
        section["command"] = "python -m bench.evidence " + " ".join(argv if argv is not None else sys.argv[1:])
        section["finished_utc"] = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
        evidence[name] = section
        _log(f"{name}: {section['wall_seconds']:.0f} s")
    evidence["run"] = {"command": "python -m bench.evidence " + " ".join(argv if argv is not None else sys.argv[1:]),
                       "sections": only, "wall_seconds": time.perf_counter() - t0,
                       "finished_utc": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "cpus": os.cpu_count()}
    tmp = args.evidence.with_name(args.evidence.name + ".tmp")
    tmp.write_text(json.dumps(evidence, indent=1, sort_keys=True) + "\n", encoding="utf-8")
    tmp.replace(args.evidence)
    # rendered from the file as written (its key order), as the README test reads it
    changed = rewrite_readme(args.readme, render_all(json.loads(args.evidence.read_text(encoding="utf-8"))))
    print(f"evidence: {', '.join(only)} in {time.perf_counter() - t0:.0f} s "
          f"({(time.perf_counter() - t0) / 60:.1f} min); wrote {args.evidence}; README blocks rewritten: "
          f"{', '.join(changed) or 'none'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
