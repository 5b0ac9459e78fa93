"""6-DOF rigid-body quadrotor physics: X-frame motors with first-order lag, body drag
on the air-relative velocity, wind torque (centre-of-pressure offset + rotor flapping),
fixed-step RK4.

State vector (float64, BODY below, world NED / body FRD): position_ned_m (B_POS),
velocity_ned_m_s (B_VEL), q_wxyz body -> world (B_QUAT), body_rate_frd_rad_s (B_RATE).
Motor thrusts (N, MOTORS below) are a separate vector, X layout in PX4 order:
front-right (CCW), rear-left (CCW), front-left (CW), rear-right (CW).

The hot functions are compiled with numba (a single vehicle in small numpy arrays costs
~40 µs/step in pure Python; compiled it is ~1 µs).
"""
from __future__ import annotations

import math

import numpy as np

from sim import lane_math
from sim.airframe import AIR_DENSITY_KG_M3, GRAVITY_M_S2, Airframe  # noqa: F401  (re-export)
from sim.kernel import kernel
from sim.lanes import select
from sim.slots import Layout

BODY = Layout("rigid-body state")
B_POS = BODY.slot("B_POS", parts=("B_PN", "B_PE", "B_PD"))
B_VEL = BODY.slot("B_VEL", parts=("B_VN", "B_VE", "B_VD"))
B_QUAT = BODY.slot("B_QUAT", parts=("B_QW", "B_QX", "B_QY", "B_QZ"))
B_RATE = BODY.slot("B_RATE", parts=("B_WX", "B_WY", "B_WZ"))
B_PN, B_PE, B_PD = BODY.parts("B_POS")
B_VN, B_VE, B_VD = BODY.parts("B_VEL")
B_QW, B_QX, B_QY, B_QZ = BODY.parts("B_QUAT")
B_WX, B_WY, B_WZ = BODY.parts("B_RATE")
N_STATE = BODY.size

MOTORS = Layout("motor thrusts")
MOTOR_FR, MOTOR_RL, MOTOR_FL, MOTOR_RR = MOTORS.slots("MOTOR_FR", "MOTOR_RL", "MOTOR_FL", "MOTOR_RR")
N_MOTORS = MOTORS.size

# the packed parameter vector the compiled code reads
AIRFRAME = Layout("airframe parameters")
P_MASS, P_JXX, P_JYY, P_JZZ, P_ARM, P_YAW_K = AIRFRAME.slots("P_MASS", "P_JXX", "P_JYY", "P_JZZ", "P_ARM", "P_YAW_K")
P_TAU, P_TMIN, P_TMAX = AIRFRAME.slots("P_TAU", "P_TMIN", "P_TMAX")
P_DLXY, P_DQXY, P_DLZ, P_DQZ = AIRFRAME.slots("P_DLXY", "P_DQXY", "P_DLZ", "P_DQZ")
P_COPX, P_COPY, P_COPZ, P_FLAP, P_G = AIRFRAME.slots("P_COPX", "P_COPY", "P_COPZ", "P_FLAP", "P_G")
N_PARAMS = AIRFRAME.size


def pack_airframe(a: Airframe) -> np.ndarray:
    """The airframe as the flat float vector the compiled code reads."""
    p = np.zeros(N_PARAMS)
    p[P_MASS], p[P_JXX], p[P_JYY], p[P_JZZ] = a.mass_kg, a.inertia_xx_kg_m2, a.inertia_yy_kg_m2, a.inertia_zz_kg_m2
    p[P_ARM], p[P_YAW_K] = a.arm_m, a.yaw_per_thrust_m
    p[P_TAU], p[P_TMIN], p[P_TMAX] = a.motor_tau_s, a.motor_thrust_min_n, a.motor_thrust_max_n
    p[P_DLXY], p[P_DQXY] = a.drag_lin_xy_n_per_m_s, a.drag_quad_xy_n_per_m2_s2
    p[P_DLZ], p[P_DQZ] = a.drag_lin_z_n_per_m_s, a.drag_quad_z_n_per_m2_s2
    p[P_COPX], p[P_COPY], p[P_COPZ] = a.cop_x_m, a.cop_y_m, a.cop_z_m
    p[P_FLAP], p[P_G] = a.flapping_n_m_per_m_s, GRAVITY_M_S2
    return p


