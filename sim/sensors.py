"""Sensors: attitude and body-rate noise, and a navigation solution whose position
error is a first-order Gauss–Markov process (correlated like a real GNSS/EKF, not
white noise at the GPS rate — white metre-level noise would make jumpy attitude
references no real autopilot produces)."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from sim import lane_math
from sim.kernel import kernel
from sim.lanes import any_lane, select
from sim.noise import GaussianStream
from sim.slots import Layout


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


# the measurement vector: Measurement's fields in order (what sensors_measure writes, the firmware's ``m``)
MEASUREMENT = Layout("measurement")
M_T = MEASUREMENT.slot("M_T")
M_ETA = MEASUREMENT.slot("M_ETA", parts=("M_ROLL", "M_PITCH", "M_YAW"))
M_RATE = MEASUREMENT.slot("M_RATE", parts=("M_P", "M_Q", "M_R"))
M_POS = MEASUREMENT.slot("M_POS", parts=("M_PN", "M_PE", "M_PD"))
M_VEL = MEASUREMENT.slot("M_VEL", parts=("M_VN", "M_VE", "M_VD"))
M_ROLL, M_PITCH, M_YAW = MEASUREMENT.parts("M_ETA")
M_P, M_Q, M_R = MEASUREMENT.parts("M_RATE")
M_PN, M_PE, M_PD = MEASUREMENT.parts("M_POS")
M_VN, M_VE, M_VD = MEASUREMENT.parts("M_VEL")
N_M = MEASUREMENT.size

# the sensor state vector (float64): nav error, its Gauss–Markov driver, its drift, velocity error
SENSOR_STATE = Layout("sensor state")
SS_NAV = SENSOR_STATE.slot("SS_NAV", 3)
SS_GM = SENSOR_STATE.slot("SS_GM", 3)
SS_DRIFT = SENSOR_STATE.slot("SS_DRIFT", 3)
SS_VEL = SENSOR_STATE.slot("SS_VEL", 3)
# sensors_advance's factors, kept for the dt and time constants they were computed for (a key of 0,
# as in a zeroed state, matches no dt): the same numbers without 3 exp() and 2 sqrt() a step
SS_KEY = SENSOR_STATE.slot("SS_KEY", parts=("SS_KEY_DT", "SS_KEY_NAV_TAU", "SS_KEY_SMOOTH_TAU", "SS_KEY_VEL_TAU"))
SS_KEY_DT, SS_KEY_NAV_TAU, SS_KEY_SMOOTH_TAU, SS_KEY_VEL_TAU = SENSOR_STATE.parts("SS_KEY")
SS_PHI_NAV, SS_SQ_NAV, SS_A_SMOOTH, SS_PHI_VEL, SS_SQ_VEL = SENSOR_STATE.slots(
    "SS_PHI_NAV", "SS_SQ_NAV", "SS_A_SMOOTH", "SS_PHI_VEL", "SS_SQ_VEL")
N_SENSOR_STATE = SENSOR_STATE.size
# the sensor configuration vector (pack_sensors)
SENSOR_CONFIG = Layout("sensor configuration")
(SC_ATT, SC_RATE, SC_NAV_H, SC_NAV_V,
 SC_NAV_TAU, SC_SMOOTH_TAU, SC_VEL_SIGMA, SC_VEL_TAU) = SENSOR_CONFIG.slots(
    "SC_ATT", "SC_RATE", "SC_NAV_H", "SC_NAV_V",
    "SC_NAV_TAU", "SC_SMOOTH_TAU", "SC_VEL_SIGMA", "SC_VEL_TAU")
N_SENSOR_CONFIG = SENSOR_CONFIG.size
# a row of NOISE_WIDTH normals: the navigation stream's (reset, advance) and the measurement stream's
NAV_NOISE = Layout("navigation noise row")
W_NAV = NAV_NOISE.slot("W_NAV", 3)  # position error north, east, down
W_VEL = NAV_NOISE.slot("W_VEL", 3)  # velocity error
MEAS_NOISE = Layout("measurement noise row")
W_ATT = MEAS_NOISE.slot("W_ATT", 3)  # roll, pitch, yaw
W_RATE = MEAS_NOISE.slot("W_RATE", 3)  # p, q, r
NOISE_WIDTH = NAV_NOISE.size


def pack_sensors(c: SensorConfig) -> np.ndarray:
    """The sensor configuration as the flat float vector the compiled code reads."""
    return np.array([c.attitude_noise_rad, c.rate_noise_rad_s, c.nav_horizontal_sigma_m, c.nav_vertical_sigma_m,
                     c.nav_tau_s, c.nav_smoothing_tau_s, c.nav_velocity_sigma_m_s, c.nav_velocity_tau_s])


@kernel
def sensors_reset(st, c, w):
    """Start the navigation errors in the stationary distribution (w: a NAV_NOISE row)."""
    sh, sv, svel = c[SC_NAV_H], c[SC_NAV_V], c[SC_VEL_SIGMA]
    st[SS_NAV], st[SS_NAV + 1], st[SS_NAV + 2] = sh * w[W_NAV], sh * w[W_NAV + 1], sv * w[W_NAV + 2]
    for i in range(3):
        st[SS_GM + i] = st[SS_NAV + i]
        st[SS_DRIFT + i] = 0.0
    st[SS_VEL], st[SS_VEL + 1], st[SS_VEL + 2] = svel * w[W_VEL], svel * w[W_VEL + 1], svel * w[W_VEL + 2]


@kernel
def sensors_advance(st, c, w, dt_s):
    """Move the correlated navigation error on by dt_s (w: a NAV_NOISE row)."""
    if any_lane((st[SS_KEY_DT] != dt_s) | (st[SS_KEY_NAV_TAU] != c[SC_NAV_TAU])
                | (st[SS_KEY_SMOOTH_TAU] != c[SC_SMOOTH_TAU])
                | (st[SS_KEY_VEL_TAU] != c[SC_VEL_TAU])):  # (in lanes: the four share c and dt)
        phi_nav = math.exp(-dt_s / c[SC_NAV_TAU])
        st[SS_PHI_NAV], st[SS_SQ_NAV] = phi_nav, math.sqrt(1.0 - phi_nav * phi_nav)
        st[SS_A_SMOOTH] = 1.0 - math.exp(-dt_s / c[SC_SMOOTH_TAU])
        phi_vel = math.exp(-dt_s / c[SC_VEL_TAU])
        st[SS_PHI_VEL], st[SS_SQ_VEL] = phi_vel, math.sqrt(1.0 - phi_vel * phi_vel)
        st[SS_KEY_DT], st[SS_KEY_NAV_TAU] = dt_s, c[SC_NAV_TAU]
        st[SS_KEY_SMOOTH_TAU], st[SS_KEY_VEL_TAU] = c[SC_SMOOTH_TAU], c[SC_VEL_TAU]
    phi, k = st[SS_PHI_NAV], st[SS_SQ_NAV]
    g = SS_GM
    st[g] = phi * st[g] + c[SC_NAV_H] * k * w[W_NAV]
    st[g + 1] = phi * st[g + 1] + c[SC_NAV_H] * k * w[W_NAV + 1]
    st[g + 2] = phi * st[g + 2] + c[SC_NAV_V] * k * w[W_NAV + 2]
    a = st[SS_A_SMOOTH]
    e = SS_NAV
    for i in range(3):
        st[e + i] += a * (st[g + i] - st[e + i])
    # a consistent solution: the position error moves with the velocity error
    inv = 1.0 / c[SC_SMOOTH_TAU]
    for i in range(3):
        st[SS_DRIFT + i] = (st[g + i] - st[e + i]) * inv
    phi = st[SS_PHI_VEL]
    k = c[SC_VEL_SIGMA] * st[SS_SQ_VEL]
    for i in range(3):
        st[SS_VEL + i] = phi * st[SS_VEL + i] + k * w[W_VEL + i]


@kernel
def sensors_measure(st, c, w, t_s, roll, pitch, yaw, p, q, r, pn, pe, pd, vn, ve, vd, out):
    """The Measurement fields (MEASUREMENT, Measurement's order) into ``out`` (w: a MEAS_NOISE row)."""
    sa, sr = c[SC_ATT], c[SC_RATE]
    yaw = yaw + sa * w[W_ATT + 2]
    outside = (yaw > math.pi) | (yaw < -math.pi)
    if any_lane(outside):
        sin_yaw, cos_yaw = lane_math.sin_cos(yaw)
        yaw = select(outside, lane_math.atan2(sin_yaw, cos_yaw), yaw)
    out[M_T] = t_s
    out[M_ROLL] = roll + sa * w[W_ATT]
    out[M_PITCH] = pitch + sa * w[W_ATT + 1]
    out[M_YAW] = yaw
    out[M_P] = p + sr * w[W_RATE]
    out[M_Q] = q + sr * w[W_RATE + 1]
    out[M_R] = r + sr * w[W_RATE + 2]
    out[M_PN] = pn + st[SS_NAV]
    out[M_PE] = pe + st[SS_NAV + 1]
    out[M_PD] = pd + st[SS_NAV + 2]
    out[M_VN] = vn + st[SS_VEL] + st[SS_DRIFT]
    out[M_VE] = ve + st[SS_VEL + 1] + st[SS_DRIFT + 1]
    out[M_VD] = vd + st[SS_VEL + 2] + st[SS_DRIFT + 2]


class Sensors:
    """Turns the true state into a Measurement; one seeded noise stream of its own (the maths:
    the compiled ``sensors_*`` kernels above, which the headless flight loop calls directly)."""

    def __init__(self, config: SensorConfig, seed: int) -> None:
        self.config = config
        self._c = pack_sensors(config)
        self._st = np.zeros(N_SENSOR_STATE)
        self._out = np.zeros(N_M)
        self._nav_noise = GaussianStream(seed, width=NOISE_WIDTH)
        self._noise = GaussianStream(seed + 1, width=NOISE_WIDTH)
        self.reset()

    @property
    def nav_error_m(self) -> list[float]:
        return self._st[SS_NAV:SS_NAV + 3].tolist()

    @property
    def nav_velocity_error_m_s(self) -> list[float]:
        return self._st[SS_VEL:SS_VEL + 3].tolist()

    def reset(self) -> None:
        self._noise.reset()
        self._nav_noise.reset()
        sensors_reset(self._st, self._c, self._nav_noise.row_array())

    def advance(self, dt_s: float) -> None:
        """Move the correlated navigation error on by dt_s."""
        sensors_advance(self._st, self._c, self._nav_noise.row_array(), dt_s)

    def measure(self, t_s: float, euler_rad, body_rate_rad_s, position_ned_m, velocity_ned_m_s) -> Measurement:
        out = self._out
        sensors_measure(self._st, self._c, self._noise.row_array(), t_s, euler_rad[0], euler_rad[1], euler_rad[2],
                        body_rate_rad_s[0], body_rate_rad_s[1], body_rate_rad_s[2], position_ned_m[0],
                        position_ned_m[1], position_ned_m[2], velocity_ned_m_s[0], velocity_ned_m_s[1],
                        velocity_ned_m_s[2], out)
        return Measurement(*out.tolist())
