"""Wind estimate error, on board (the firmware's, from δ̂_p) and ground-side (the server's, from a stock
vehicle's telemetry: ``app/vehicles/mavlink_link/ground_wind.py``), in the simulator.

Each case hovers at 10 m in process (1 kHz). The on-board reading is the gustguard firmware's with
attitude compensation on (serve's default); the ground-side one is fed what a stock vehicle streams —
the measured attitude and the navigation velocity at 30 Hz (LOCAL_POSITION_NED's rate) — from a flight
on the PID baseline (a stock autopilot's loop), the nominal motor map for the end-stop check.

    PYTHONPATH=. nice -n 10 python bench/bench_wind_estimate.py [--quick]

Constant wind: the error of the reading at 15 s after take-over (speed %, bearing °).
Gusty seed wind (22 km/h mean, 20 km/h gusts; sines and Dryden): RMS error against the instantaneous
true wind at the vehicle over the valid samples after 15 s.
"""
from __future__ import annotations

import argparse
import math
import sys

import numpy as np
from sim.simulator import SimConfig

from app.control.firmware import Setpoint
from app.control.params import updated_gains
from app.flight_options import FlightOptions
from app.vehicles.mavlink_link.ground_wind import GroundWindEstimator
from app.vehicles.sim_vehicle import SimVehicle

RATE_HZ = 1000.0
TELEMETRY_HZ = 30.0
READ_AT_S = 15.0


def _vehicle(speed, from_deg, model, seed, compensation):
    opts = FlightOptions(wind_speed_m_s=speed, gust_m_s=5.6 if model != "constant" else 0.0, wind_from_deg=from_deg,
                         turbulence=model, seed=seed, compensation="on" if compensation else "off")
    fc = opts.flight_controller(compensation)
    fc.set_gains(updated_gains(fc.gains, {"comp_pos": 0.0}))
    fc.setpoint = Setpoint(position_ned_m=(0.0, 0.0, -10.0))
    return SimVehicle(SimConfig(wind=opts.wind(), rate_hz=RATE_HZ, start_position_ned_m=(0.0, 0.0, -10.0),
                                seed=seed), fc)


def _errors(est, true):
    """(speed error m/s, bearing error °) of (n, e) against (n, e)."""
    ds = math.hypot(*est) - math.hypot(*true)
    db = math.degrees(math.atan2(est[1], est[0]) - math.atan2(true[1], true[0]))
    return ds, (db + 180.0) % 360.0 - 180.0


def fly(speed, from_deg, model="constant", seed=0, duration_s=READ_AT_S, onboard=True):
    """Samples (t, est n, e, valid, true n, e) at the telemetry rate."""
    veh = _vehicle(speed, from_deg, model, seed, compensation=onboard)
    ground = GroundWindEstimator()
    every = int(round(RATE_HZ / TELEMETRY_HZ))
    rows = []
    for k in range(int(round(duration_s * RATE_HZ))):
        m = veh.sim.measure()
        cmd = veh.fc.update(m, veh.dt_s)
        veh.sim.step(cmd)
        if k % every:
            continue
        tw = veh.sim.wind_ned_m_s
        if onboard:
            w = veh.fc.wind_estimate()
        else:
            w = ground.update(m.t_s, (m.roll_rad, m.pitch_rad, m.yaw_rad), (m.vel_n_m_s, m.vel_e_m_s, m.vel_d_m_s),
                              motor_thrust_n=tuple(cmd))
        if w is None:
            rows.append((m.t_s, 0.0, 0.0, 0.0, tw[0], tw[1]))
        else:
            rows.append((m.t_s, w.north_m_s, w.east_m_s, float(w.valid), tw[0], tw[1]))
    return np.array(rows)


def constant_table(speeds, bearings, duration_s=30.0):
    print(f"constant wind: the reading at 15 s, speed error % / bearing error °; then the RMS of both over "
          f"15-{duration_s:g} s")
    print("| wind m/s | from ° | on board at 15 s | on board RMS | ground-side at 15 s | ground-side RMS |")
    print("|---|---|---|---|---|---|")
    worst = {"onboard": [0.0, 0.0, 0.0, 0.0], "ground": [0.0, 0.0, 0.0, 0.0]}
    for speed in speeds:
        for b in bearings:
            cells = []
            for name, onboard in (("onboard", True), ("ground", False)):
                r = fly(speed, b, onboard=onboard, duration_s=duration_s)
                at = r[np.searchsorted(r[:, 0], READ_AT_S)]
                ds, db = _errors(at[1:3], at[4:6])
                after = r[r[:, 0] >= READ_AT_S]
                errs = np.array([_errors(x[1:3], x[4:6]) for x in after])
                rms_pct = 100.0 * math.sqrt(np.mean(errs[:, 0] ** 2)) / speed
                rms_deg = math.sqrt(np.mean(errs[:, 1] ** 2))
                pct = 100.0 * ds / speed
                w = worst[name]
                w[:] = [max(w[0], abs(pct)), max(w[1], abs(db)), max(w[2], rms_pct), max(w[3], rms_deg)]
                cells.append(f"{pct:+.1f} % / {db:+.1f}°{'' if at[3] > 0.5 else ' (not valid)'}")
                cells.append(f"{rms_pct:.1f} % / {rms_deg:.1f}°"
                             f"{'' if after[:, 3].all() else f' ({100 * after[:, 3].mean():.0f} % valid)'}")
            print(f"| {speed:g} | {b:g} | " + " | ".join(cells) + " |", flush=True)
    for name, (p, d, rp, rd) in worst.items():
        print(f"worst {name}: at 15 s {p:.1f} % speed, {d:.1f}° bearing; RMS {rp:.1f} %, {rd:.1f}°")


def gusty_table(seeds, duration_s):
    print(f"\ngusty seed wind (6.1 m/s, 5.6 m/s gusts), {duration_s:g} s, RMS error over valid samples after 15 s")
    print("| wind / seed | on board speed m/s / bearing ° | ground-side speed m/s / bearing ° |")
    print("|---|---|---|")
    for model in ("sines", "dryden"):
        for seed in seeds:
            cells = []
            for onboard in (True, False):
                r = fly(6.1, 0.0, model=model, seed=seed, duration_s=duration_s, onboard=onboard)
                after = r[r[:, 0] >= READ_AT_S]
                r = after[after[:, 3] > 0.5]
                if len(r) == 0:
                    cells.append("never valid")
                    continue
                errs = np.array([_errors(x[1:3], x[4:6]) for x in r])
                cells.append(f"{math.sqrt(np.mean(errs[:, 0] ** 2)):.2f} / {math.sqrt(np.mean(errs[:, 1] ** 2)):.1f}"
                             f" ({100.0 * len(r) / len(after):.0f} % valid)")
            print(f"| {model} {seed} | {cells[0]} | {cells[1]} |", flush=True)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="fewer cases")
    p.add_argument("--gusty-only", action="store_true", help="only the gusty seed wind")
    args = p.parse_args(argv)
    if args.gusty_only:
        gusty_table((0, 1), 35.0)
    elif args.quick:
        constant_table((8.0,), (45.0, 250.0))
        gusty_table((0,), 30.0)
    else:
        constant_table((4.0, 8.0, 12.0), (45.0, 135.0, 300.0), duration_s=20.0)
        gusty_table((0, 1), 35.0)
    return 0


if __name__ == "__main__":
    sys.exit(main())
