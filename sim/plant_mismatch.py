"""Plant mismatch: how the simulated airframe differs from the one it was built as.

A frozen set of deviations applied to the *plant only* (the simulator's airframe, motors and
sensors). The controller's nominal model (``app/control/nominal.py``) never sees them: that is
the point — an airframe with slower motors, a heavier camera or a miscalibrated ESC is what the
operator actually flies, while the autopilot still believes its parameter file.

- ``motor_tau_s``: the motors' first-order lag (None = the airframe's own, 22 ms).
- ``inertia_scale``: all three moments of inertia multiplied by this.
- ``mass_scale``: the mass multiplied by this.
- ``thrust_gain``: each motor delivers this × the thrust it is commanded (worn props, a
  battery sag, an ESC calibration error); the thrust limits of the motors stay.
- ``sensor_delay_s``: every measurement the controller gets is this old (whole physics steps).
- ``attitude_noise_scale``: the σ of the attitude and gyro noise multiplied by this.
- ``drag_scale``: every body drag coefficient (linear and quadratic, all axes) multiplied by this: an
  airframe whose drag is not the one the ground side assumes (a stock vehicle with a gimbal, a slimmer one).
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from sim.airframe import Airframe
from sim.sensors import SensorConfig

# the ranges a plant may deviate by (the CLI options and their errors are built from these)
MOTOR_TAU_RANGE_S = (0.002, 0.3)
INERTIA_SCALE_RANGE = (0.3, 3.0)
MASS_SCALE_RANGE = (0.5, 1.6)  # heavier than ~1.6× the default motors cannot hover it
THRUST_GAIN_RANGE = (0.7, 1.3)
SENSOR_DELAY_RANGE_S = (0.0, 0.2)
ATTITUDE_NOISE_SCALE_RANGE = (0.0, 50.0)
DRAG_SCALE_RANGE = (0.2, 5.0)


def _check_range(name: str, value: float, lo: float, hi: float) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ValueError(f"plant {name} must be a finite number, got {value!r}")
    if not lo <= value <= hi:
        raise ValueError(f"plant {name} must be within {lo:g}..{hi:g}, got {value:g}")


@dataclass(frozen=True)
class PlantMismatch:
    motor_tau_s: float | None = None
    inertia_scale: float = 1.0
    mass_scale: float = 1.0
    thrust_gain: float = 1.0
    sensor_delay_s: float = 0.0
    attitude_noise_scale: float = 1.0
    drag_scale: float = 1.0

    def __post_init__(self) -> None:
        if self.motor_tau_s is not None:
            _check_range("motor_tau_s", self.motor_tau_s, *MOTOR_TAU_RANGE_S)
        _check_range("inertia_scale", self.inertia_scale, *INERTIA_SCALE_RANGE)
        _check_range("mass_scale", self.mass_scale, *MASS_SCALE_RANGE)
        _check_range("thrust_gain", self.thrust_gain, *THRUST_GAIN_RANGE)
        _check_range("sensor_delay_s", self.sensor_delay_s, *SENSOR_DELAY_RANGE_S)
        _check_range("attitude_noise_scale", self.attitude_noise_scale, *ATTITUDE_NOISE_SCALE_RANGE)
        _check_range("drag_scale", self.drag_scale, *DRAG_SCALE_RANGE)

    @property
    def is_nominal(self) -> bool:
        return self == PlantMismatch()

    def airframe(self, base: Airframe) -> Airframe:
        """The airframe as flown: ``base`` with the lag, inertia, mass and drag deviations."""
        k = self.drag_scale
        return dataclasses.replace(
            base,
            drag_lin_xy_n_per_m_s=base.drag_lin_xy_n_per_m_s * k,
            drag_quad_xy_n_per_m2_s2=base.drag_quad_xy_n_per_m2_s2 * k,
            drag_lin_z_n_per_m_s=base.drag_lin_z_n_per_m_s * k,
            drag_quad_z_n_per_m2_s2=base.drag_quad_z_n_per_m2_s2 * k,
            motor_tau_s=base.motor_tau_s if self.motor_tau_s is None else self.motor_tau_s,
            mass_kg=base.mass_kg * self.mass_scale,
            inertia_xx_kg_m2=base.inertia_xx_kg_m2 * self.inertia_scale,
            inertia_yy_kg_m2=base.inertia_yy_kg_m2 * self.inertia_scale,
            inertia_zz_kg_m2=base.inertia_zz_kg_m2 * self.inertia_scale,
        )

    def sensors(self, base: SensorConfig) -> SensorConfig:
        """The sensors as flown: attitude and gyro noise scaled."""
        k = self.attitude_noise_scale
        return dataclasses.replace(base, attitude_noise_rad=base.attitude_noise_rad * k,
                                   rate_noise_rad_s=base.rate_noise_rad_s * k)

    def delay_steps(self, dt_s: float) -> int:
        """The sensor delay in whole physics steps."""
        return int(round(self.sensor_delay_s / dt_s))
