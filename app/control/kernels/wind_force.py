"""The translational side's two formulas as numba kernels: the applied specific force in NED
(app/control/translational.py) and the wind reading's inversion of the nominal drag model
(app/control/wind_estimate.py documents it).
"""
from __future__ import annotations

from sim import lane_math
from sim.kernel import kernel

from app.control.kernels.euler import angle_trig

GRAVITY_M_S2 = 9.81
NEWTON_STEPS = 6


@kernel
def applied_specific_force(thrust_n, mass_kg, roll, pitch, yaw):
    """a = g·e₃ − (T/m)·R(η)·e₃ in NED (m/s²); R maps body FRD to NED (ZYX Euler)."""
    return applied_specific_force_t(thrust_n, mass_kg, angle_trig(roll, pitch, yaw))


@kernel
def applied_specific_force_t(thrust_n, mass_kg, trig):
    """applied_specific_force with ``trig`` = angle_trig(η)."""
    sr, cr, sp, cp, sy, cy, _tp = trig
    k = thrust_n / mass_kg
    return (-k * (cr * sp * cy + sr * sy), -k * (cr * sp * sy - sr * cy), GRAVITY_M_S2 - k * cr * cp)


@kernel
def wind_from_air_force(kl0, kq0, kl2, kq2, fn_want, fe_want, vn, ve, vd, roll, pitch, yaw, wn, we):
    """The horizontal wind (north, east; m/s) whose nominal drag gives this horizontal air force (N);
    (wn, we) is the first guess (Newton from last tick's answer)."""
    sr, cr = lane_math.sin_cos(roll)
    sp, cp = lane_math.sin_cos(pitch)
    sy, cy = lane_math.sin_cos(yaw)
    r00, r01, r02 = cp * cy, sr * sp * cy - cr * sy, cr * sp * cy + sr * sy
    r10, r11, r12 = cp * sy, sr * sp * sy + cr * cy, cr * sp * sy - sr * cy
    r20, r21, r22 = -sp, sr * cp, cr * cp
    kl1, kq1 = kl0, kq0
    for _ in range(NEWTON_STEPS):
        an, ae = vn - wn, ve - we
        # air-relative velocity in body axes, v_b = Rᵀ v_rel
        b0 = r00 * an + r10 * ae + r20 * vd
        b1 = r01 * an + r11 * ae + r21 * vd
        b2 = r02 * an + r12 * ae + r22 * vd
        f0 = -(kl0 + kq0 * abs(b0)) * b0
        f1 = -(kl1 + kq1 * abs(b1)) * b1
        f2 = -(kl2 + kq2 * abs(b2)) * b2
        s0, s1, s2 = kl0 + 2.0 * kq0 * abs(b0), kl1 + 2.0 * kq1 * abs(b1), kl2 + 2.0 * kq2 * abs(b2)
        rn = r00 * f0 + r01 * f1 + r02 * f2 - fn_want
        re = r10 * f0 + r11 * f1 + r12 * f2 - fe_want
        # dF/dw = R·diag(s)·Rᵀ (its horizontal block): positive definite
        a = r00 * r00 * s0 + r01 * r01 * s1 + r02 * r02 * s2
        b = r00 * r10 * s0 + r01 * r11 * s1 + r02 * r12 * s2
        d = r10 * r10 * s0 + r11 * r11 * s1 + r12 * r12 * s2
        det = a * d - b * b
        if det <= 1e-12:
            break
        dn, de = (d * rn - b * re) / det, (a * re - b * rn) / det
        wn -= dn
        we -= de
        if abs(dn) + abs(de) < 1e-4:  # converged (from last tick's answer this takes 1–2 steps)
            break
    return wn, we
