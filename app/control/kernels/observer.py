"""One attitude/translational axis observer as numba kernels over ``OBS_N`` slots of an array.

The maths of ``app.control.observers`` (DHGO eq. 11, boundary-layer DHGO, bandwidth ESO) and
``app.control.lag_observer`` (the DHGO on an input through a learnt lag); those modules' classes
are thin Python handles on these kernels.
"""
from __future__ import annotations

import math

from sim.kernel import kernel
from sim.lanes import all_lanes, lane_count, select

from app.control.kernels.layout import (I_PRIMED, KIND_ESO, KIND_INDI, KIND_LAG, KIND_SAT, O_ANGLE, O_EST,
                                        O_HAS_PREV, O_PHI2, O_PHI_HP, O_RATE, O_RATE_LP, O_SINCE, O_TAU, O_U_HAT,
                                        O_U_LP, O_U_PREV, O_Y_HP)

TWO_PI = 2.0 * math.pi
# keep each Euler sub-step's h·dt small; the discrete loop goes unstable near h·dt ≈ 0.3
MAX_H_DT = 0.05
# the lag-learning DHGO (app/control/lag_observer.py explains them)
TAU_HAT_MIN_S, TAU_HAT_MAX_S = 0.005, 0.15
BAND_LOW_RAD_S = 10.0
BAND_HIGH_RAD_S = 80.0
AVERAGE_TAU_S = 1.0
ADAPT_TAU_S = 4.0
EXCITATION_FLOOR = 0.25


@kernel
def wrap_pi(angle):
    """angle in [−π, π). Inside that range already (nearly always), (angle + π) % 2π is angle + π itself
    (fmod is exact), so the library's fmod is called only for an angle outside it: the same bits, a
    third of a tick's fmod calls saved. (In lanes: only when a lane is outside.)"""
    shifted = angle + math.pi
    inside = (0.0 <= shifted) & (shifted < TWO_PI)
    if all_lanes(inside):
        return shifted - math.pi
    return select(inside, shifted, shifted % TWO_PI) - math.pi


@kernel
def axis_reset(o, b, kind, angle_rad, rate_rad_s, estimate):
    """State on (angle, rate), δ̂ = ``estimate``; the lag observer's filters restart (τ̂ kept)."""
    o[b + O_ANGLE] = angle_rad
    o[b + O_RATE] = rate_rad_s
    o[b + O_EST] = estimate
    if kind == KIND_INDI:  # its filters start again on its next input (kernels/indi.py)
        o[b + I_PRIMED] = 0.0
    if kind == KIND_LAG:
        o[b + O_HAS_PREV] = 0.0
        o[b + O_U_PREV] = 0.0
        o[b + O_U_HAT] = 0.0
        o[b + O_RATE_LP] = 0.0
        o[b + O_U_LP] = 0.0
        o[b + O_Y_HP] = 0.0
        o[b + O_PHI_HP] = 0.0
        o[b + O_PHI2] = 0.0
        o[b + O_SINCE] = 0.0


@kernel
def high_gain_update(o, b, kind, h, c, eps, wrap, angle_rad, rate_rad_s, u, dt_s):
    """Advance a DHGO / boundary-layer DHGO / ESO by dt_s (Euler sub-steps of h·dt ≤ MAX_H_DT); δ̂.
    ``kind`` is one for all lanes; h may differ by lane, and so the number of sub-steps: a lane
    done with its sub-steps keeps its state (``select``) while the others go on."""
    n = max(1.0, math.ceil(h * dt_s / MAX_H_DT))
    sub = dt_s / n
    for i in range(lane_count(n)):
        active = i < n
        angle, rate, d = o[b + O_ANGLE], o[b + O_RATE], o[b + O_EST]
        e1 = angle - angle_rad
        if wrap:
            e1 = wrap_pi(e1)
        e2 = rate - rate_rad_s
        if kind == KIND_ESO:  # gains (3h, 3h², h³); uses the angle only
            angle_new = angle + sub * (rate - 3.0 * h * e1)
            rate_new = rate + sub * (u + d - 3.0 * h * h * e1)
            d_new = d - sub * h * h * h * e1
        else:  # DHGO: δ̂̇ = −c·h²·‖e‖·sign(e₁) (or sat(e₁/ε))
            omega = c * h * h * math.sqrt(e1 * e1 + e2 * e2)
            angle_new = angle + sub * (rate - 2.0 * h * e1)
            rate_new = rate + sub * (u + d - h * h * e1)
            if kind == KIND_SAT:
                sw = max(-1.0, min(1.0, e1 / eps))
            else:
                sw = select(e1 > 0.0, 1.0, select(e1 < 0.0, -1.0, 0.0))
            d_new = d - sub * omega * sw
        o[b + O_ANGLE] = select(active, angle_new, angle)
        o[b + O_RATE] = select(active, rate_new, rate)
        o[b + O_EST] = select(active, d_new, d)
    if wrap:
        o[b + O_ANGLE] = wrap_pi(o[b + O_ANGLE])
    return o[b + O_EST]


