"""The X-quad mixer as a numba kernel (app/control/mixer.py documents it): torques and collective to
the four motor thrusts, keeping roll/pitch authority before collective and yaw.
"""
from __future__ import annotations

from sim.kernel import kernel
from sim.lanes import select
from sim.rigid_body import MOTOR_FL, MOTOR_FR, MOTOR_RL, MOTOR_RR

from app.control.kernels.layout import P_ARM_AXIS, P_TMAX, P_TMIN, P_YAW_K


@kernel
def _yaw_scale(scale, t, y, lo, hi):
    """The yaw share ``scale`` after a motor at thrust t (N, roll/pitch and collective) gets yaw y:
    no more than the room left to hi (y > 0) or lo (y < 0)."""
    over = (y > 0.0) & (t + y > hi)
    under = (y < 0.0) & (t + y < lo)
    room = select(over, hi - t, lo - t) / select(over | under, y, 1.0)
    return min(scale, select(over | under, room, scale))


@kernel
def mix(p, thrust_n, tx, ty, tz, cmd_out, at=0):
    """Motor thrusts (N, sim.rigid_body's MOTORS: PX4 X order) into ``cmd_out[at:at + N_MOTORS]``; returns
    the achieved (thrust, tx, ty, tz). Priority: roll/pitch, then collective thrust, then yaw."""
    a, k = p[P_ARM_AXIS], p[P_YAW_K]
    lo, hi = p[P_TMIN], p[P_TMAX]
    rx, ry, rz = tx / (4.0 * a), ty / (4.0 * a), tz / (4.0 * k)
    rp0, rp1, rp2, rp3 = -rx + ry, rx - ry, rx + ry, -rx - ry
    span = max(rp0, rp1, rp2, rp3) - min(rp0, rp1, rp2, rp3)
    too_wide = span > hi - lo  # not even roll/pitch fits: scale it down
    s = select(too_wide, (hi - lo) / select(too_wide, span, 1.0), 1.0)
    rp0, rp1, rp2, rp3 = rp0 * s, rp1 * s, rp2 * s, rp3 * s
    base = min(max(thrust_n / 4.0, lo - min(rp0, rp1, rp2, rp3)), hi - max(rp0, rp1, rp2, rp3))
    scale = _yaw_scale(1.0, base + rp0, rz, lo, hi)
    scale = _yaw_scale(scale, base + rp1, rz, lo, hi)
    scale = _yaw_scale(scale, base + rp2, -rz, lo, hi)
    scale = _yaw_scale(scale, base + rp3, -rz, lo, hi)
    scale = max(0.0, scale)
    t0 = base + rp0 + scale * rz
    t1 = base + rp1 + scale * rz
    t2 = base + rp2 + scale * -rz
    t3 = base + rp3 + scale * -rz
    cmd_out[at + MOTOR_FR], cmd_out[at + MOTOR_RL], cmd_out[at + MOTOR_FL], cmd_out[at + MOTOR_RR] = t0, t1, t2, t3
    return t0 + t1 + t2 + t3, a * (-t0 + t1 + t2 - t3), a * (t0 - t1 + t2 - t3), k * (t0 + t1 - t2 - t3)
