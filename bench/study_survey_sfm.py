"""Study: the DEM with and without compensation, both pipelines, fixed vs gimbal
mount, rolling-shutter readout 0 / 33 / 74 ms, in the seed's wind with standard GNSS.

Each (seed, compensation) is flown ONCE (the default survey, 189 photos) with the camera's
true motion recorded over 80 ms from every exposure; the variants are then assessed on the
same photos (the mount and the readout do not change the flight):

* direct: rays from the logged poses (``triangulate.dem_check``), as ``--pipeline direct``;
* sfm: tie points → COLMAP bundle adjustment with GPS priors → dense DEM, per mount and
  readout, focal + k1 self-calibrated (ODM's default); at 33 ms also with fixed camera
  parameters and with the translation-only rolling-shutter correction.

    python bench/study_survey_sfm.py --seed 0 --out /tmp/study_seed0.jsonl
    python bench/study_survey_sfm.py --seed 2 --area-north-m 200 --area-east-m 150 --out small.jsonl

One JSON line per variant (appended as it finishes).  ``--summary FILE...`` prints the tables.
``--area-north-m/--area-east-m`` fly a smaller block (200 x 150 m: 55 photos on 5 lines,
a 234 s flight instead of 787 s) so several seeds fit a short study on a loaded machine;
``--variants 0,1,3`` runs only those rows of ``VARIANTS``.  Each row records the machine's
load average (``os.getloadavg``) next to its wall time.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import replace

from app.survey.camera import Camera
from app.survey.mission import build_trajectory, fly_mission
from app.survey.pipeline import assess_sfm
from app.survey.config import SurveyConfig, survey_terrain
from app.survey.fly import build_vehicle, direct_relative_rmse
from app.survey.triangulate import check_points, dem_check

#: (mount, readout ms, fixed camera parameters, rs correction), in the order they are run
#: (most important first: a run cut short still has the default)
VARIANTS = [("fixed", 33.0, False, "none"), ("fixed", 33.0, True, "none"), ("gimbal", 33.0, False, "none"),
            ("fixed", 0.0, False, "none"), ("fixed", 74.0, False, "none"), ("gimbal", 33.0, True, "none"),
            ("gimbal", 0.0, False, "none"), ("gimbal", 74.0, False, "none"), ("fixed", 33.0, False, "translation"),
            ("fixed", 74.0, True, "none"), ("fixed", 0.0, True, "none")]


def base_config(seed: int, area_m: tuple[float, float] | None = None) -> SurveyConfig:
    """The study's survey: the default, or a smaller block (north x east metres)."""
    if area_m is None:
        return SurveyConfig(seed=seed, readout_ms=74.0)
    return SurveyConfig(seed=seed, readout_ms=74.0, area_north_m=area_m[0], area_east_m=area_m[1])


def fly(seed: int, comp: bool, cache: str | None = None, area_m: tuple[float, float] | None = None):
    """Fly the default survey once (camera motion recorded over 80 ms per exposure); the
    photos are pickled to ``cache`` so more variants can be assessed later without flying."""
    import os
    import pickle
    if cache and os.path.exists(cache):
        with open(cache, "rb") as f:
            return pickle.load(f)
    base = base_config(seed, area_m)
    plan = base.plan()
    mcfg = replace(base.mission(), motion_window_s=0.080)
    t0 = time.perf_counter()
    traj = build_trajectory(plan, mcfg)
    mission = fly_mission(plan, build_vehicle(base, comp, traj.start_ned), mcfg, traj)
    out = (mission.photos, time.perf_counter() - t0)
    if cache:
        with open(cache, "wb") as f:
            pickle.dump(out, f)
    return out


def run(seed: int, out: str, comps=(False, True), cache_dir: str | None = None,
        area_m: tuple[float, float] | None = None, variants: list[int] | None = None) -> None:
    import os
    base = base_config(seed, area_m)
    plan = base.plan()
    terrain = survey_terrain(base, plan)
    checks = check_points(terrain, plan.area, n=base.check_points, seed=seed)
    a = plan.area
    bounds = (a.north_min_m, a.north_max_m, a.east_min_m, a.east_max_m)
    for comp in comps:
        tag = "" if area_m is None else f"_{area_m[0]:g}x{area_m[1]:g}"
        cache = None if cache_dir is None else f"{cache_dir}/photos_seed{seed}{tag}_{'on' if comp else 'off'}.pkl"
        photos, fly_s = fly(seed, comp, cache, area_m)
        common = {"seed": seed, "compensation": comp, "photos": len(photos), "flight_wall_s": fly_s,
                  "area_m": [base.area_north_m, base.area_east_m]}
        for i, (mount, ro, fixed, rsc) in enumerate(VARIANTS):
            if variants is not None and i not in variants:
                continue
            cfg = replace(base, mount=mount, readout_ms=ro, fixed_camera_params=fixed, rs_correction=rsc)
            cam: Camera = cfg.camera()
            t1 = time.perf_counter()
            s = assess_sfm(photos, cam, terrain, bounds, checks, cfg.sfm_options())
            _write(out, {**common, "pipeline": "sfm", "mount": mount, "readout_ms": ro, "fixed_camera_params": fixed,
                         "rs_correction": rsc, "assess_wall_s": time.perf_counter() - t1,
                         "load_avg_1min": os.getloadavg()[0], **s.fields})
            if i == 0:
                for m in ("fixed", "gimbal"):
                    d = dem_check(photos, replace(plan.camera, mount=m), checks, seed=seed, noise=base.pixel_noise(),
                                  terrain=terrain)
                    _write(out, {**common, "pipeline": "direct", "mount": m, "readout_ms": None,
                                 "dem_vertical_rmse_m": d.vertical_rmse_m, "dem_horizontal_rmse_m": d.horizontal_rmse_m,
                                 "dem_vertical_bias_m": d.vertical_bias_m,
                                 "dem_relative_vertical_rmse_m": direct_relative_rmse(d, checks)})


