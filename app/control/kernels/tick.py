"""One control tick of the firmware as a numba kernel (app/control/firmware.py is its Python owner).

``tick(x, p, s, m, dt_s, sensor_alert_repeat)`` advances the controller state ``x`` by one tick on
the measurement ``m`` with setpoint ``s`` and parameters ``p`` (layout.py), writes the motor
commands into x[X_CMD:+4] and returns the fault flags (F_*). ``sensor_alert_repeat``: the last
alert was already this sensor fault (the fallback is not repeated).

The common path, and what keeps the lanes equal to this tick
------------------------------------------------------------
Most ticks take one path through ``tick``: a plausible measurement, the observers running (not
fresh, no new gains), no gain slew, no compensation fade, position mode, and the numbers a tick
derives from dt, the motor lag, the tilt limit and the yaw setpoint already kept in x.
``tick_lanes.tick_lanes`` runs exactly that path for four vehicles at once, and each lane must be
its vehicle's ``tick`` to the bit. That holds while these rules do:

1. One copy of the maths. The common path is a chain of kernels (take_measurement,
   attitude_observers, translational_observers, accept_translational, position_law,
   attitude_law, apply_law) that tick_lanes calls too; a change of the control maths goes into
   one of them, never inline into ``tick``, or the lanes would not see it.
2. No branch on a value inside those kernels: ``select``, masks, ``min``/``max`` compute the
   same IEEE operations in every lane. A branch that may go another way in another lane is
   guarded by ``all_lanes``/``any_lane`` and gives the scalar result either way (wrap_pi).
3. Every branch ``tick`` (or a kernel it calls in place of a value tick_lanes reads from x:
   hand_over_decay, motor_alpha, tan_tilt, yaw_setpoint_trig, blend_apply, attitude_update,
   position_update) takes on a slot of x, s or p is a condition of
   ``tick_lanes.on_common_path``. A new branch (a new mode, a new flag) goes there too, or the
   lanes would take the common path where this tick does not.
4. What this tick writes on the common path, tick_lanes writes the same; when it gives up
   (a lane off the path, or an observer diverging) it leaves x as the scalar ticks will find it
   (the observers' slots, X_OBS .. X_POS_RUNNING, put back from its ``saved``).

tests/control/test_kernel_layout.py checks rules 1 and 3 on the source (every kernel tick_lanes calls is
one this tick calls; every slot this tick branches on is read by on_common_path);
tests/headless/test_lanes.py and tests/control/test_indi_lanes.py fly both and compare the bits.
"""
from __future__ import annotations

import math

from sim import lane_math
from sim.kernel import kernel
from sim.lanes import select

from app.control.kernels.layout import (F_ATT_COMP_OFF, F_ATT_DIVERGED, F_POS_COMP_OFF, F_POS_COMP_OFF_TRANS,
                                        F_POS_DIVERGED, F_SENSOR, KIND_INDI, M_P, M_PD, M_PE, M_PITCH, M_PN,
                                        M_POS, M_Q, M_R, M_ROLL, M_T, M_VD, M_VE, M_VEL, M_VN, M_YAW, N_M,
                                        OBS_N, O_EST, P_COMMANDED_INPUT, P_DRAG_LXY, P_DRAG_LZ, P_DRAG_QXY, P_DRAG_QZ,
                                        P_INDI_SYNC_TAU, P_INDI_W, P_JX, P_JY, P_JZ, P_LAG_MODEL_TAU, P_MASS,
                                        P_MOTOR_TAU, P_OBS_C, P_OBS_EPS, P_OBS_H, P_OBS_KIND, P_POS_C, P_POS_EPS,
                                        P_POS_H, P_POS_KIND, P_RAW_INPUT, S_ATT, S_MODE, S_THRUST_FRACTION,
                                        X_ACC_CMD, X_ACCEL_APPLIED, X_AIR_LP, X_ATT_COMP, X_ATT_SAT, X_CMD, X_EST,
                                        X_ETA, X_ETA_DOT, X_ETA_REF, X_GOOD, X_HAS_GOOD, X_OBS_FRESH, X_OBS_PITCH,
                                        X_OBS_ROLL, X_OBS_YAW, X_POS_COMP, X_POS_EST, X_POS_OBS, X_POS_OBS_D,
                                        X_POS_OBS_E, X_POS_OBS_N, X_POS_RUNNING, X_POS_SAT, X_REINIT,
                                        X_SLEW_FRACTION, X_THRUST, X_THRUST_LAG, X_TORQUE_LAG, X_TRANS_FRESH,
                                        X_TRANS_REINIT, X_WIND_CACHED, X_WIND_E, X_WIND_GUESS, X_WIND_N,
                                        X_WIND_VALID)
