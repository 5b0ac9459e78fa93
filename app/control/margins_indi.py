"""Stability margins of the INDI attitude loop (``app.control.indi``), per axis, computed like the
observers' (``app.control.margins``: the same plant, break point, scans and margins).

Linearised around hover (W ≈ I), one axis, broken at the controller's output u (the commanded η̈):

    plant  η_meas = k·e^(−sT) / (s²(τ_p s + 1)) · u           (thrust gain · J_nom/J_true, plant motor lag
                                                                τ_p, airframe delay T)
    INDI   u = ν − δ̂,  ν = −K_d (s + K_p) η_meas,
           δ̂ = H(s)·s·(s η_meas) − H(s)·S(s)·e^(−sT₁)·u/(τ_n s + 1)

H(s) = ω²/(s² + 2ζωs + ω²) is the one filter of both paths (ζ = 1/√2, ω = 2π·indi_fc_hz); s·(s η_meas)
is the derivative of the measured rate; u/(τ_n s + 1) the command through the nominal motor model
τ_n, handed over a control period T₁ late (the firmware's previous-tick torque, as for the
observers), and S(s) = 1/(τ_s s + 1) the synchronisation lag (indi_sync_ms). So INDI is the
compensated loop of ``margins.AxisLoop`` with the observer's F(s) = H(s) and S on its input path:

    L(s) = K_d(s + K_p)P(s) + H(s)(s²P(s) − S(s)e^(−sT₁)/(τ_n s + 1))

With the nominal model exact (k = 1, τ_p = τ_n, T = T₁ = τ_s = 0) the filter drops out of L; the motor-lag
error and the airframe delay reach the loop through H(s), which is what the margins measure.
The filters' discretisation (a Tustin step a tick, within 0.3 % of the continuous filter at
30 Hz) is ignored. ``any_axis_loops`` and ``any_controller_margins`` take every kind of MARGIN_OBSERVERS
(the others are passed to ``margins``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping

import numpy as np

from app.control.indi import DAMPING, DEFAULT_CUTOFF_HZ, DEFAULT_SYNC_MS
from app.control.margins import (AXES, OBSERVER_MODELS, AxisLoop, Margins, PlantView, axis_loops, axis_margins,
                                 controller_margins)

INDI = "indi"
MARGIN_OBSERVERS = (*OBSERVER_MODELS, INDI)  # every kind whose margins can be computed


@dataclass(frozen=True)
class IndiAxisLoop(AxisLoop):
    """One attitude axis flown with INDI (``compensation``) or the PID (not): ``AxisLoop`` with the
    observer's filter replaced by INDI's H(s). ``h`` and ``c`` do not act on it."""

    observer: str = INDI
    cutoff_hz: float = DEFAULT_CUTOFF_HZ
    sync_s: float = DEFAULT_SYNC_MS / 1000.0  # the synchronisation lag on the torque estimate

    def __post_init__(self) -> None:
        if self.observer != INDI:
            raise ValueError(f"IndiAxisLoop is the {INDI!r} loop, got observer {self.observer!r}")
        for name in ("kp", "kd", "plant_gain", "plant_motor_tau_s", "model_motor_tau_s", "cutoff_hz"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a positive finite number, got {v!r}")
        for name in ("ki", "delay_s", "observer_input_delay_s", "sync_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {v!r}")

    def observer_filter(self, s: np.ndarray) -> np.ndarray:
        """H(s), INDI's filter: δ̂ per unit of apparent disturbance s²η − u_obs."""
        w = 2.0 * math.pi * self.cutoff_hz
        return w * w / (s * s + 2.0 * DAMPING * w * s + w * w)

    def pieces(self, w_rad_s: np.ndarray, plant_motor_tau_s: float | None = None,
               delay_s: float | None = None, observer_filter: np.ndarray | None = None):
        """``AxisLoop.pieces`` with the synchronisation lag on the torque estimate's path (B)."""
        a, b = super().pieces(w_rad_s, plant_motor_tau_s, delay_s, observer_filter)
        return a, b / (self.sync_s * 1j * np.asarray(w_rad_s, dtype=float) + 1.0)


def indi_axis_loops(gains: Mapping[str, float], compensation: bool, plant: PlantView,
                    model_inertia_kg_m2: tuple[float, float, float],
                    model_motor_tau_s: float) -> dict[str, IndiAxisLoop]:
    """The three axis loops of the flight controller with ``gains`` and INDI on ``plant``."""
    kp = (gains["att_kp"], gains["att_kp"], gains["yaw_kp"])
    kd = (gains["rate_kd"], gains["rate_kd"], gains["yaw_kd"])
    ki = (gains["rate_ki"], gains["rate_ki"], gains["yaw_ki"])
    cutoff = float(gains.get("indi_fc_hz", DEFAULT_CUTOFF_HZ))
    sync_s = float(gains.get("indi_sync_ms", DEFAULT_SYNC_MS)) / 1000.0
    return {axis: IndiAxisLoop(kp=kp[i], kd=kd[i], ki=ki[i], compensation=compensation, cutoff_hz=cutoff, sync_s=sync_s,
                               plant_gain=plant.thrust_gain * model_inertia_kg_m2[i] / plant.inertia_kg_m2[i],
                               plant_motor_tau_s=plant.motor_tau_s, model_motor_tau_s=model_motor_tau_s,
                               delay_s=plant.sensor_delay_s)
            for i, axis in enumerate(AXES)}


def any_axis_loops(gains: Mapping[str, float], observer: str, compensation: bool, plant: PlantView,
                   model_inertia_kg_m2: tuple[float, float, float], model_motor_tau_s: float,
                   linearisation: str = "describing-function") -> dict[str, AxisLoop]:
    """``margins.axis_loops`` for any of MARGIN_OBSERVERS (INDI's loops here)."""
    if observer != INDI:
        return axis_loops(gains, observer, compensation, plant, model_inertia_kg_m2, model_motor_tau_s,
                          linearisation)
    return indi_axis_loops(gains, compensation, plant, model_inertia_kg_m2, model_motor_tau_s)


def any_controller_margins(gains: Mapping[str, float], observer: str, compensation: bool, plant: PlantView,
                           model_inertia_kg_m2: tuple[float, float, float], model_motor_tau_s: float,
                           linearisation: str = "describing-function") -> dict[str, Margins]:
    """``margins.controller_margins`` for any of MARGIN_OBSERVERS (INDI's loops here; ``linearisation``
    concerns the DHGO's sign() only)."""
    if observer != INDI:
        return controller_margins(gains, observer, compensation, plant, model_inertia_kg_m2, model_motor_tau_s,
                                  linearisation)
    loops = indi_axis_loops(gains, compensation, plant, model_inertia_kg_m2, model_motor_tau_s)
    return {axis: axis_margins(loop) for axis, loop in loops.items()}
