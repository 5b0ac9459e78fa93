"""Each PID case's step overshoot and robustness margins (and each compensated case's margins), so
"the best PID at equal robustness" can be read off the sweep.

* **Margins**: ``app.control.margins`` via ``margins_report`` (the same numbers as
  ``gustguard margins`` and the fly table), for the case's gains on the simulator's airframe as
  flown; reported: the worst roll/pitch airframe delay margin (the extra sensor/ESC latency that
  destabilises the loop), the motor lag that does, and the disk margin α.
* **Step overshoot**: the firmware's own compiled attitude loop (``kernels.loops.attitude_update``:
  rate limit, integrator clamp, on a ``FlightController``'s state vector)
  closing the roll loop around the margins' linearised airframe (``AxisLoop``: η̈ = k·u through
  the plant's first-order motor lag, plus its sensor delay) for a 10° step; overshoot = the peak
  past the step, in % of the step. No wind, no mixer saturation: the loop's shape only. A gain
  set whose linearised loop is unstable usually shows a large but finite overshoot (the rate and
  integrator clamps bound the oscillation): read ``stable`` beside it. None: the step ran away.

Both depend only on the gains and the plant, not on the wind or the seed: computed once per
distinct gain set.
"""
from __future__ import annotations

import functools
import math
from collections import deque

from app.control.firmware import FlightController
from app.control.kernels.loops import attitude_update
from app.control.margins import axis_loops
from app.control.nominal import NominalModel
from app.control.params import default_gains, study_gains
from app.control.margins_report import margins_report, sim_plant_view
from app.sweep.grid import SweepOptions

STEP_RAD = math.radians(10.0)
STEP_S = 3.0


def step_overshoot_pct(gains, plant_view, rate_hz: float) -> float:
    """Roll step overshoot (%) of the PID baseline with ``gains`` on ``plant_view``."""
    m = NominalModel()
    loop = axis_loops(gains, "dhgo", False, plant_view, m.inertia_kg_m2, m.motor_tau_s)["roll"]
    x = FlightController(gains={**gains, "comp_en": 0.0}).x  # the PID baseline's state, gains loaded
    dt = 1.0 / rate_hz
    alpha = 1.0 - math.exp(-dt / loop.plant_motor_tau_s)
    delay = deque([(0.0, 0.0)] * int(round(loop.delay_s * rate_hz)))
    eta = eta_dot = applied = 0.0
    peak = 0.0
    for _ in range(int(round(STEP_S * rate_hz))):
        delay.append((eta, eta_dot))
        seen, seen_dot = delay.popleft()
        u = attitude_update(x, seen, 0.0, 0.0, seen_dot, 0.0, 0.0, STEP_RAD, 0.0, 0.0, 0.0, 0.0, 0.0, dt)[0]
        applied += alpha * (u - applied)
        eta_dot += loop.plant_gain * applied * dt
        eta += eta_dot * dt
        if not math.isfinite(eta) or abs(eta) > 100.0 * STEP_RAD:
            return math.inf
        peak = max(peak, eta)
    return 100.0 * max(0.0, peak - STEP_RAD) / STEP_RAD


@functools.lru_cache(maxsize=256)
def pid_robustness(gains: tuple[tuple[str, float], ...], plant, rate_hz: float) -> dict:
    """{"step_overshoot_pct", "delay_margin_ms", "motor_lag_limit_ms", "disk_alpha", "stable"}."""
    g = study_gains(default_gains(), dict(gains))
    view = sim_plant_view(plant, rate_hz=rate_hz)
    report = margins_report(g, "dhgo", False, view)
    worst = report["worst_roll_pitch"]
    lags = [report[a]["motor_lag_limit_s"] for a in ("roll", "pitch")]
    lag = None if any(x is None for x in lags) else 1e3 * min(lags)
    overshoot = step_overshoot_pct(g, view, rate_hz)
    return {"stable": worst["stable"], "delay_margin_ms": 1e3 * worst["delay_margin_s"],
            "motor_lag_limit_ms": lag, "disk_alpha": worst["disk_alpha"],
            "step_overshoot_pct": overshoot if math.isfinite(overshoot) else None}


@functools.lru_cache(maxsize=256)
def compensated_robustness(gains: tuple[tuple[str, float], ...], h: float, c: float, observer: str, plant,
                           rate_hz: float) -> dict:
    """The same margins for a compensated case (its observer, h and c in the loop); no step."""
    g = study_gains(default_gains(), {**dict(gains), "obs_h": h, "obs_c": c})
    report = margins_report(g, observer, True, sim_plant_view(plant, rate_hz=rate_hz))
    worst = report["worst_roll_pitch"]
    lags = [report[a]["motor_lag_limit_s"] for a in ("roll", "pitch")]
    return {"stable": worst["stable"], "delay_margin_ms": 1e3 * worst["delay_margin_s"],
            "motor_lag_limit_ms": None if any(x is None for x in lags) else 1e3 * min(lags),
            "disk_alpha": worst["disk_alpha"], "step_overshoot_pct": None}


def add_robustness(cases: list[dict], options: SweepOptions) -> None:
    """Put ``robustness`` on every case entry: the PID's with its step overshoot, the compensated
    cases' margins with their observer (step_overshoot_pct None), so both can be compared at equal
    delay margin."""
    for entry in cases:
        base = options.gains.for_run(entry["compensation"] == "on")  # --gains / --gain under the case's own
        gains = tuple(sorted({**base, **entry["gains"]}.items()))
        if entry["compensation"] == "off":
            entry["robustness"] = pid_robustness(gains, options.plant, options.rate_hz)
        else:
            entry["robustness"] = compensated_robustness(gains, entry["h"], entry["c"], options.observer,
                                                         options.plant, options.rate_hz)
