"""The controller's nominal model of the airframe.

Deliberately *not* imported from ``sim/``: a real autopilot only knows its airframe
approximately, and these values differ from the simulator's by a few percent.
"""
from __future__ import annotations

from dataclasses import dataclass

GRAVITY_M_S2 = 9.81


@dataclass(frozen=True)
class NominalModel:
    mass_kg: float = 1.45
    inertia_xx_kg_m2: float = 0.0155
    inertia_yy_kg_m2: float = 0.0155
    inertia_zz_kg_m2: float = 0.028
    arm_m: float = 0.225
    yaw_per_thrust_m: float = 0.016
    motor_tau_s: float = 0.020  # the lag the observer's input model uses
    motor_thrust_min_n: float = 0.0
    motor_thrust_max_n: float = 7.5
    # body drag on the air-relative velocity, per body axis F_i = −(lin + quad·|v_i|)·v_i: what the
    # wind estimate inverts (a few percent off the simulator's, as an identified model would be)
    drag_lin_xy_n_per_m_s: float = 0.085
    drag_quad_xy_n_per_m2_s2: float = 0.0125
    drag_lin_z_n_per_m_s: float = 0.095
    drag_quad_z_n_per_m2_s2: float = 0.048

    @property
    def inertia_kg_m2(self) -> tuple[float, float, float]:
        return (self.inertia_xx_kg_m2, self.inertia_yy_kg_m2, self.inertia_zz_kg_m2)