@kernel
def rotor_wrench(thrust_n, p):
    """Total thrust (N, along body -z) and rotor torque (N·m, body FRD) of the four motors."""
    a = p[P_ARM] / math.sqrt(2.0)
    t0, t1, t2, t3 = thrust_n[MOTOR_FR], thrust_n[MOTOR_RL], thrust_n[MOTOR_FL], thrust_n[MOTOR_RR]
    total = t0 + t1 + t2 + t3
    tx = a * (-t0 + t1 + t2 - t3)
    ty = a * (t0 - t1 + t2 - t3)
    tz = p[P_YAW_K] * (t0 + t1 - t2 - t3)
    return total, tx, ty, tz


@kernel
def rates(s, thrust_total_n, tx, ty, tz, wind_n, wind_e, wind_d, p):
    """ds/dt of the state ``s`` (an array or a 13-tuple), as a 13-tuple: kept in registers, so the
    RK4 step needs no scratch arrays. The rotor wrench is held over the step."""
    qw, qx, qy, qz = s[B_QW], s[B_QX], s[B_QY], s[B_QZ]
    wx, wy, wz = s[B_WX], s[B_WY], s[B_WZ]
    # rotation body -> world
    r00 = 1.0 - 2.0 * (qy * qy + qz * qz)
    r01 = 2.0 * (qx * qy - qw * qz)
    r02 = 2.0 * (qx * qz + qw * qy)
    r10 = 2.0 * (qx * qy + qw * qz)
    r11 = 1.0 - 2.0 * (qx * qx + qz * qz)
    r12 = 2.0 * (qy * qz - qw * qx)
    r20 = 2.0 * (qx * qz - qw * qy)
    r21 = 2.0 * (qy * qz + qw * qx)
    r22 = 1.0 - 2.0 * (qx * qx + qy * qy)
    # air-relative velocity in body axes
    an = s[B_VN] - wind_n
    ae = s[B_VE] - wind_e
    ad = s[B_VD] - wind_d
    ub = r00 * an + r10 * ae + r20 * ad
    vb = r01 * an + r11 * ae + r21 * ad
    wb = r02 * an + r12 * ae + r22 * ad
    fx = -(p[P_DLXY] * ub + p[P_DQXY] * abs(ub) * ub)
    fy = -(p[P_DLXY] * vb + p[P_DQXY] * abs(vb) * vb)
    fz = -(p[P_DLZ] * wb + p[P_DQZ] * abs(wb) * wb) - thrust_total_n
    m = p[P_MASS]
    d0 = s[B_VN]
    d1 = s[B_VE]
    d2 = s[B_VD]
    d3 = (r00 * fx + r01 * fy + r02 * fz) / m
    d4 = (r10 * fx + r11 * fy + r12 * fz) / m
    d5 = (r20 * fx + r21 * fy + r22 * fz) / m + p[P_G]
    d6 = 0.5 * (-qx * wx - qy * wy - qz * wz)
    d7 = 0.5 * (qw * wx + qy * wz - qz * wy)
    d8 = 0.5 * (qw * wy - qx * wz + qz * wx)
    d9 = 0.5 * (qw * wz + qx * wy - qy * wx)
    # aerodynamic torque: drag (without thrust) at the centre of pressure + rotor flapping
    dz = fz + thrust_total_n
    cx, cy, cz = p[P_COPX], p[P_COPY], p[P_COPZ]
    mx = cy * dz - cz * fy - p[P_FLAP] * vb
    my = cz * fx - cx * dz + p[P_FLAP] * ub
    mz = cx * fy - cy * fx
    jx, jy, jz = p[P_JXX], p[P_JYY], p[P_JZZ]
    d10 = (tx + mx - (jz - jy) * wy * wz) / jx
    d11 = (ty + my - (jx - jz) * wz * wx) / jy
    d12 = (tz + mz - (jy - jx) * wx * wy) / jz
    return d0, d1, d2, d3, d4, d5, d6, d7, d8, d9, d10, d11, d12


