"""Study: random walks of in-range gains on the closed loop (what tests/control/test_gain_safety.py
checks with a few examples, here with as many as you like, printed).

Each walk: random in-range start gains, 2 s to settle, then 3–5 steps of one to three random
in-range gains (range ends half of the time) at random moments 0–1 s apart, 1.5 s after the last;
demo wind (22 km/h, 20 km/h gusts) from a random bearing, random seed. Prints one line per walk
(worst tilt, |δ̂| and altitude error from the first step on, alerts) and the worst walk in full.

    python bench/study_gain_walk.py [--walks 20] [--observer dhgo|dhgo-sat|eso|all] [--seed 1]
"""
from __future__ import annotations

import argparse
import math
import random

from app.control.firmware import FlightController, Setpoint
from app.control.observer_registry import OBSERVERS
from app.control.params import PARAM_SPECS, default_gains, updated_gains
from app.headless.fly import FlyConfig
from app.vehicles.sim_vehicle import SimVehicle


def random_changes(rng: random.Random) -> dict[str, float]:
    out = {}
    for spec in rng.sample(PARAM_SPECS, rng.randint(1, 3)):
        if spec.integer or rng.random() < 0.5:
            out[spec.name] = float(rng.choice((spec.min, spec.max)))
        else:
            out[spec.name] = round(rng.uniform(spec.min, spec.max), 4)
    return out


def walk(rng: random.Random, observer: str) -> dict:
    start = random_changes(rng)
    steps = [(round(rng.uniform(0.0, 1.0), 3), random_changes(rng)) for _ in range(rng.randint(3, 5))]
    seed, wind_from_deg = rng.randint(0, 1000), round(rng.uniform(0, 360), 1)
    cfg = FlyConfig(seed=seed, wind_from_deg=wind_from_deg, observer=observer)
    fc = FlightController(gains=updated_gains(default_gains(), start), observer=observer)
    fc.setpoint = Setpoint(position_ned_m=(0.0, 0.0, -10.0))
    v = SimVehicle(cfg.sim_config(), fc)
    worst = {"tilt_deg": 0.0, "tilt_at_s": 0.0, "estimate_rad_s2": 0.0, "altitude_error_m": 0.0}

    def fly(seconds: float) -> None:
        for _ in range(int(round(seconds * 1000))):
            v.tick()
            r, p, _ = v.sim.truth.euler_rad
            tilt_deg = math.degrees(max(abs(r), abs(p)))
            if tilt_deg > worst["tilt_deg"]:
                worst["tilt_deg"], worst["tilt_at_s"] = tilt_deg, v.sim.t_s
            worst["estimate_rad_s2"] = max(worst["estimate_rad_s2"], max(abs(x) for x in fc.estimate))
            worst["altitude_error_m"] = max(worst["altitude_error_m"], abs(v.sim.state[2] + 10.0))

    fly(2.0)  # the start-up transient (a vehicle at rest meeting the wind) is not a gain change
    worst.update(tilt_deg=0.0, estimate_rad_s2=0.0, altitude_error_m=0.0)
    for wait_s, changes in steps:
        fly(wait_s)
        fc.set_gains(updated_gains(fc.gains, changes))
    fly(1.5)
    return {"observer": observer, "seed": seed, "wind_from_deg": wind_from_deg, "start": start, "steps": steps, "alerts": v.alert_texts(), **worst}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--walks", type=int, default=20)
    ap.add_argument("--observer", default="dhgo", choices=[*OBSERVERS, "all"])
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    rng = random.Random(args.seed)
    kinds = list(OBSERVERS) if args.observer == "all" else [args.observer]
    results = []
    print(f"{'#':>3} {'observer':<9}{'tilt °':>8}{'|δ̂| rad/s²':>12}{'alt err m':>10}  alerts")
    for i in range(args.walks):
        r = walk(rng, kinds[i % len(kinds)])
        results.append(r)
        print(f"{i:>3} {r['observer']:<9}{r['tilt_deg']:>8.1f}{r['estimate_rad_s2']:>12.1f}"
              f"{r['altitude_error_m']:>10.2f}  {r['alerts'] or '-'}", flush=True)
    w = max(results, key=lambda r: r["tilt_deg"])
    print(f"\nworst walk: tilt {w['tilt_deg']:.1f}° at t = {w['tilt_at_s']:.2f} s ({w['observer']}, seed {w['seed']}, "
          f"wind from {w['wind_from_deg']:g}°), start {w['start']}, 2 s, then")
    t = 2.0
    for wait_s, changes in w["steps"]:
        t += wait_s
        print(f"  at t = {t:.3f} s: {changes}")


if __name__ == "__main__":
    main()
