"""A sustained attitude oscillation, made an operator's alert.

A loop near its delay margin does not diverge at once: it rings, then oscillates with a growing or
steady amplitude at its crossover. The monitor keeps the mean square of the roll and pitch tracking
errors about their own running mean over ``HIGH_PASS_S`` (a steady error, or a soft loop's slow wander
with the gusts, is no oscillation: a delay-fragile loop oscillates near its crossover, 20–40 rad/s),
through a first-order average of ``WINDOW_S``, and raises one alert per episode when its root
passes ``ALERT_RMS_DEG`` (several times an ordinary flight's 0.5–3°), once ``WINDOW_S`` of errors has
been seen; it re-arms when the average falls below half of that.

``OscillationMonitor`` runs tick by tick (the firmware's ``FlightController.update`` reports the
onset as its ``Fault.OSCILLATION`` flag, so the dashboard and ``gustguard vehicle`` see it like any
fault); ``oscillation_alerts`` runs the same average over a recorded flight (``gustguard fly``'s
compiled loop) with the same numbers.
"""
from __future__ import annotations

import math

import numpy as np

WINDOW_S = 2.0
HIGH_PASS_S = 0.15  # the errors' running mean: a high-pass at ~7 rad/s
ALERT_RMS_DEG = 10.0
OSCILLATION = "sustained attitude oscillation"


def alert_text(rms_deg: float, t_s: float | None = None) -> str:
    at = "" if t_s is None else f" at t={t_s:.1f} s"
    return (f"{OSCILLATION}: roll/pitch error RMS {rms_deg:.1f}° over the last {WINDOW_S:g} s{at} "
            f"(alert above {ALERT_RMS_DEG:g}°) — the loop is near or past its delay margin")


class OscillationMonitor:
    """The tick-by-tick monitor (see the module docstring)."""

    def __init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        self.mean_rad = [0.0, 0.0]  # the roll and pitch errors' running means
        self.mean_square_rad2 = 0.0
        self.seen_s = 0.0
        self.active = False

    @property
    def rms_deg(self) -> float:
        return math.degrees(math.sqrt(self.mean_square_rad2))

    def update(self, roll_error_rad: float, pitch_error_rad: float, dt_s: float) -> bool:
        """Feed one tick's errors; True on the tick an episode begins (``rms_deg`` then its RMS)."""
        if not (math.isfinite(roll_error_rad) and math.isfinite(pitch_error_rad)):
            return False  # a bad measurement is the sensor fault's alert, not an oscillation
        a = 1.0 - math.exp(-dt_s / WINDOW_S)
        b = 1.0 - math.exp(-dt_s / HIGH_PASS_S)
        mean = self.mean_rad
        if self.seen_s == 0.0:  # the means start on the first errors
            mean[0], mean[1] = roll_error_rad, pitch_error_rad
        mean[0] += b * (roll_error_rad - mean[0])
        mean[1] += b * (pitch_error_rad - mean[1])
        dr, dp = roll_error_rad - mean[0], pitch_error_rad - mean[1]
        self.mean_square_rad2 += a * (dr * dr + dp * dp - self.mean_square_rad2)
        self.seen_s += dt_s
        limit2 = math.radians(ALERT_RMS_DEG) ** 2
        if self.active:
            self.active = self.mean_square_rad2 > 0.25 * limit2
            return False
        if self.seen_s >= WINDOW_S and self.mean_square_rad2 > limit2:
            self.active = True
            return True
        return False


def _running_average(x: np.ndarray, a: float, y0: float = 0.0, block: int = 1024) -> np.ndarray:
    """y_k = (1 − a)·y_(k−1) + a·x_k from y_(−1) = y0, in closed form over blocks (no per-sample loop)."""
    d = 1.0 - a
    out = np.empty_like(x)
    powers = d ** np.arange(block + 1)
    inverse = d ** -np.arange(block)  # d^-1023 = e^(1023·a): a few thousand at 1 kHz, far from overflow
    y = y0
    for start in range(0, len(x), block):
        blk = x[start:start + block]
        m = len(blk)
        out[start:start + m] = powers[1:m + 1] * y + a * powers[:m] * np.cumsum(blk * inverse[:m])
        y = out[start + m - 1]
    return out


def oscillation_alerts(roll_error_rad: np.ndarray, pitch_error_rad: np.ndarray, dt_s: float,
                       t0_s: float = 0.0) -> list[str]:
    """The alerts ``OscillationMonitor`` raises over a recorded series (one sample per tick from
    t0_s), each stamped with the simulated time its episode began."""
    roll, pitch = np.asarray(roll_error_rad, dtype=float), np.asarray(pitch_error_rad, dtype=float)
    ok = np.isfinite(roll) & np.isfinite(pitch)
    roll, pitch = np.where(ok, roll, 0.0), np.where(ok, pitch, 0.0)
    if len(roll) == 0:
        return []
    a, b = 1.0 - math.exp(-dt_s / WINDOW_S), 1.0 - math.exp(-dt_s / HIGH_PASS_S)
    # the means start on the first errors (as the tick monitor's do)
    dr, dp = roll - _running_average(roll, b, roll[0]), pitch - _running_average(pitch, b, pitch[0])
    ms = _running_average(dr * dr + dp * dp, a)
    limit2 = math.radians(ALERT_RMS_DEG) ** 2
    warm = int(math.ceil(WINDOW_S / dt_s)) - 1
    above, below = ms > limit2, ms <= 0.25 * limit2
    out, k, n = [], warm, len(ms)
    while k < n:
        hits = np.flatnonzero(above[k:])
        if len(hits) == 0:
            break
        k += int(hits[0])
        out.append(alert_text(math.degrees(math.sqrt(ms[k])), t0_s + (k + 1) * dt_s))
        ends = np.flatnonzero(below[k:])
        if len(ends) == 0:
            break
        k += int(ends[0]) + 1
    return out
