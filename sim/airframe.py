"""The simulated airframe: the *true* plant parameters.

These values belong to the simulated world only. The controller in ``app/control``
has its own nominal model (deliberately a few percent off), so a shared model error
can never cancel out and flatter the controller.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

GRAVITY_M_S2 = 9.80665
AIR_DENSITY_KG_M3 = 1.225


@dataclass(frozen=True)
class Airframe:
    """A 450-size X quadrotor like the paper's Pixhawk build (body FRD, SI units)."""

    mass_kg: float = 1.5
    arm_m: float = 0.225
    inertia_xx_kg_m2: float = 0.015
    inertia_yy_kg_m2: float = 0.015
    inertia_zz_kg_m2: float = 0.027
    yaw_per_thrust_m: float = 0.016  # rotor reaction torque / thrust
    motor_tau_s: float = 0.022  # first-order motor lag
    motor_thrust_min_n: float = 0.0
    motor_thrust_max_n: float = 7.5  # per motor, thrust/weight ~2
    # body drag on the air-relative velocity: F = -(lin * v + quad * |v| * v) per body axis
    drag_lin_xy_n_per_m_s: float = 0.08  # rotor induced drag, dominant at low speed
    drag_quad_xy_n_per_m2_s2: float = 0.012  # 0.5 * rho * Cd * A with Cd*A = 0.02 m^2
    drag_lin_z_n_per_m_s: float = 0.10
    drag_quad_z_n_per_m2_s2: float = 0.05
    # wind torque: drag acts at a centre of pressure offset from the CoG (body FRD, m)
    cop_x_m: float = 0.01
    cop_y_m: float = 0.0
    cop_z_m: float = -0.08  # above the CoG (GNSS mast, battery and gimbal shift it up)
    # rotor flapping: moment proportional to air-relative horizontal body speed
    flapping_n_m_per_m_s: float = 0.06

    def __post_init__(self) -> None:
        positive = {
            "mass_kg": self.mass_kg,
            "arm_m": self.arm_m,
            "inertia_xx_kg_m2": self.inertia_xx_kg_m2,
            "inertia_yy_kg_m2": self.inertia_yy_kg_m2,
            "inertia_zz_kg_m2": self.inertia_zz_kg_m2,
            "motor_tau_s": self.motor_tau_s,
            "motor_thrust_max_n": self.motor_thrust_max_n,
        }
        for name, value in positive.items():
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"airframe {name} must be a positive finite number, got {value}")
        if not 0.0 <= self.motor_thrust_min_n < self.motor_thrust_max_n:
            raise ValueError("airframe motor_thrust_min_n must be in [0, motor_thrust_max_n)")

    @property
    def hover_thrust_per_motor_n(self) -> float:
        return self.mass_kg * GRAVITY_M_S2 / 4.0