def _write(path: str, row: dict) -> None:
    with open(path, "a") as f:
        f.write(json.dumps(row) + "\n")
    print(json.dumps({k: row.get(k) for k in ("seed", "compensation", "pipeline", "mount", "readout_ms",
                                               "fixed_camera_params", "rs_correction", "dem_vertical_rmse_m",
                                               "dem_relative_vertical_rmse_m", "focal_error_pct")}), flush=True)


def summary(paths: list[str]) -> None:
    rows = [json.loads(line) for p in paths for line in open(p) if line.strip()]
    key = lambda r: (r["pipeline"], r["mount"], r.get("readout_ms"), r.get("fixed_camera_params", False),
                     r.get("rs_correction", "none"), "x".join(f"{x:g}" for x in r.get("area_m", (400, 300))))
    groups: dict = {}
    for r in rows:
        groups.setdefault(key(r), {}).setdefault(r["seed"], {})[r["compensation"]] = r
    print("| block m | pipeline | mount | readout | camera | seed | vertical RMSE off → on | improvement "
          "| horizontal off → on | relative vertical off → on | focal error off / on | camera rate RMS off → on |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for k in sorted(groups, key=lambda k: (k[5], k[0] != "sfm", k[1], k[2] or 0, k[3], k[4])):
        for seed in sorted(groups[k]):
            g = groups[k][seed]
            if False not in g:
                continue
            off = g[False]
            on = g.get(True, {key: None for key in off})          # a row whose DHGO run did not finish: "—"
            imp = (100 * (off["dem_vertical_rmse_m"] - on["dem_vertical_rmse_m"]) / off["dem_vertical_rmse_m"]
                   if on["dem_vertical_rmse_m"] is not None else None)
            cam = "—" if k[0] == "direct" else ("fixed f,k1" if k[3] else "self-cal") + (" +RS-t" if k[4] != "none" else "")
            def pair(key, fmt, sep=" → ", unit=" m"):
                a, b = off.get(key), on.get(key)
                if a is None:
                    return "—"
                return f"{a:{fmt}}{sep}{'—' if b is None else format(b, fmt)}{unit}"
            rel = pair("dem_relative_vertical_rmse_m", ".3f")
            foc = pair("focal_error_pct", "+.2f", " / ", " %")
            rate = pair("camera_rate_rms_deg_s", ".2f", unit=" °/s")
            ro = "—" if k[2] is None else f"{k[2]:g} ms"
            hor = pair("dem_horizontal_rmse_m", ".3f")
            print(f"| {k[5]} | {k[0]} | {k[1]} | {ro} | {cam} | {seed} | {pair('dem_vertical_rmse_m', '.3f')} | "
                  f"{'—' if imp is None else format(imp, '+.1f') + ' %'} | {hor} | {rel} | {foc} | {rate} |")


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="study_survey_sfm.jsonl")
    ap.add_argument("--summary", nargs="+", metavar="FILE")
    ap.add_argument("--compensation", choices=("on", "off", "both"), default="both")
    ap.add_argument("--cache-dir", default=None, help="pickle the flown photos here (and reuse them)")
    ap.add_argument("--area-north-m", type=float, default=None, help="a smaller block: north side, m")
    ap.add_argument("--area-east-m", type=float, default=None, help="a smaller block: east side, m")
    ap.add_argument("--variants", default=None, help="comma-separated indices into VARIANTS (default: all)")
    args = ap.parse_args()
    if args.summary:
        summary(args.summary)
        sys.exit(0)
    comps = {"on": (True,), "off": (False,), "both": (False, True)}[args.compensation]
    if (args.area_north_m is None) != (args.area_east_m is None):
        ap.error("give both --area-north-m and --area-east-m, or neither")
    area = None if args.area_north_m is None else (args.area_north_m, args.area_east_m)
    try:
        variants = None if args.variants is None else [int(x) for x in args.variants.split(",")]
    except ValueError:
        ap.error(f"--variants: comma-separated integers 0..{len(VARIANTS) - 1}, got {args.variants!r}")
    if variants is not None and any(not 0 <= v < len(VARIANTS) for v in variants):
        ap.error(f"--variants: each within 0..{len(VARIANTS) - 1}")
    run(args.seed, args.out, comps, args.cache_dir, area, variants)
