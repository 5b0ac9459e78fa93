"""Incremental nonlinear dynamic inversion (INDI) of the attitude loop, selected as observer ``indi``.

From Smeur, Chu and de Croon, "Adaptive incremental nonlinear dynamic inversion for attitude control
of micro air vehicles" (JGCD 39(3), 2016), and its cascaded version for gust rejection (Smeur, de
Croon and Chu, Control Engineering Practice 73, 2018). The attitude loop's outer PD asks for an
angular acceleration ν = K_d(K_p(η_ref − η) − η̇) (the project's gains); INDI does not model what
else accelerates the airframe, it measures it:

    τ = τ_f + J_nom·(ν − ω̇_f)

with ω̇_f the derivative of the gyro and τ_f the actuator-torque estimate (the command through the
nominal first-order motor model, as the observers get it), both passed through the same 2nd-order
low-pass filter H(s) = ω²/(s² + 2ζωs + ω²), ζ = 1/√2, ω = 2π·``indi_fc_hz`` (synchronised: whatever
H delays in ω̇_f it delays in τ_f by as much, so the increment is of one instant). The paper's other
synchronisation, of the measurement's own delay, is a first-order lag of ``indi_sync_ms`` on τ_f
before the filter: set to the delay the airframe adds to the gyro (its filters, sampling, ESC
latency), it keeps the increment of one instant there too and buys airframe delay margin
(``app.control.margins_indi``). In the project's
Euler-angle form (u = J_nom⁻¹W⁻¹τ, the observers' input space) that is u = ν − δ̂ with
δ̂ = η̈_f − u_f: the compensated attitude law (``app.control.attitude``) with δ̂ from the filters in
place of an observer's — so the switch, the bumpless hand-over, the fault fallbacks and the
margins (``app.control.margins_indi``) are the other kinds'. The position loop stays the project's.

Not done here: the paper's online adaptation of the control effectiveness (J_nom is fixed) and its
propeller-momentum term for yaw.

The maths is ``app.control.kernels.indi``; ``Indi`` is a Python handle on one axis, with the same
interface as the observers (``observers.AxisObserver``).
"""
from __future__ import annotations

import math

import numpy as np

from app.control.kernels import indi as KI
from app.control.kernels import layout as L
from app.control.kernels import observer as KO
from app.control.params import INDI_FC_MAX_HZ, INDI_FC_MIN_HZ, SPEC_BY_NAME

DAMPING = KI.DAMPING
DEFAULT_CUTOFF_HZ = SPEC_BY_NAME["indi_fc_hz"].default
DEFAULT_SYNC_MS = SPEC_BY_NAME["indi_sync_ms"].default


# the highest cutoff the filters take at all: half the default 1 kHz control rate (a study may look
# past the operator's range, ``params.study_gains``; the operator's is INDI_FC_MIN_HZ..INDI_FC_MAX_HZ)
CUTOFF_LIMIT_HZ = 500.0


def indi_omega_rad_s(cutoff_hz: float) -> float:
    """The filter's ω (rad/s) for a cutoff in Hz; ValueError naming ``indi_fc_hz`` for one that is
    not a number in (0, CUTOFF_LIMIT_HZ]."""
    if isinstance(cutoff_hz, bool) or not isinstance(cutoff_hz, (int, float)) or not math.isfinite(cutoff_hz):
        raise ValueError(f"indi_fc_hz must be a finite number of Hz, got {cutoff_hz!r}")
    if not 0.0 < cutoff_hz <= CUTOFF_LIMIT_HZ:
        raise ValueError(f"indi_fc_hz: {cutoff_hz:g} Hz is no cutoff of the INDI filter (it takes (0, "
                         f"{CUTOFF_LIMIT_HZ:g}] Hz; an operator may set {INDI_FC_MIN_HZ:g}..{INDI_FC_MAX_HZ:g} Hz)")
    return 2.0 * math.pi * float(cutoff_hz)


# the longest synchronisation lag the torque estimate takes at all (a study may look past the operator's range)
SYNC_LIMIT_MS = 200.0


def indi_sync_tau_s(sync_ms: float) -> float:
    """The synchronisation lag (s) for ``indi_sync_ms``; ValueError naming it for one that is not a
    number in [0, SYNC_LIMIT_MS]."""
    if isinstance(sync_ms, bool) or not isinstance(sync_ms, (int, float)) or not math.isfinite(sync_ms):
        raise ValueError(f"indi_sync_ms must be a finite number of ms, got {sync_ms!r}")
    if not 0.0 <= sync_ms <= SYNC_LIMIT_MS:
        raise ValueError(f"indi_sync_ms: {sync_ms:g} ms is no synchronisation lag (it takes 0..{SYNC_LIMIT_MS:g} ms)")
    return float(sync_ms) / 1000.0


class Indi:
    """One axis's INDI filters (kernels/layout.py I_* slots): ``estimate`` is δ̂ = η̈_f − u_f.
    ``h``, ``c``, ``eps`` (the observers' gains) do not act on it; ``cutoff_hz`` does."""

    KIND = L.KIND_INDI

    def __init__(self, h: float = 30.0, c: float = 1.0, eps: float = 0.002, wrap: bool = False,
                 cutoff_hz: float = DEFAULT_CUTOFF_HZ, sync_ms: float = DEFAULT_SYNC_MS) -> None:
        self.wrap = bool(wrap)
        self._o = np.zeros(L.OBS_N)
        self.set_gains(h, c, eps)
        self.set_cutoff(cutoff_hz)
        self.set_sync(sync_ms)
        self.reset(0.0, 0.0)

    def set_gains(self, h: float, c: float, eps: float) -> None:
        """Kept for the observers' interface (checked, not used)."""
        if not (h > 0 and c > 0 and eps > 0):
            raise ValueError(f"observer gains must be positive (h={h}, c={c}, eps={eps})")
        self.h, self.c, self.eps = float(h), float(c), float(eps)

    def set_cutoff(self, cutoff_hz: float) -> None:
        self.w_rad_s = indi_omega_rad_s(cutoff_hz)
        self.cutoff_hz = float(cutoff_hz)

    def set_sync(self, sync_ms: float) -> None:
        self.sync_tau_s = indi_sync_tau_s(sync_ms)
        self.sync_ms = float(sync_ms)

    estimate = property(lambda self: float(self._o[L.O_EST]),
                        lambda self, v: self._o.__setitem__(L.O_EST, v))
    angle_hat = property(lambda self: float(self._o[L.O_ANGLE]))
    rate_hat = property(lambda self: float(self._o[L.O_RATE]))  # the filtered rate
    accel_filtered = property(lambda self: float(self._o[L.I_ACCEL_F]))  # η̈_f
    input_filtered = property(lambda self: float(self._o[L.I_U_F]))  # u_f

    def reset(self, angle_rad: float, rate_rad_s: float, estimate: float = 0.0) -> None:
        KO.axis_reset(self._o, 0, self.KIND, angle_rad, rate_rad_s, estimate)

    def update(self, angle_rad: float, rate_rad_s: float, u_applied: float, dt_s: float) -> float:
        """Advance by dt_s with the measured angle/rate and the applied input; returns δ̂."""
        return KI.indi_update(self._o, 0, self.w_rad_s, KI.sync_alpha(self.sync_tau_s, dt_s), angle_rad, rate_rad_s,
                              u_applied, dt_s)