@kernel
def lag_update(o, b, h, c, eps, wrap, model_tau_s, angle_rad, rate_rad_s, u_applied, dt_s):
    """The lag-learning DHGO (app/control/lag_observer.py): û through τ̂, the DHGO on û, τ̂ learnt."""
    # 1. the achieved command, then through the learnt lag (on the first tick: the command itself)
    a_model = 1.0 - math.exp(-dt_s / model_tau_s)
    first = o[b + O_HAS_PREV] == 0.0
    prev = o[b + O_U_PREV]
    u_raw = select(first, u_applied, prev + (u_applied - prev) / select(first, 1.0, a_model))
    o[b + O_U_HAT] = select(first, u_applied, o[b + O_U_HAT])
    o[b + O_RATE_LP] = select(first, rate_rad_s, o[b + O_RATE_LP])
    o[b + O_U_LP] = select(first, u_applied, o[b + O_U_LP])
    o[b + O_U_PREV] = u_applied
    o[b + O_HAS_PREV] = 1.0
    o[b + O_U_HAT] += (1.0 - math.exp(-dt_s / o[b + O_TAU])) * (u_raw - o[b + O_U_HAT])
    u_hat = o[b + O_U_HAT]
    # 2. the DHGO on û
    estimate = high_gain_update(o, b, 0, h, c, eps, wrap, angle_rad, rate_rad_s, u_hat, dt_s)
    # 3. learn the lag: y = BP[η̈ − û], φ = BP[dû/dt], lag error = −⟨yφ⟩/⟨φ²⟩
    a_lp = 1.0 - math.exp(-dt_s * BAND_HIGH_RAD_S)
    accel = BAND_HIGH_RAD_S * (rate_rad_s - o[b + O_RATE_LP])
    du = BAND_HIGH_RAD_S * (u_hat - o[b + O_U_LP])
    u_lp = o[b + O_U_LP]
    o[b + O_RATE_LP] += a_lp * (rate_rad_s - o[b + O_RATE_LP])
    o[b + O_U_LP] += a_lp * (u_hat - o[b + O_U_LP])
    a_hp = 1.0 - math.exp(-dt_s * BAND_LOW_RAD_S)
    y_raw = accel - u_lp
    o[b + O_Y_HP] += a_hp * (y_raw - o[b + O_Y_HP])
    y = y_raw - o[b + O_Y_HP]
    o[b + O_PHI_HP] += a_hp * (du - o[b + O_PHI_HP])
    phi = du - o[b + O_PHI_HP]
    a_avg = 1.0 - math.exp(-dt_s / AVERAGE_TAU_S)
    o[b + O_PHI2] += a_avg * (phi * phi - o[b + O_PHI2])
    o[b + O_SINCE] += dt_s
    learn = (o[b + O_SINCE] > AVERAGE_TAU_S) & (o[b + O_PHI2] > EXCITATION_FLOOR)
    tau = o[b + O_TAU] - dt_s / ADAPT_TAU_S * y * phi / select(learn, o[b + O_PHI2], 1.0)
    o[b + O_TAU] = select(learn, min(TAU_HAT_MAX_S, max(TAU_HAT_MIN_S, tau)), o[b + O_TAU])
    return estimate


@kernel
def axis_update(o, b, kind, h, c, eps, wrap, model_tau_s, angle_rad, rate_rad_s, u_applied, dt_s):
    """Advance one axis observer of any kind by dt_s; returns δ̂."""
    if kind == KIND_LAG:
        return lag_update(o, b, h, c, eps, wrap, model_tau_s, angle_rad, rate_rad_s, u_applied, dt_s)
    return high_gain_update(o, b, kind, h, c, eps, wrap, angle_rad, rate_rad_s, u_applied, dt_s)
