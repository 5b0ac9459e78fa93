"""The attitude and position loops as numba kernels over the controller state ``x`` (layout.py).

Attitude (paper eq. 26–27, app/control/attitude.py), position (app/control/position.py), the
bumpless hand-over between compensation and the PID baseline (app/control/handover.py), and the
numbers a tick derives from dt, the motor lag and two gains, kept in x while they stay the same.
Those modules document the maths; this is its one copy. The rest of a tick's maths has a module
of its own: ``euler`` (the attitude's trigonometry), ``mixing`` (the mixer), ``fades`` (the
compensation blend and the gain slew), ``wind_force`` (the applied specific force and the wind
reading's drag inversion).
"""
from __future__ import annotations

import math

from sim import lane_math
from sim.kernel import kernel
from sim.lanes import select

from app.control.kernels.layout import (G_ATT_KP, G_POS_KD, G_POS_KI, G_POS_KP, G_RATE_KD, G_RATE_KI, G_TILT,
                                        G_YAW_KD, G_YAW_KI, G_YAW_KP, M_PN, M_VN, S_POS, S_VEL, S_YAW, X_ACC_CMD,
                                        X_ALPHA_DT, X_ALPHA_TAU, X_APPLIED, X_ATT_COMP, X_ATT_DECAY, X_ATT_ERR,
                                        X_ATT_INT, X_ATT_SAT, X_ATT_TRANSFER, X_ATT_U, X_COS_YAW_SP, X_DECAY_DT,
                                        X_GAINS, X_MOTOR_ALPHA, X_POS_COMP, X_POS_DECAY, X_POS_EST, X_POS_INT,
                                        X_POS_SAT, X_POS_TRANSFER, X_SIN_YAW_SP, X_TAN_TILT, X_TILT_KEY,
                                        X_YAW_SP_KEY, X_YAW_SP_OK)
from app.control.kernels.observer import wrap_pi
from app.control.kernels.wind_force import GRAVITY_M_S2

# attitude loop (app/control/attitude.py)
BUMPLESS_TAU_S = 0.3
RATE_LIMIT_ROLL_PITCH_RAD_S = math.radians(220.0)
RATE_LIMIT_YAW_RAD_S = math.radians(90.0)
INTEGRATOR_LIMIT_ROLL_PITCH_RAD_S2 = 150.0
INTEGRATOR_LIMIT_YAW_RAD_S2 = 10.0
# position loop (app/control/position.py)
POS_INTEGRATOR_LIMIT_M_S2 = 3.0
POS_BUMPLESS_TAU_S = 1.0
DEG_TO_RAD = math.pi / 180.0


# -- what a tick derives from dt, the motor lag and two gains (kept in x: the same numbers) --------
@kernel
def hand_over_decay(x, dt_s):
    """(attitude, position) hand-over decay over dt_s: exp(−dt/τ) of each transfer term."""
    if x[X_DECAY_DT] != dt_s:
        x[X_ATT_DECAY] = math.exp(-dt_s / BUMPLESS_TAU_S)
        x[X_POS_DECAY] = math.exp(-dt_s / POS_BUMPLESS_TAU_S)
        x[X_DECAY_DT] = dt_s
    return x[X_ATT_DECAY], x[X_POS_DECAY]


@kernel
def motor_alpha(x, motor_tau_s, dt_s):
    """1 − exp(−dt/τ): how far a first-order motor lag of τ moves in dt_s."""
    if x[X_ALPHA_DT] != dt_s or x[X_ALPHA_TAU] != motor_tau_s:
        x[X_MOTOR_ALPHA] = 1.0 - math.exp(-dt_s / motor_tau_s)
        x[X_ALPHA_DT], x[X_ALPHA_TAU] = dt_s, motor_tau_s
    return x[X_MOTOR_ALPHA]


@kernel
def tan_tilt(x, tilt_deg):
    """tan of the tilt limit (deg; a slewed gain)."""
    if x[X_TILT_KEY] != tilt_deg:
        x[X_TAN_TILT] = lane_math.tan(tilt_deg * DEG_TO_RAD)
        x[X_TILT_KEY] = tilt_deg
    return x[X_TAN_TILT]


@kernel
def yaw_setpoint_trig(x, yaw_sp):
    """(cos, sin) of the yaw setpoint (rad)."""
    if x[X_YAW_SP_OK] == 0.0 or x[X_YAW_SP_KEY] != yaw_sp:
        x[X_SIN_YAW_SP], x[X_COS_YAW_SP] = lane_math.sin_cos(yaw_sp)
        x[X_YAW_SP_KEY], x[X_YAW_SP_OK] = yaw_sp, 1.0
    return x[X_COS_YAW_SP], x[X_SIN_YAW_SP]