from app.control.kernels.euler import angle_trig, w_inverse_t
from app.control.kernels.fades import blend_apply, blend_cancel, slew_step
from app.control.kernels.loops import (attitude_update, motor_alpha, position_update, set_attitude_compensation,
                                       set_position_compensation)
from app.control.kernels.mixing import mix
from app.control.kernels.wind_force import GRAVITY_M_S2, applied_specific_force_t, wind_from_air_force
from app.control.kernels.indi import indi_update, sync_alpha
from app.control.kernels.observer import axis_reset, axis_update

# an estimate beyond this is no physical disturbance of a 1.5 kg quad: the observer diverged
ESTIMATE_LIMIT_RAD_S2 = 400.0
ATTITUDE_LIMIT_RAD = math.radians(80.0)
RATE_LIMIT_RAD_S = 35.0
POSITION_LIMIT_M = 1.0e5
# a translational estimate beyond 3 g is no wind: the observer diverged
POS_ESTIMATE_LIMIT_M_S2 = 30.0
# the wind reading (app/control/wind_estimate.py)
WIND_SETTLE_S = 5.0
WIND_MAX_ACCEL_M_S2 = 2.0
WIND_FILTER_TAU_S = 2.0


@kernel
def plausible(m):
    """Whether a measurement can be flown on: finite, attitude and rates within reach, position not
    absurd (a Mask4 in lanes)."""
    total = m[M_T]
    for i in range(M_T + 1, N_M):  # any NaN or inf makes the sum non-finite
        total += m[i]
    return (math.isfinite(total) & (abs(m[M_ROLL]) < ATTITUDE_LIMIT_RAD) & (abs(m[M_PITCH]) < ATTITUDE_LIMIT_RAD)
            & (abs(m[M_P]) < RATE_LIMIT_RAD_S) & (abs(m[M_Q]) < RATE_LIMIT_RAD_S) & (abs(m[M_R]) < RATE_LIMIT_RAD_S)
            & (abs(m[M_PN]) < POSITION_LIMIT_M) & (abs(m[M_PE]) < POSITION_LIMIT_M)
            & (abs(m[M_PD]) < POSITION_LIMIT_M))


@kernel
def reset_observers(x, p, eta0, eta1, eta2, deta0, deta1, deta2):
    kind = int(p[P_OBS_KIND])
    axis_reset(x, X_OBS_ROLL, kind, eta0, deta0, 0.0)
    axis_reset(x, X_OBS_PITCH, kind, eta1, deta1, 0.0)
    axis_reset(x, X_OBS_YAW, kind, eta2, deta2, 0.0)
    x[X_EST] = x[X_EST + 1] = x[X_EST + 2] = 0.0
    x[X_REINIT] = 0.0
    blend_cancel(x)


