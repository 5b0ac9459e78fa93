"""The operator's wind estimate, from the translational observer and the *nominal* drag model.

m_nom·δ̂_p,h is the horizontal air force on the airframe (in steady flight the mass error
cancels: the thrust that balances the drag is what the observer attributes to it). The
nominal model's drag acts per body axis, F_i = −(k_lin + k_quad·|v_i|)·v_i on the
air-relative velocity v = Rᵀ(v_ground − w); the wind w (horizontal, no vertical wind
assumed) is the one whose drag has that horizontal force, found by a few Newton steps
(the drag is monotone in w, so the 2×2 Jacobian R·diag(k_lin + 2k_quad|v_i|)·Rᵀ is positive
definite; the numba kernel ``kernels.wind_force.wind_from_air_force``). Never the simulator's drag or wind: this runs on a real vehicle too.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from app.control.kernels import tick as _tick
from app.control.kernels.wind_force import NEWTON_STEPS  # noqa: F401  (re-exported)
from app.control.kernels.wind_force import wind_from_air_force as _wind_from_air_force
from app.control.nominal import NominalModel

# validity: the observer must have run this long (s) and the vehicle must not be accelerating
# harder than this (the drag model is a steady-flight model; hard manoeuvres are transients)
WIND_SETTLE_S = _tick.WIND_SETTLE_S
WIND_MAX_ACCEL_M_S2 = _tick.WIND_MAX_ACCEL_M_S2
# the reading is δ̂_p,h through this first-order low-pass: an operator reads a wind, not the
# estimate's nav-noise (the control loop uses the unfiltered δ̂_p)
WIND_FILTER_TAU_S = _tick.WIND_FILTER_TAU_S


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


def wind_from_air_force(model: NominalModel, air_force_n_e_n, velocity_ned_m_s, eta_rad, guess_ne=(0.0, 0.0)):
    """The horizontal wind (north, east; m/s) whose nominal drag gives this horizontal air force (N)."""
    return _wind_from_air_force(model.drag_lin_xy_n_per_m_s, model.drag_quad_xy_n_per_m2_s2,
                                model.drag_lin_z_n_per_m_s, model.drag_quad_z_n_per_m2_s2,
                                air_force_n_e_n[0], air_force_n_e_n[1], *velocity_ned_m_s, *eta_rad, *guess_ne)
