"""Incremental nonlinear dynamic inversion (INDI) of one attitude axis, as numba kernels over the
observer slots of kernels/layout.py (I_* names; app/control/indi.py explains the law).

Per axis, with the measured Euler rate η̇ and the applied input u (the command through the nominal
motor lag, in Euler-angle space, as the observers get it), two identical 2nd-order low-pass filters
H(s) = ω²/(s² + 2ζωs + ω²):

    η̈_f = d/dt H[η̇]      (the filter's rate state: the filtered derivative of the gyro)
    u_f  = H[S u]          (the filtered actuator estimate, the same filter: synchronised)
    δ̂   = η̈_f − u_f

S(s) = 1/(τ_s s + 1) is the synchronisation lag: the measured rate reaches the controller later than
the torque estimate by whatever the airframe adds (gyro filters, sampling, ESC latency), and INDI's
increment is only right when both are of one instant (Smeur et al. match the actuator path to the
measurement path); a first-order lag of τ_s stands in for that delay (τ_s = 0: none).

and the attitude loop's compensated law u = ν − δ̂ is INDI's u = u_f + (ν − η̈_f).

Each filter takes one trapezoidal (Tustin) step a tick with its input held over the tick: stable for
any ω·dt, within ~(ω·dt)²/12 of the exact zero-order-hold filter (0.3 % at 30 Hz and 1 kHz), and the
same operations in every lane whatever its ω.
"""
from __future__ import annotations

import math

from sim.kernel import kernel
from sim.lanes import select

from app.control.kernels.layout import I_ACCEL_F, I_PRIMED, I_U_F, I_U_F_RATE, I_U_SYNC, O_ANGLE, O_EST, O_RATE

DAMPING = math.sqrt(0.5)  # Butterworth: the cutoff is the −3 dB frequency


@kernel
def _filter_step(o, i_y, i_v, x, half_h, w2, k, d, inv_det):
    """One trapezoidal (Tustin) step of ÿ = ω²(x − y) − kẏ over h = 2·half_h, x held, for the state
    (y, ẏ) in o[i_y], o[i_v]: (I − hA/2)·z₁ = (I + hA/2)·z₀ + hB·x, solved in closed form."""
    y0, v0 = o[i_y], o[i_v]
    r0 = y0 + half_h * v0
    r1 = v0 + half_h * (w2 * (2.0 * x - y0) - k * v0)
    o[i_y] = (d * r0 + half_h * r1) * inv_det
    o[i_v] = (r1 - half_h * w2 * r0) * inv_det


@kernel
def sync_alpha(sync_tau_s, dt_s):
    """How far the synchronisation lag moves in a tick: 1 − exp(−dt/τ_s), 1 for τ_s = 0."""
    lagged = sync_tau_s > 0.0
    return select(lagged, 1.0 - math.exp(-dt_s / select(lagged, sync_tau_s, 1.0)), 1.0)


@kernel
def indi_update(o, b, w_rad_s, alpha_sync, angle_rad, rate_rad_s, u_applied, dt_s):
    """Advance one axis's synchronisation lag (``alpha_sync`` = sync_alpha) and two filters by dt_s on
    the measured rate and the applied input; δ̂. The first tick after a reset starts the lag and both
    filters at rest on their inputs with δ̂ kept."""
    first = o[b + I_PRIMED] == 0.0
    o[b + I_U_SYNC] = select(first, u_applied, o[b + I_U_SYNC])
    o[b + I_U_SYNC] += alpha_sync * (u_applied - o[b + I_U_SYNC])
    u_applied = o[b + I_U_SYNC]
    o[b + O_RATE] = select(first, rate_rad_s, o[b + O_RATE])
    o[b + I_ACCEL_F] = select(first, u_applied + o[b + O_EST], o[b + I_ACCEL_F])
    o[b + I_U_F] = select(first, u_applied, o[b + I_U_F])
    o[b + I_U_F_RATE] = select(first, 0.0, o[b + I_U_F_RATE])
    o[b + I_PRIMED] = 1.0
    half_h = 0.5 * dt_s
    w2 = w_rad_s * w_rad_s
    k = 2.0 * DAMPING * w_rad_s
    d = 1.0 + half_h * k
    inv_det = 1.0 / (d + half_h * half_h * w2)
    _filter_step(o, b + O_RATE, b + I_ACCEL_F, rate_rad_s, half_h, w2, k, d, inv_det)
    _filter_step(o, b + I_U_F, b + I_U_F_RATE, u_applied, half_h, w2, k, d, inv_det)
    o[b + O_ANGLE] = angle_rad
    estimate = o[b + I_ACCEL_F] - o[b + I_U_F]
    o[b + O_EST] = estimate
    return estimate