@kernel
def reset_translational(x, p, m):
    """The translational observer on the measured position/velocity (δ̂_p = 0), its filters cleared."""
    kind = int(p[P_POS_KIND])
    for i in range(3):
        axis_reset(x, X_POS_OBS + i * OBS_N, kind, m[M_POS + i], m[M_VEL + i], 0.0)
        x[X_POS_EST + i] = 0.0
        x[X_ACCEL_APPLIED + i] = 0.0
    x[X_POS_RUNNING] = 0.0
    x[X_THRUST_LAG] = x[X_THRUST]
    x[X_WIND_CACHED] = 0.0
    x[X_WIND_GUESS] = x[X_WIND_GUESS + 1] = 0.0
    x[X_AIR_LP] = x[X_AIR_LP + 1] = 0.0


@kernel
def fall_back(x):
    """Compensation off on both loops (bumpless); the flags of what was switched off."""
    flags = 0
    if x[X_ATT_COMP] != 0.0:
        set_attitude_compensation(x, False)
        flags |= F_ATT_COMP_OFF
    if x[X_POS_COMP] != 0.0:
        set_position_compensation(x, False)
        flags |= F_POS_COMP_OFF
    return flags


@kernel
def translational_observers(x, p, kind, m, trig, dt_s):
    """The translational observers (of ``kind``, p[P_POS_KIND]) a tick, north, east, down, on the
    measured position/velocity and the applied specific force (the commanded one with
    P_COMMANDED_INPUT); their δ̂_p."""
    h, c, eps = p[P_POS_H], p[P_POS_C], p[P_POS_EPS]
    f0, f1, f2 = applied_specific_force_t(x[X_THRUST_LAG], p[P_MASS], trig)
    commanded = p[P_COMMANDED_INPUT] != 0.0
    a0, a1, a2 = (select(commanded, x[X_ACC_CMD], f0), select(commanded, x[X_ACC_CMD + 1], f1),
                  select(commanded, x[X_ACC_CMD + 2], f2))
    x[X_ACCEL_APPLIED], x[X_ACCEL_APPLIED + 1], x[X_ACCEL_APPLIED + 2] = a0, a1, a2
    x[X_POS_RUNNING] += dt_s
    tau = p[P_LAG_MODEL_TAU]
    d0 = axis_update(x, X_POS_OBS_N, kind, h, c, eps, False, tau, m[M_PN], m[M_VN], a0, dt_s)
    d1 = axis_update(x, X_POS_OBS_E, kind, h, c, eps, False, tau, m[M_PE], m[M_VE], a1, dt_s)
    d2 = axis_update(x, X_POS_OBS_D, kind, h, c, eps, False, tau, m[M_PD], m[M_VD], a2, dt_s)
    return d0, d1, d2


@kernel
def estimates_sound(d0, d1, d2, limit):
    """Whether three estimates are finite and below ``limit`` (beyond it, the observer diverged)."""
    return (math.isfinite(d0) & (abs(d0) < limit) & math.isfinite(d1) & (abs(d1) < limit)
            & math.isfinite(d2) & (abs(d2) < limit))


@kernel
def accept_translational(x, d0, d1, d2, dt_s):
    """δ̂_p of a sound tick into x, and through the wind reading's low-pass."""
    x[X_POS_EST], x[X_POS_EST + 1], x[X_POS_EST + 2] = d0, d1, d2
    k = dt_s / (WIND_FILTER_TAU_S + dt_s)
    x[X_AIR_LP] += k * (d0 - x[X_AIR_LP])
    x[X_AIR_LP + 1] += k * (d1 - x[X_AIR_LP + 1])


@kernel
def update_translational(x, p, m, trig, dt_s):
    kind = int(p[P_POS_KIND])
    d0, d1, d2 = translational_observers(x, p, kind, m, trig, dt_s)
    if not estimates_sound(d0, d1, d2, POS_ESTIMATE_LIMIT_M_S2):
        flags = F_POS_DIVERGED
        if x[X_POS_COMP] != 0.0:
            set_position_compensation(x, False)
            flags |= F_POS_COMP_OFF_TRANS
        for i in range(3):
            axis_reset(x, X_POS_OBS + i * OBS_N, kind, m[M_POS + i], m[M_VEL + i], 0.0)
            x[X_POS_EST + i] = 0.0
        x[X_POS_RUNNING] = 0.0
        x[X_AIR_LP] = x[X_AIR_LP + 1] = 0.0
        return flags
    accept_translational(x, d0, d1, d2, dt_s)
    return 0


