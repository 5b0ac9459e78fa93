"""Golden closed-loop trajectories of the flight controller (tests/data/golden_ticks.npz).

Run as a script with the code whose behaviour is the reference (it was first run on the per-tick Python
firmware, before the control maths moved into numba kernels); ``tests/control/test_compiled_tick.py``
flies the same scenarios with today's code and compares. Scenarios, for every observer kind:

- ``hover_off`` / ``hover_on`` / ``hover_on_pos``: hover in the seed's wind, compensation off,
  on, on with position compensation;
- ``turn``: a survey segment (app/survey/mission.py) with a 90° yaw change, compensation on;
- ``nan_sensor``: a NaN roll for 5 ticks at 1 s (fault fallback), then recovery;
- ``diverge``: the attitude observer's δ̂ forced to 10⁶ at 1 s, the translational one at 2 s;
- ``switch``: compensation and position compensation toggled mid-flight (bumpless hand-over);
- ``gains``: observer and controller gains changed mid-flight (re-initialisation, blend, slew);
- ``attitude``: attitude mode with a roll/pitch/yaw step, and ``raw`` the raw observer input.

Every RECORD_EVERY-th tick is kept: the true state, motor commands, δ̂, δ̂_p, the applied
estimate, the references and the wind estimate; plus the alert texts of each run.

    PYTHONPATH=. python tests/support/golden_ticks.py [--out tests/data/golden_ticks.npz]
"""
from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from app.control.firmware import FlightController, Setpoint
from app.control.params import updated_gains
from app.headless.fly import FlyConfig, build_vehicle
from app.survey.mission import _segment
from app.vehicles.sim_vehicle import SimVehicle

KINDS = ("dhgo", "dhgo-sat", "eso", "dhgo-lag")
SCENARIOS = ("hover_off", "hover_on", "hover_on_pos", "turn", "nan_sensor", "diverge", "switch", "gains",
             "attitude", "raw")
DURATION_S = 4.0
RATE_HZ = 1000.0
RECORD_EVERY = 10
COLUMNS = 13 + 4 + 3 + 3 + 3 + 3 + 3  # state, cmd, δ̂, δ̂_p, applied δ̂, η_ref, wind (n, e, valid)
DEFAULT_OUT = Path(__file__).resolve().parents[1] / "data" / "golden_ticks.npz"


def _vehicle(kind: str, scenario: str) -> SimVehicle:
    comp = scenario not in ("hover_off",)
    pos = scenario in ("hover_on_pos", "turn", "diverge", "switch", "gains")
    cfg = FlyConfig(duration_s=DURATION_S + 6.0, rate_hz=RATE_HZ, observer=kind)
    v = build_vehicle(cfg, comp, pos)
    if scenario == "raw":
        fc = FlightController(gains=v.fc.gains, observer=kind, observer_input="raw")
        fc.setpoint = v.fc.setpoint
        v = SimVehicle(cfg.sim_config(), fc)
    return v


def fly_scenario(kind: str, scenario: str) -> tuple[np.ndarray, list[str]]:
    """The recorded rows and the alerts of one scenario."""
    v = _vehicle(kind, scenario)
    fc, sim = v.fc, v.sim
    dt = v.dt_s
    n = int(round(DURATION_S * RATE_HZ))
    rows = np.empty((n // RECORD_EVERY, COLUMNS))
    seg = _segment("line", 0, 0.5, (0.0, 0.0, -10.0), (20.0, 10.0, -12.0), 5.0, 1.0, 0.0, math.pi / 2)
    if scenario == "attitude":
        fc.setpoint = Setpoint(mode="attitude", attitude_rad=(0.15, -0.1, 0.4), thrust_fraction=0.52)
    for k in range(n):
        t = k * dt
        if scenario == "turn":
            p, vel, yaw = seg.setpoint(t)
            fc.setpoint = Setpoint(position_ned_m=p, velocity_ned_m_s=vel, yaw_rad=yaw)
        elif scenario == "diverge" and k == 1000:
            fc.observers[0].estimate = 1e6
        elif scenario == "diverge" and k == 2000:
            fc.pos_observer.axes[1].estimate = 1e6
        elif scenario == "switch" and k in (1000, 1700, 2400, 3100):
            change = {1000: {"comp_en": 0.0}, 1700: {"comp_pos": 0.0}, 2400: {"comp_en": 1.0, "comp_pos": 1.0},
                      3100: {"comp_en": 0.0}}[k]
            fc.set_gains(updated_gains(fc.gains, change))
        elif scenario == "gains" and k in (1000, 1500, 2500):
            change = {1000: {"obs_h": 12.0, "att_kp": 9.0, "rate_ki": 80.0},
                      1500: {"obs_h": 45.0, "obs_c": 1.5, "obs_hp": 8.0, "pos_kp": 1.5},
                      2500: {"obs_eps": 0.01, "obs_cp": 0.5, "tilt_max": 20.0, "yaw_kp": 5.0}}[k]
            fc.set_gains(updated_gains(fc.gains, change))
        if scenario == "nan_sensor" and 1000 <= k < 1005:
            v.tick(override=lambda m: m._replace(roll_rad=math.nan))
        else:
            v.tick()
        if k % RECORD_EVERY == 0:
            w = fc.wind_estimate()
            rows[k // RECORD_EVERY] = (*sim.state, *fc.motor_cmd_n, *fc.estimate, *fc.pos_estimate,
                                       *fc.applied_estimate, *fc.eta_ref, w.north_m_s, w.east_m_s, float(w.valid))
    return rows, v.alert_texts()


def fly_all() -> dict[str, object]:
    out: dict[str, object] = {}
    for kind in KINDS:
        for scenario in SCENARIOS:
            rows, alerts = fly_scenario(kind, scenario)
            out[f"{kind}/{scenario}"] = rows
            out[f"{kind}/{scenario}/alerts"] = np.array(alerts, dtype=str)
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT)
    args = ap.parse_args()
    np.savez_compressed(args.out, **fly_all())
    print(f"wrote {args.out} ({args.out.stat().st_size / 1e6:.2f} MB)")


if __name__ == "__main__":
    main()