# -- the bumpless hand-over ---------------------------------------------------------------------
@kernel
def hand_over(x, i_int, i_transfer, estimate, limits, enabled):
    """Switch a loop's compensation: on, integrator + estimate become a decaying transfer term and
    the integrator empties; off, the integrator takes over −estimate + transfer (clamped)."""
    for i in range(3):
        if enabled:
            x[i_transfer + i] = x[i_int + i] + estimate[i]
            x[i_int + i] = 0.0
        else:
            lim = limits[i]
            x[i_int + i] = min(lim, max(-lim, -estimate[i] + x[i_transfer + i]))
            x[i_transfer + i] = 0.0


@kernel
def set_attitude_compensation(x, enabled):
    """Attitude loop: compensation (−δ̂) or the PID baseline, bumpless (from the applied δ̂)."""
    if (x[X_ATT_COMP] != 0.0) == enabled:
        return
    limits = (INTEGRATOR_LIMIT_ROLL_PITCH_RAD_S2, INTEGRATOR_LIMIT_ROLL_PITCH_RAD_S2, INTEGRATOR_LIMIT_YAW_RAD_S2)
    est = (x[X_APPLIED], x[X_APPLIED + 1], x[X_APPLIED + 2])
    hand_over(x, X_ATT_INT, X_ATT_TRANSFER, est, limits, enabled)
    x[X_ATT_COMP] = 1.0 if enabled else 0.0


@kernel
def set_position_compensation(x, enabled):
    """Position loop: −δ̂_p or the integrator, bumpless (from δ̂_p)."""
    if (x[X_POS_COMP] != 0.0) == enabled:
        return
    lim = POS_INTEGRATOR_LIMIT_M_S2
    est = (x[X_POS_EST], x[X_POS_EST + 1], x[X_POS_EST + 2])
    hand_over(x, X_POS_INT, X_POS_TRANSFER, est, (lim, lim, lim), enabled)
    x[X_POS_COMP] = 1.0 if enabled else 0.0


# -- attitude ---------------------------------------------------------------------------------
@kernel
def attitude_update(x, eta0, eta1, eta2, deta0, deta1, deta2, ref0, ref1, ref2, est0, est1, est2, dt_s):
    """The virtual input u = commanded η̈ (rad/s²), written to x[X_ATT_U:+3] and returned."""
    decay = hand_over_decay(x, dt_s)[0] if x[X_ATT_COMP] != 0.0 else 1.0
    return attitude_law(x, eta0, eta1, eta2, deta0, deta1, deta2, ref0, ref1, ref2, est0, est1, est2, dt_s, decay)


@kernel
def _integrate(x, i, ki, ec, lim, dt_s):
    """Integrator i after a tick of rate error ``ec`` (clamped to ±lim; anti-windup: no step further
    into a saturation the mixer reported)."""
    step = ki * ec * dt_s
    it = x[X_ATT_INT + i]
    step = select((x[X_ATT_SAT + i] != 0.0) & (step * it > 0.0), 0.0, step)
    return min(lim, max(-lim, it + step))


@kernel
def attitude_law(x, eta0, eta1, eta2, deta0, deta1, deta2, ref0, ref1, ref2, est0, est1, est2, dt_s, decay):
    """attitude_update with the hand-over term's decay this tick given (1 with compensation off):
    both laws are computed and the loop's own kept (``select``), so the kernel runs in lanes."""
    g = X_GAINS
    kp0, kp2 = x[g + G_ATT_KP], x[g + G_YAW_KP]
    kd0, kd2 = x[g + G_RATE_KD], x[g + G_YAW_KD]
    e0 = ref0 - eta0
    e1 = ref1 - eta1
    e2 = wrap_pi(ref2 - eta2)
    x[X_ATT_ERR], x[X_ATT_ERR + 1], x[X_ATT_ERR + 2] = e0, e1, e2
    lim0, lim2 = RATE_LIMIT_ROLL_PITCH_RAD_S, RATE_LIMIT_YAW_RAD_S
    r0 = min(lim0, max(-lim0, kp0 * e0))
    r1 = min(lim0, max(-lim0, kp0 * e1))
    r2 = min(lim2, max(-lim2, kp2 * e2))
    ec0, ec1, ec2 = r0 - deta0, r1 - deta1, r2 - deta2
    comp = x[X_ATT_COMP] != 0.0
    # compensation on: the hand-over term decays (× 1 when off: the same number)
    tr = X_ATT_TRANSFER
    x[tr] *= decay
    x[tr + 1] *= decay
    x[tr + 2] *= decay
    # off: the PID's integrators step
    ki0, ki2 = x[g + G_RATE_KI], x[g + G_YAW_KI]
    i0 = _integrate(x, 0, ki0, ec0, INTEGRATOR_LIMIT_ROLL_PITCH_RAD_S2, dt_s)
    i1 = _integrate(x, 1, ki0, ec1, INTEGRATOR_LIMIT_ROLL_PITCH_RAD_S2, dt_s)
    i2 = _integrate(x, 2, ki2, ec2, INTEGRATOR_LIMIT_YAW_RAD_S2, dt_s)
    ia = X_ATT_INT
    x[ia], x[ia + 1], x[ia + 2] = select(comp, x[ia], i0), select(comp, x[ia + 1], i1), select(comp, x[ia + 2], i2)
    u0 = select(comp, kd0 * ec0 - est0 + x[tr], kd0 * ec0 + x[ia])
    u1 = select(comp, kd0 * ec1 - est1 + x[tr + 1], kd0 * ec1 + x[ia + 1])
    u2 = select(comp, kd2 * ec2 - est2 + x[tr + 2], kd2 * ec2 + x[ia + 2])
    x[X_ATT_U], x[X_ATT_U + 1], x[X_ATT_U + 2] = u0, u1, u2
    return u0, u1, u2