@kernel
def apply_command(x, p, trig, u0, u1, u2, thrust, dt_s):
    """τ_b = J_nom W(η) u (Coriolis lumped into δ, paper eq. 5), mixed; the lag models advanced
    (``trig`` = angle_trig(η))."""
    apply_law(x, p, trig, u0, u1, u2, thrust, motor_alpha(x, p[P_MOTOR_TAU], dt_s))


@kernel
def apply_law(x, p, trig, u0, u1, u2, thrust, nominal_alpha):
    """apply_command with a tick of the nominal motor lag given (loops.motor_alpha)."""
    sr, cr, sp, cp, _sy, _cy, _tp = trig
    jx, jy, jz = p[P_JX], p[P_JY], p[P_JZ]
    tx = jx * (u0 - sp * u2)
    ty = jy * (cr * u1 + sr * cp * u2)
    tz = jz * (-sr * u1 + cr * cp * u2)
    a_thrust, a_tx, a_ty, a_tz = mix(p, thrust, tx, ty, tz, x, X_CMD)
    x[X_ATT_SAT] = select(abs(a_tx - tx) > 1e-6, 1.0, 0.0)
    x[X_ATT_SAT + 1] = select(abs(a_ty - ty) > 1e-6, 1.0, 0.0)
    x[X_ATT_SAT + 2] = select(abs(a_tz - tz) > 1e-6, 1.0, 0.0)
    alpha = select(p[P_RAW_INPUT] != 0.0, 1.0, nominal_alpha)
    tl = X_TORQUE_LAG
    x[tl] += alpha * (a_tx - x[tl])
    x[tl + 1] += alpha * (a_ty - x[tl + 1])
    x[tl + 2] += alpha * (a_tz - x[tl + 2])
    # the translational observer's collective, always through the nominal lag
    x[X_THRUST_LAG] += nominal_alpha * (a_thrust - x[X_THRUST_LAG])
    x[X_THRUST] = a_thrust


@kernel
def fault_tick(x, p, dt_s, sensor_alert_repeat):
    """A bad measurement: baseline control on the last good one, estimators reset."""
    flags = F_SENSOR
    if not sensor_alert_repeat:
        flags |= fall_back(x)
    x[X_OBS_FRESH] = 1.0
    x[X_TRANS_FRESH] = 1.0
    x[X_POS_EST] = x[X_POS_EST + 1] = x[X_POS_EST + 2] = 0.0
    if x[X_HAS_GOOD] == 0.0:
        return flags
    g = X_GOOD
    eta0, eta1, eta2 = x[g + M_ROLL], x[g + M_PITCH], x[g + M_YAW]
    u0, u1, u2 = attitude_update(x, eta0, eta1, eta2, x[X_ETA_DOT], x[X_ETA_DOT + 1], x[X_ETA_DOT + 2],
                                 x[X_ETA_REF], x[X_ETA_REF + 1], x[X_ETA_REF + 2], 0.0, 0.0, 0.0, dt_s)
    apply_command(x, p, angle_trig(eta0, eta1, eta2), u0, u1, u2, x[X_THRUST], dt_s)
    return flags


@kernel
def take_measurement(x, m):
    """A plausible measurement into x (the last good one, η, η̇); (η, η̇, angle_trig(η))."""
    for i in range(N_M):
        x[X_GOOD + i] = m[i]
    x[X_HAS_GOOD] = 1.0
    eta0, eta1, eta2 = m[M_ROLL], m[M_PITCH], m[M_YAW]
    trig = angle_trig(eta0, eta1, eta2)
    deta0, deta1, deta2 = w_inverse_t(trig, m[M_P], m[M_Q], m[M_R])
    x[X_ETA], x[X_ETA + 1], x[X_ETA + 2] = eta0, eta1, eta2
    x[X_ETA_DOT], x[X_ETA_DOT + 1], x[X_ETA_DOT + 2] = deta0, deta1, deta2
    return eta0, eta1, eta2, deta0, deta1, deta2, trig


