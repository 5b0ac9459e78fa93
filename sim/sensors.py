"""Sensors: attitude and body-rate noise, and a navigation solution whose position
error is a first-order Gauss–Markov process (correlated like a real GNSS/EKF, not
white noise at the GPS rate — white metre-level noise would make jumpy attitude
references no real autopilot produces)."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

from sim.noise import GaussianStream


@dataclass(frozen=True)
class SensorConfig:
    attitude_noise_rad: float = 0.001  # σ of the attitude estimate (white)
    rate_noise_rad_s: float = 0.002  # σ of the gyro (white, per sample)
    nav_horizontal_sigma_m: float = 1.0  # σ of the navigation position error (north, east)
    nav_vertical_sigma_m: float = 0.5
    nav_tau_s: float = 30.0  # correlation time of the position error
    # the EKF blends GNSS fixes with the IMU, so its output does not jump: the Gauss–Markov
    # error is seen through a first-order smoothing of this time constant (σ drops by ~8 %)
    nav_smoothing_tau_s: float = 5.0
    nav_velocity_sigma_m_s: float = 0.05  # σ of the velocity estimate error (Gauss–Markov too)
    nav_velocity_tau_s: float = 1.0  # an EKF's velocity is smooth: correlated over about a second

    def __post_init__(self) -> None:
        for name in ("attitude_noise_rad", "rate_noise_rad_s", "nav_horizontal_sigma_m",
                     "nav_vertical_sigma_m", "nav_velocity_sigma_m_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"sensor {name} must be a finite number >= 0, got {v}")
        for name in ("nav_tau_s", "nav_velocity_tau_s", "nav_smoothing_tau_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"sensor {name} must be > 0, got {v}")


class Measurement(NamedTuple):
    """What the flight controller sees at one instant (rad, rad/s, m, m/s; NED/FRD)."""

    t_s: float
    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    rate_p_rad_s: float  # body FRD rates (gyro)
    rate_q_rad_s: float
    rate_r_rad_s: float
    pos_n_m: float  # navigation solution
    pos_e_m: float
    pos_d_m: float
    vel_n_m_s: float
    vel_e_m_s: float
    vel_d_m_s: float


class Sensors:
    """Turns the true state into a Measurement; one seeded noise stream of its own."""

    def __init__(self, config: SensorConfig, seed: int) -> None:
        self.config = config
        self._nav_noise = GaussianStream(seed, width=6)
        self._noise = GaussianStream(seed + 1, width=6)
        self.reset()

    def reset(self) -> None:
        self._noise.reset()
        self._nav_noise.reset()
        c = self.config
        w = self._nav_noise.row()
        # start in the stationary distribution of the Gauss–Markov process
        self.nav_error_m = [c.nav_horizontal_sigma_m * w[0], c.nav_horizontal_sigma_m * w[1],
                            c.nav_vertical_sigma_m * w[2]]
        self._nav_gm_m = list(self.nav_error_m)
        self._nav_drift_m_s = [0.0, 0.0, 0.0]
        self.nav_velocity_error_m_s = [c.nav_velocity_sigma_m_s * w[3], c.nav_velocity_sigma_m_s * w[4],
                                       c.nav_velocity_sigma_m_s * w[5]]

    def advance(self, dt_s: float) -> None:
        """Move the correlated navigation error on by dt_s."""
        c = self.config
        phi = math.exp(-dt_s / c.nav_tau_s)
        k = math.sqrt(1.0 - phi * phi)
        w = self._nav_noise.row()
        g = self._nav_gm_m
        g[0] = phi * g[0] + c.nav_horizontal_sigma_m * k * w[0]
        g[1] = phi * g[1] + c.nav_horizontal_sigma_m * k * w[1]
        g[2] = phi * g[2] + c.nav_vertical_sigma_m * k * w[2]
        a = 1.0 - math.exp(-dt_s / c.nav_smoothing_tau_s)
        e = self.nav_error_m
        e[0] += a * (g[0] - e[0])
        e[1] += a * (g[1] - e[1])
        e[2] += a * (g[2] - e[2])
        # a consistent solution: the position error moves with the velocity error
        inv = 1.0 / c.nav_smoothing_tau_s
        d = self._nav_drift_m_s
        d[0], d[1], d[2] = (g[0] - e[0]) * inv, (g[1] - e[1]) * inv, (g[2] - e[2]) * inv
        phi = math.exp(-dt_s / c.nav_velocity_tau_s)
        k = c.nav_velocity_sigma_m_s * math.sqrt(1.0 - phi * phi)
        ev = self.nav_velocity_error_m_s
        ev[0] = phi * ev[0] + k * w[3]
        ev[1] = phi * ev[1] + k * w[4]
        ev[2] = phi * ev[2] + k * w[5]

    def measure(self, t_s: float, euler_rad, body_rate_rad_s, position_ned_m, velocity_ned_m_s) -> Measurement:
        c = self.config
        w = self._noise.row()
        e = self.nav_error_m
        sa, sr = c.attitude_noise_rad, c.rate_noise_rad_s
        ev = self.nav_velocity_error_m_s
        dr = self._nav_drift_m_s
        yaw = euler_rad[2] + sa * w[2]
        if yaw > math.pi or yaw < -math.pi:
            yaw = math.atan2(math.sin(yaw), math.cos(yaw))
        return Measurement(
            t_s,
            euler_rad[0] + sa * w[0],
            euler_rad[1] + sa * w[1],
            yaw,
            body_rate_rad_s[0] + sr * w[3],
            body_rate_rad_s[1] + sr * w[4],
            body_rate_rad_s[2] + sr * w[5],
            position_ned_m[0] + e[0],
            position_ned_m[1] + e[1],
            position_ned_m[2] + e[2],
            velocity_ned_m_s[0] + ev[0] + dr[0],
            velocity_ned_m_s[1] + ev[1] + dr[1],
            velocity_ned_m_s[2] + ev[2] + dr[2],
        )
