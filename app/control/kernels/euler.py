"""The Euler angles' trigonometry of a tick as numba kernels (ZYX, DESIGN.md's W(η)).

``angle_trig`` computes what every loop of a tick needs of the attitude once; the others map body
rates and body angular accelerations into Euler-angle space with it.
"""
from __future__ import annotations

from sim import lane_math
from sim.kernel import kernel


@kernel
def angle_trig(roll, pitch, yaw):
    """(sin roll, cos roll, sin pitch, cos pitch, sin yaw, cos yaw, tan pitch): what every loop of a
    tick needs of the attitude, computed once and handed down (``trig`` below)."""
    sr, cr = lane_math.sin_cos(roll)
    sp, cp = lane_math.sin_cos(pitch)
    sy, cy = lane_math.sin_cos(yaw)
    return sr, cr, sp, cp, sy, cy, sp / cp


@kernel
def w_inverse_t(trig, a0, a1, a2):
    """W⁻¹·a (ZYX), ``trig`` = angle_trig(η): Euler-angle rates from the body rates ω, or the Euler-angle
    space image of a body angular acceleration J⁻¹τ."""
    sr, cr, _sp, cp, _sy, _cy, tp = trig
    return (a0 + sr * tp * a1 + cr * tp * a2, cr * a1 - sr * a2, (sr * a1 + cr * a2) / cp)


@kernel
def euler_rates(roll, pitch, p, q, r):
    """η̇ = W⁻¹ω (ZYX)."""
    return w_inverse_t(angle_trig(roll, pitch, 0.0), p, q, r)


@kernel
def body_to_euler_accel(roll, pitch, a0, a1, a2):
    """W⁻¹·a (maps a body angular acceleration J⁻¹τ into Euler-angle space)."""
    return w_inverse_t(angle_trig(roll, pitch, 0.0), a0, a1, a2)