@kernel
def attitude_observers(x, p, kind, trig, eta0, eta1, eta2, deta0, deta1, deta2, dt_s):
    """The attitude observers (of ``kind``, p[P_OBS_KIND]) a tick, roll, pitch, yaw, on η, η̇ and
    the applied torque through the nominal lag in Euler-angle space; their δ̂."""
    tl = X_TORQUE_LAG
    u_obs0, u_obs1, u_obs2 = w_inverse_t(trig, x[tl] / p[P_JX], x[tl + 1] / p[P_JY], x[tl + 2] / p[P_JZ])
    if kind == KIND_INDI:  # INDI's filters instead of an observer (kernels/indi.py)
        w, a = p[P_INDI_W], sync_alpha(p[P_INDI_SYNC_TAU], dt_s)
        return (indi_update(x, X_OBS_ROLL, w, a, eta0, deta0, u_obs0, dt_s),
                indi_update(x, X_OBS_PITCH, w, a, eta1, deta1, u_obs1, dt_s),
                indi_update(x, X_OBS_YAW, w, a, eta2, deta2, u_obs2, dt_s))
    h, c, eps, tau = p[P_OBS_H], p[P_OBS_C], p[P_OBS_EPS], p[P_LAG_MODEL_TAU]
    d0 = axis_update(x, X_OBS_ROLL, kind, h, c, eps, False, tau, eta0, deta0, u_obs0, dt_s)
    d1 = axis_update(x, X_OBS_PITCH, kind, h, c, eps, False, tau, eta1, deta1, u_obs1, dt_s)
    d2 = axis_update(x, X_OBS_YAW, kind, h, c, eps, True, tau, eta2, deta2, u_obs2, dt_s)
    return d0, d1, d2


