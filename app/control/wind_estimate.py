"""The operator's wind estimate, from the translational observer and the *nominal* drag model.

m_nom·δ̂_p,h is the horizontal air force on the airframe (in steady flight the mass error
cancels: the thrust that balances the drag is what the observer attributes to it). The
nominal model's drag acts per body axis, F_i = −(k_lin + k_quad·|v_i|)·v_i on the
air-relative velocity v = Rᵀ(v_ground − w); the wind w (horizontal, no vertical wind
assumed) is the one whose drag has that horizontal force, found by a few Newton steps
(the drag is monotone in w, so the 2×2 Jacobian R·diag(k_lin + 2k_quad|v_i|)·Rᵀ is positive
definite). Never the simulator's drag or wind: this runs on a real vehicle too.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from app.control.nominal import NominalModel

NEWTON_STEPS = 6
# validity: the observer must have run this long (s) and the vehicle must not be accelerating
# harder than this (the drag model is a steady-flight model; hard manoeuvres are transients)
WIND_SETTLE_S = 5.0
WIND_MAX_ACCEL_M_S2 = 2.0
# the reading is δ̂_p,h through this first-order low-pass: an operator reads a wind, not the
# estimate's nav-noise (the control loop uses the unfiltered δ̂_p)
WIND_FILTER_TAU_S = 2.0


@dataclass(frozen=True)
class WindEstimate:
    """Horizontal wind: the vector it blows toward (NED, m/s), its speed and the bearing it comes FROM."""

    north_m_s: float = 0.0
    east_m_s: float = 0.0
    valid: bool = False

    @property
    def speed_m_s(self) -> float:
        return math.hypot(self.north_m_s, self.east_m_s)

    @property
    def from_deg(self) -> float:
        """Meteorological bearing (0 = from the north, 90 = from the east)."""
        return math.degrees(math.atan2(-self.east_m_s, -self.north_m_s)) % 360.0

    def to_api(self) -> dict:
        return {"speed_m_s": self.speed_m_s, "from_deg": self.from_deg, "valid": self.valid,
                "north_m_s": self.north_m_s, "east_m_s": self.east_m_s}


def _rotation(roll: float, pitch: float, yaw: float):
    sr, cr = math.sin(roll), math.cos(roll)
    sp, cp = math.sin(pitch), math.cos(pitch)
    sy, cy = math.sin(yaw), math.cos(yaw)
    return ((cp * cy, sr * sp * cy - cr * sy, cr * sp * cy + sr * sy),
            (cp * sy, sr * sp * sy + cr * cy, cr * sp * sy - sr * cy),
            (-sp, sr * cp, cr * cp))


def wind_from_air_force(model: NominalModel, air_force_n_e_n, velocity_ned_m_s, eta_rad, guess_ne=(0.0, 0.0)):
    """The horizontal wind (north, east; m/s) whose nominal drag gives this horizontal air force (N)."""
    rot = _rotation(*eta_rad)
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = rot
    kl = (model.drag_lin_xy_n_per_m_s, model.drag_lin_xy_n_per_m_s, model.drag_lin_z_n_per_m_s)
    kq = (model.drag_quad_xy_n_per_m2_s2, model.drag_quad_xy_n_per_m2_s2, model.drag_quad_z_n_per_m2_s2)
    vn, ve, vd = velocity_ned_m_s
    fn_want, fe_want = air_force_n_e_n
    wn, we = guess_ne
    for _ in range(NEWTON_STEPS):
        an, ae = vn - wn, ve - we
        # air-relative velocity in body axes, v_b = Rᵀ v_rel
        b0 = r00 * an + r10 * ae + r20 * vd
        b1 = r01 * an + r11 * ae + r21 * vd
        b2 = r02 * an + r12 * ae + r22 * vd
        f0 = -(kl[0] + kq[0] * abs(b0)) * b0
        f1 = -(kl[1] + kq[1] * abs(b1)) * b1
        f2 = -(kl[2] + kq[2] * abs(b2)) * b2
        s0, s1, s2 = kl[0] + 2.0 * kq[0] * abs(b0), kl[1] + 2.0 * kq[1] * abs(b1), kl[2] + 2.0 * kq[2] * abs(b2)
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