@kernel
def _along(s, h, k):
    """The 13-tuple s + h·k (one RK4 stage's state)."""
    return (s[B_PN] + h * k[B_PN], s[B_PE] + h * k[B_PE], s[B_PD] + h * k[B_PD],
            s[B_VN] + h * k[B_VN], s[B_VE] + h * k[B_VE], s[B_VD] + h * k[B_VD],
            s[B_QW] + h * k[B_QW], s[B_QX] + h * k[B_QX], s[B_QY] + h * k[B_QY], s[B_QZ] + h * k[B_QZ],
            s[B_WX] + h * k[B_WX], s[B_WY] + h * k[B_WY], s[B_WZ] + h * k[B_WZ])


# the truth vector written by step(): what held at the start of the step
TRUTH = Layout("truth")
T_EULER = TRUTH.slot("T_EULER", 3)  # roll, pitch, yaw (rad)
T_EULER_RATE = TRUTH.slot("T_EULER_RATE", 3)  # η̇ (rad/s)
T_EULER_ACCEL = TRUTH.slot("T_EULER_ACCEL", 3)  # η̈ (rad/s²)
T_TORQUE = TRUTH.slot("T_TORQUE", 3)  # rotor torque, body FRD (N·m)
N_TRUTH = TRUTH.size


@kernel
def motors_step(thrust_n, thrust_cmd_n, dt, p):
    """Move the motor thrusts one step (exact first-order lag toward the clipped command; a
    non-finite command idles the motor); returns their wrench (rotor_wrench) for the step."""
    alpha = 1.0 - math.exp(-dt / p[P_TAU])
    for i in range(N_MOTORS):
        c = thrust_cmd_n[i]
        c = select(math.isfinite(c), c, p[P_TMIN])
        c = min(max(c, p[P_TMIN]), p[P_TMAX])
        thrust_n[i] += alpha * (c - thrust_n[i])
    return rotor_wrench(thrust_n, p)


@kernel
def body_step(s, k1, total, tx, ty, tz, wind_n, wind_e, wind_d, dt, p):
    """The RK4 step of the rigid body from k1 = ds/dt at the start (a 13-tuple, ``rates``), the
    rotor wrench held over it; the stages stay in registers."""
    s0 = (s[B_PN], s[B_PE], s[B_PD], s[B_VN], s[B_VE], s[B_VD], s[B_QW], s[B_QX], s[B_QY], s[B_QZ], s[B_WX],
          s[B_WY], s[B_WZ])
    r2 = rates(_along(s0, 0.5 * dt, k1), total, tx, ty, tz, wind_n, wind_e, wind_d, p)
    r3 = rates(_along(s0, 0.5 * dt, r2), total, tx, ty, tz, wind_n, wind_e, wind_d, p)
    r4 = rates(_along(s0, dt, r3), total, tx, ty, tz, wind_n, wind_e, wind_d, p)
    for i in range(N_STATE):
        s[i] = s0[i] + dt / 6.0 * (k1[i] + 2.0 * r2[i] + 2.0 * r3[i] + r4[i])
    norm = math.sqrt(s[B_QW] * s[B_QW] + s[B_QX] * s[B_QX] + s[B_QY] * s[B_QY] + s[B_QZ] * s[B_QZ])
    for i in range(B_QUAT, B_QUAT + 4):
        s[i] /= norm