# -- position ---------------------------------------------------------------------------------
@kernel
def position_update(x, mass_kg, m, s, trig, dt_s):
    """(thrust_n, roll_ref, pitch_ref, yaw_ref) from the measurement ``m``'s NED position/velocity,
    the setpoint ``s`` (position, velocity feed-forward, yaw), δ̂_p (x[X_POS_EST:+3]) and the
    attitude's ``trig`` (angle_trig)."""
    decay = hand_over_decay(x, dt_s)[1] if x[X_POS_COMP] != 0.0 else 1.0
    cy, sy = yaw_setpoint_trig(x, s[S_YAW])
    return position_law(x, mass_kg, m, s, trig, dt_s, decay, tan_tilt(x, x[X_GAINS + G_TILT]), cy, sy)


@kernel
def position_law(x, mass_kg, m, s, trig, dt_s, decay, tan_tilt_max, cos_yaw_sp, sin_yaw_sp):
    """position_update with what it derives given: the hand-over term's decay this tick (1 with
    compensation off), tan of the tilt limit, cos and sin of the yaw setpoint. Both laws are
    computed and the loop's own kept (``select``), so the kernel runs in lanes."""
    g = X_GAINS
    kp, kd, ki = x[g + G_POS_KP], x[g + G_POS_KD], x[g + G_POS_KI]
    comp = x[X_POS_COMP] != 0.0
    tr = X_POS_TRANSFER
    lim = POS_INTEGRATOR_LIMIT_M_S2
    for i in range(3):
        x[tr + i] *= decay
        e = s[S_POS + i] - m[M_PN + i]
        it = min(lim, max(-lim, x[X_POS_INT + i] + ki * e * dt_s))
        x[X_POS_INT + i] = select(comp, x[X_POS_INT + i], it)
        with_estimate = (kp * (s[S_POS + i] - m[M_PN + i]) + kd * (s[S_VEL + i] - m[M_VN + i])
                         - x[X_POS_EST + i] + x[tr + i])
        x[X_ACC_CMD + i] = select(comp, with_estimate, kp * e + kd * (s[S_VEL + i] - m[M_VN + i]) + it)
    acc0, acc1, acc2 = x[X_ACC_CMD], x[X_ACC_CMD + 1], x[X_ACC_CMD + 2]
    # vertical: never ask for less than 30 % of g upward specific force
    up = max(0.3 * GRAVITY_M_S2, GRAVITY_M_S2 - acc2)
    horiz = lane_math.hypot(acc0, acc1)
    horiz_max = up * tan_tilt_max
    sat = horiz > horiz_max
    x[X_POS_SAT] = select(sat, 1.0, 0.0)
    shrink = select(sat, horiz_max / select(sat, horiz, 1.0), 1.0)  # (horiz > 0 where it divides)
    acc0 *= shrink
    acc1 *= shrink
    # desired body z axis b3 ∝ (g e3 − a) = (−a_n, −a_e, up)
    zx, zy, zz = -acc0, -acc1, up
    norm = math.sqrt(zx * zx + zy * zy + zz * zz)
    zx, zy, zz = zx / norm, zy / norm, zz / norm
    cy, sy = cos_yaw_sp, sin_yaw_sp
    xr = cy * zx + sy * zy
    yr = -sy * zx + cy * zy
    roll_ref = lane_math.asin(max(-1.0, min(1.0, -yr)))
    pitch_ref = lane_math.atan2(xr, zz)
    # collective: the thrust whose projection on the current body axis gives the wanted force
    sr, cr, sp, cp, syaw, cyaw, _tp = trig
    b3x = cr * sp * cyaw + sr * syaw
    b3y = cr * sp * syaw - sr * cyaw
    b3z = cr * cp
    proj = b3x * zx + b3y * zy + b3z * zz
    thrust = mass_kg * norm * max(proj, 0.5)
    return thrust, roll_ref, pitch_ref, s[S_YAW]