@kernel
def tick(x, p, s, m, dt_s, sensor_alert_repeat):
    """One control tick; returns the fault flags. Its common path is tick_lanes's too: read the
    module docstring's rules before changing a branch here."""
    if not plausible(m):
        return fault_tick(x, p, dt_s, sensor_alert_repeat)
    flags = 0
    eta0, eta1, eta2, deta0, deta1, deta2, trig = take_measurement(x, m)
    kind = int(p[P_OBS_KIND])
    if x[X_OBS_FRESH] != 0.0:
        reset_observers(x, p, eta0, eta1, eta2, deta0, deta1, deta2)
        x[X_OBS_FRESH] = 0.0
    else:
        if x[X_REINIT] != 0.0:  # first tick with new observer gains: state on the measurement, δ̂ kept
            axis_reset(x, X_OBS_ROLL, kind, eta0, deta0, x[X_OBS_ROLL + O_EST])
            axis_reset(x, X_OBS_PITCH, kind, eta1, deta1, x[X_OBS_PITCH + O_EST])
            axis_reset(x, X_OBS_YAW, kind, eta2, deta2, x[X_OBS_YAW + O_EST])
            x[X_REINIT] = 0.0
        d0, d1, d2 = attitude_observers(x, p, kind, trig, eta0, eta1, eta2, deta0, deta1, deta2, dt_s)
        if not estimates_sound(d0, d1, d2, ESTIMATE_LIMIT_RAD_S2):
            flags |= F_ATT_DIVERGED | fall_back(x)
            reset_observers(x, p, eta0, eta1, eta2, deta0, deta1, deta2)
        else:
            x[X_EST], x[X_EST + 1], x[X_EST + 2] = d0, d1, d2
    if x[X_SLEW_FRACTION] < 1.0:
        slew_step(x, dt_s)
    x[X_WIND_CACHED] = 0.0
    if x[X_TRANS_FRESH] != 0.0:
        reset_translational(x, p, m)
        x[X_TRANS_FRESH] = 0.0
    else:
        if x[X_TRANS_REINIT] != 0.0:  # first tick with new translational gains (δ̂_p carried over)
            pk = int(p[P_POS_KIND])
            for i in range(3):
                axis_reset(x, X_POS_OBS + i * OBS_N, pk, m[M_POS + i], m[M_VEL + i], x[X_POS_EST + i])
            x[X_POS_RUNNING] = 0.0
            x[X_TRANS_REINIT] = 0.0
        flags |= update_translational(x, p, m, trig, dt_s)
    if s[S_MODE] != 0.0:
        thrust = s[S_THRUST_FRACTION] * 2.0 * p[P_MASS] * GRAVITY_M_S2
        x[X_ETA_REF], x[X_ETA_REF + 1], x[X_ETA_REF + 2] = s[S_ATT], s[S_ATT + 1], s[S_ATT + 2]
    else:
        thrust, rr, pr, yr = position_update(x, p[P_MASS], m, s, trig, dt_s)
        x[X_ETA_REF], x[X_ETA_REF + 1], x[X_ETA_REF + 2] = rr, pr, yr
    a0, a1, a2 = blend_apply(x, x[X_EST], x[X_EST + 1], x[X_EST + 2], dt_s)
    u0, u1, u2 = attitude_update(x, eta0, eta1, eta2, deta0, deta1, deta2, x[X_ETA_REF], x[X_ETA_REF + 1],
                                 x[X_ETA_REF + 2], a0, a1, a2, dt_s)
    apply_command(x, p, trig, u0, u1, u2, thrust, dt_s)
    return flags


@kernel
def wind_estimate(x, p, s):
    """The operator's wind reading (north, east, valid) from δ̂_p and the nominal drag; computed once
    per tick (cached in x) from the last good measurement."""
    if x[X_WIND_CACHED] != 0.0:
        return x[X_WIND_N], x[X_WIND_E], x[X_WIND_VALID] != 0.0
    x[X_WIND_CACHED] = 1.0
    if x[X_HAS_GOOD] == 0.0:
        x[X_WIND_N] = x[X_WIND_E] = x[X_WIND_VALID] = 0.0
        return 0.0, 0.0, False
    mass = p[P_MASS]
    g = X_GOOD
    wn, we = wind_from_air_force(p[P_DRAG_LXY], p[P_DRAG_QXY], p[P_DRAG_LZ], p[P_DRAG_QZ],
                                 mass * x[X_AIR_LP], mass * x[X_AIR_LP + 1], x[g + M_VN], x[g + M_VE], x[g + M_VD],
                                 x[X_ETA], x[X_ETA + 1], x[X_ETA + 2], x[X_WIND_GUESS], x[X_WIND_GUESS + 1])
    if not (math.isfinite(wn) and math.isfinite(we)):
        wn, we = 0.0, 0.0
    x[X_WIND_GUESS], x[X_WIND_GUESS + 1] = wn, we
    ah = lane_math.hypot(x[X_ACCEL_APPLIED] + x[X_POS_EST], x[X_ACCEL_APPLIED + 1] + x[X_POS_EST + 1])
    valid = (x[X_POS_RUNNING] >= WIND_SETTLE_S and s[S_MODE] == 0.0 and ah < WIND_MAX_ACCEL_M_S2
             and x[X_POS_SAT] == 0.0 and x[X_ATT_SAT] == 0.0 and x[X_ATT_SAT + 1] == 0.0 and x[X_ATT_SAT + 2] == 0.0)
    x[X_WIND_N], x[X_WIND_E], x[X_WIND_VALID] = wn, we, 1.0 if valid else 0.0
    return wn, we, valid