@kernel
def step(s, thrust_n, thrust_cmd_n, wind_n, wind_e, wind_d, dt, p, truth):
    """Advance state ``s`` and motor thrusts by one RK4 step of ``dt`` seconds (in place).

    The motors move first (motors_step), then the rigid body is integrated with that rotor wrench
    held over the step. ``truth`` receives, for the state at the start of the step: ZYX Euler
    angles, their rates and accelerations (from the exact ds/dt) and the rotor torque.
    """
    total, tx, ty, tz = motors_step(thrust_n, thrust_cmd_n, dt, p)
    k1 = rates(s, total, tx, ty, tz, wind_n, wind_e, wind_d, p)
    roll, pitch, yaw = quat_to_euler(s[B_QW], s[B_QX], s[B_QY], s[B_QZ])
    deta, ddeta = euler_rates_and_accel(roll, pitch, (s[B_WX], s[B_WY], s[B_WZ]), (k1[B_WX], k1[B_WY], k1[B_WZ]))
    truth[T_EULER], truth[T_EULER + 1], truth[T_EULER + 2] = roll, pitch, yaw
    truth[T_EULER_RATE], truth[T_EULER_RATE + 1], truth[T_EULER_RATE + 2] = deta
    truth[T_EULER_ACCEL], truth[T_EULER_ACCEL + 1], truth[T_EULER_ACCEL + 2] = ddeta
    truth[T_TORQUE], truth[T_TORQUE + 1], truth[T_TORQUE + 2] = tx, ty, tz
    body_step(s, k1, total, tx, ty, tz, wind_n, wind_e, wind_d, dt, p)


@kernel
def step_untracked(s, thrust_n, thrust_cmd_n, wind_n, wind_e, wind_d, dt, p):
    """``step`` without the truth vector (for a flight that records none: the sweep)."""
    total, tx, ty, tz = motors_step(thrust_n, thrust_cmd_n, dt, p)
    k1 = rates(s, total, tx, ty, tz, wind_n, wind_e, wind_d, p)
    body_step(s, k1, total, tx, ty, tz, wind_n, wind_e, wind_d, dt, p)


@kernel
def quat_to_euler(qw, qx, qy, qz):
    """ZYX Euler angles (roll, pitch, yaw) in rad from a body->world quaternion (w first)."""
    roll = lane_math.atan2(2.0 * (qw * qx + qy * qz), 1.0 - 2.0 * (qx * qx + qy * qy))
    sp = 2.0 * (qw * qy - qz * qx)
    pitch = lane_math.asin(max(-1.0, min(1.0, sp)))
    yaw = lane_math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
    return roll, pitch, yaw


@kernel
def euler_to_quat(roll, pitch, yaw):
    """Body->world quaternion (w, x, y, z) from ZYX Euler angles in rad."""
    sr, cr = lane_math.sin_cos(0.5 * roll)
    sp, cp = lane_math.sin_cos(0.5 * pitch)
    sy, cy = lane_math.sin_cos(0.5 * yaw)
    return (
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    )


@kernel
def euler_rates_and_accel(roll, pitch, body_rate, body_accel):
    """Euler-angle rates η̇ = W⁻¹ω and accelerations η̈ = W⁻¹(ω̇ − Ẇη̇) (ZYX, rad/s, rad/s²)."""
    sr, cr = lane_math.sin_cos(roll)
    sp, cp = lane_math.sin_cos(pitch)
    tp = sp / cp
    p_, q_, r_ = body_rate
    w0, w1, w2 = body_accel
    droll = p_ + sr * tp * q_ + cr * tp * r_
    dpitch = cr * q_ - sr * r_
    dyaw = (sr * q_ + cr * r_) / cp
    # W·η̇ = ω with W = [[1,0,-sθ],[0,cφ,sφcθ],[0,-sφ,cφcθ]]; Ẇη̇:
    wd0 = -cp * dpitch * dyaw
    wd1 = -sr * droll * dpitch + (cr * cp * droll - sr * sp * dpitch) * dyaw
    wd2 = -cr * droll * dpitch + (-sr * cp * droll - cr * sp * dpitch) * dyaw
    a0 = w0 - wd0
    a1 = w1 - wd1
    a2 = w2 - wd2
    ddroll = a0 + sr * tp * a1 + cr * tp * a2
    ddpitch = cr * a1 - sr * a2
    ddyaw = (sr * a1 + cr * a2) / cp
    return (droll, dpitch, dyaw), (ddroll, ddpitch, ddyaw)
