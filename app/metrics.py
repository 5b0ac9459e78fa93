"""Flight metrics, as the project defines them (README "Metrics").

- attitude_rms_deg: RMS over time of the roll/pitch tracking error norm,
  sqrt(mean((φ_ref − φ)² + (θ_ref − θ)²)), true attitude against the controller's reference.
- position_rms_m / position_max_m: horizontal distance of the *navigation solution* from the
  hover point (what the autopilot logs and holds; the paper's Fig. 7–9 are GPS plots).
- true_position_rms_m / true_position_max_m: the same for the true position (includes the
  navigation error, which no controller can remove).
- tilt_rms_deg: RMS of the true roll/pitch about their run means (the wobble a camera feels; the
  steady lean into the wind is the same for every controller and left out).
- body_rate_rms_deg_s: RMS of the true body-rate norm |ω|.
- wind_estimate_error: the operator's wind estimate against the true wind at the vehicle, over
  the samples it flags valid (speed and bearing RMS, and the mean over the last 5 s).
- estimate_nrmse[axis]: RMS(δ̂ − δ_true) / std(δ_true): 0 is perfect, 1 is no better than
  a constant at the mean.
"""
from __future__ import annotations

import math

import numpy as np
from sim.kernel import compiled

AXES = ("roll", "pitch", "yaw")


def rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x)))) if len(x) else float("nan")


@compiled
def _mean_square_norm(a, b, a0, b0):
    """mean((a − a0)² + (b − b0)²), summed in four running totals (sample i into total i mod 4) added
    at the end: one pass over two columns of a record, without numpy's temporary arrays."""
    totals = np.zeros(4)
    n = a.shape[0]
    for i in range(n):
        da, db = a[i] - a0, b[i] - b0
        totals[i % 4] += da * da + db * db
    return ((totals[0] + totals[1]) + (totals[2] + totals[3])) / n


def attitude_rms_deg(err_roll_rad: np.ndarray, err_pitch_rad: np.ndarray) -> float:
    """√mean(Δφ² + Δθ²) in degrees (NaN for no samples)."""
    if not len(err_roll_rad):
        return float("nan")
    return math.degrees(math.sqrt(_mean_square_norm(np.asarray(err_roll_rad, dtype=np.float64),
                                                    np.asarray(err_pitch_rad, dtype=np.float64), 0.0, 0.0)))


def horizontal_error(n_m: np.ndarray, e_m: np.ndarray, sp_n: float, sp_e: float) -> np.ndarray:
    return np.hypot(n_m - sp_n, e_m - sp_e)


def horizontal_rms(n_m: np.ndarray, e_m: np.ndarray, sp_n: float, sp_e: float) -> float:
    """rms(horizontal_error(...)) without the per-sample hypot: √mean(Δn² + Δe²), m (equal to it
    within rounding; libm's hypot on every sample of a 30 s sweep flight cost ~40 % more than this)."""
    if not len(n_m):
        return float("nan")
    return math.sqrt(_mean_square_norm(np.asarray(n_m, dtype=np.float64), np.asarray(e_m, dtype=np.float64),
                                       float(sp_n), float(sp_e)))


def nrmse(estimate: np.ndarray, truth: np.ndarray) -> float:
    spread = float(np.std(truth))
    if spread == 0.0:
        return float("nan")
    return rms(estimate - truth) / spread
