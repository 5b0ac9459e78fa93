"""6-DOF rigid-body quadrotor physics: X-frame motors with first-order lag, body drag
on the air-relative velocity, wind torque (centre-of-pressure offset + rotor flapping),
fixed-step RK4.

State vector (float64, length 13, world NED / body FRD):
    [0:3]  position_ned_m      [3:6]  velocity_ned_m_s
    [6:10] q_wxyz (body -> world)   [10:13] body_rate_frd_rad_s
Motor thrusts (N, length 4) are a separate vector, X layout in PX4 order:
    0 front-right (CCW), 1 rear-left (CCW), 2 front-left (CW), 3 rear-right (CW).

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

N_STATE = 13

# indices into the packed parameter vector used by the compiled code
P_MASS, P_JXX, P_JYY, P_JZZ, P_ARM, P_YAW_K = 0, 1, 2, 3, 4, 5
P_TAU, P_TMIN, P_TMAX = 6, 7, 8
P_DLXY, P_DQXY, P_DLZ, P_DQZ = 9, 10, 11, 12
P_COPX, P_COPY, P_COPZ, P_FLAP, P_G = 13, 14, 15, 16, 17
N_PARAMS = 18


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
    t0, t1, t2, t3 = thrust_n[0], thrust_n[1], thrust_n[2], thrust_n[3]
    total = t0 + t1 + t2 + t3
    tx = a * (-t0 + t1 + t2 - t3)
    ty = a * (t0 - t1 + t2 - t3)
    tz = p[P_YAW_K] * (t0 + t1 - t2 - t3)
    return total, tx, ty, tz


@kernel
def rates(s, thrust_total_n, tx, ty, tz, wind_n, wind_e, wind_d, p):
    """ds/dt of the state ``s`` (an array or a 13-tuple), as a 13-tuple: kept in registers, so the
    RK4 step needs no scratch arrays. The rotor wrench is held over the step."""
    qw, qx, qy, qz = s[6], s[7], s[8], s[9]
    wx, wy, wz = s[10], s[11], s[12]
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
    an = s[3] - wind_n
    ae = s[4] - wind_e
    ad = s[5] - wind_d
    ub = r00 * an + r10 * ae + r20 * ad
    vb = r01 * an + r11 * ae + r21 * ad
    wb = r02 * an + r12 * ae + r22 * ad
    fx = -(p[P_DLXY] * ub + p[P_DQXY] * abs(ub) * ub)
    fy = -(p[P_DLXY] * vb + p[P_DQXY] * abs(vb) * vb)
    fz = -(p[P_DLZ] * wb + p[P_DQZ] * abs(wb) * wb) - thrust_total_n
    m = p[P_MASS]
    d0 = s[3]
    d1 = s[4]
    d2 = s[5]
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
    return (s[0] + h * k[0], s[1] + h * k[1], s[2] + h * k[2], s[3] + h * k[3], s[4] + h * k[4], s[5] + h * k[5],
            s[6] + h * k[6], s[7] + h * k[7], s[8] + h * k[8], s[9] + h * k[9], s[10] + h * k[10],
            s[11] + h * k[11], s[12] + h * k[12])


# layout of the truth vector written by step(): what held at the start of the step
T_EULER, T_EULER_RATE, T_EULER_ACCEL, T_TORQUE = 0, 3, 6, 9
N_TRUTH = 12


@kernel
def motors_step(thrust_n, thrust_cmd_n, dt, p):
    """Move the motor thrusts one step (exact first-order lag toward the clipped command; a
    non-finite command idles the motor); returns their wrench (rotor_wrench) for the step."""
    alpha = 1.0 - math.exp(-dt / p[P_TAU])
    for i in range(4):
        c = thrust_cmd_n[i]
        c = select(math.isfinite(c), c, p[P_TMIN])
        c = min(max(c, p[P_TMIN]), p[P_TMAX])
        thrust_n[i] += alpha * (c - thrust_n[i])
    return rotor_wrench(thrust_n, p)


@kernel
def body_step(s, k1, total, tx, ty, tz, wind_n, wind_e, wind_d, dt, p):
    """The RK4 step of the rigid body from k1 = ds/dt at the start (a 13-tuple, ``rates``), the
    rotor wrench held over it; the stages stay in registers."""
    s0 = (s[0], s[1], s[2], s[3], s[4], s[5], s[6], s[7], s[8], s[9], s[10], s[11], s[12])
    r2 = rates(_along(s0, 0.5 * dt, k1), total, tx, ty, tz, wind_n, wind_e, wind_d, p)
    r3 = rates(_along(s0, 0.5 * dt, r2), total, tx, ty, tz, wind_n, wind_e, wind_d, p)
    r4 = rates(_along(s0, dt, r3), total, tx, ty, tz, wind_n, wind_e, wind_d, p)
    for i in range(N_STATE):
        s[i] = s0[i] + dt / 6.0 * (k1[i] + 2.0 * r2[i] + 2.0 * r3[i] + r4[i])
    norm = math.sqrt(s[6] * s[6] + s[7] * s[7] + s[8] * s[8] + s[9] * s[9])
    for i in range(6, 10):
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
    roll, pitch, yaw = quat_to_euler(s[6], s[7], s[8], s[9])
    deta, ddeta = euler_rates_and_accel(roll, pitch, (s[10], s[11], s[12]), (k1[10], k1[11], k1[12]))
    truth[0], truth[1], truth[2] = roll, pitch, yaw
    truth[3], truth[4], truth[5] = deta
    truth[6], truth[7], truth[8] = ddeta
    truth[9], truth[10], truth[11] = tx, ty, tz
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
    droll = p_ + sr * tp * q_ + cr * tp * r_
    dpitch = cr * q_ - sr * r_
    dyaw = (sr * q_ + cr * r_) / cp
    # W·η̇ = ω with W = [[1,0,-sθ],[0,cφ,sφcθ],[0,-sφ,cφcθ]]; Ẇη̇:
    wd0 = -cp * dpitch * dyaw
    wd1 = -sr * droll * dpitch + (cr * cp * droll - sr * sp * dpitch) * dyaw
    wd2 = -cr * droll * dpitch + (-sr * cp * droll - cr * sp * dpitch) * dyaw
    a0 = body_accel[0] - wd0
    a1 = body_accel[1] - wd1
    a2 = body_accel[2] - wd2
    ddroll = a0 + sr * tp * a1 + cr * tp * a2
    ddpitch = cr * a1 - sr * a2
    ddyaw = (sr * a1 + cr * a2) / cp
    return (droll, dpitch, dyaw), (ddroll, ddpitch, ddyaw)
