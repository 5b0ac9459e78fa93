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


def drag_force_ned(model: NominalModel, rot, v_rel_ned):
    """The nominal drag force (N, NED) and its Jacobian diag (per body axis) at this air-relative velocity."""
    kl = (model.drag_lin_xy_n_per_m_s, model.drag_lin_xy_n_per_m_s, model.drag_lin_z_n_per_m_s)
    kq = (model.drag_quad_xy_n_per_m2_s2, model.drag_quad_xy_n_per_m2_s2, model.drag_quad_z_n_per_m2_s2)
    vb = [rot[0][i] * v_rel_ned[0] + rot[1][i] * v_rel_ned[1] + rot[2][i] * v_rel_ned[2] for i in range(3)]
    fb = [-(kl[i] + kq[i] * abs(vb[i])) * vb[i] for i in range(3)]
    slope = [kl[i] + 2.0 * kq[i] * abs(vb[i]) for i in range(3)]
    f = tuple(rot[j][0] * fb[0] + rot[j][1] * fb[1] + rot[j][2] * fb[2] for j in range(3))
    return f, slope


def wind_from_air_force(model: NominalModel, air_force_n_e_n, velocity_ned_m_s, eta_rad, guess_ne=(0.0, 0.0)):
    """The horizontal wind (north, east; m/s) whose nominal drag gives this horizontal air force (N)."""
    rot = _rotation(*eta_rad)
    wn, we = guess_ne
    for _ in range(NEWTON_STEPS):
        v_rel = (velocity_ned_m_s[0] - wn, velocity_ned_m_s[1] - we, velocity_ned_m_s[2])
        f, s = drag_force_ned(model, rot, v_rel)
        rn, re = f[0] - air_force_n_e_n[0], f[1] - air_force_n_e_n[1]
        # dF/dw = R·diag(s)·Rᵀ (horizontal block)
        a = sum(rot[0][i] * s[i] * rot[0][i] for i in range(3))
        b = sum(rot[0][i] * s[i] * rot[1][i] for i in range(3))
        d = sum(rot[1][i] * s[i] * rot[1][i] for i in range(3))
        det = a * d - b * b
        if det <= 1e-12:
            break
        wn -= (d * rn - b * re) / det
        we -= (a * re - b * rn) / det
    return wn, we
