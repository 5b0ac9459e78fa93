"""The ground-side wind estimate for a stock vehicle (no gustguard on board, so no WIND_COV of ours):
the server's own reading of the wind from the vehicle's telemetry and the controller's *nominal*
drag model (``app/control/nominal.py``), never the simulator's.

Newton on the airframe, NED: p̈ = g·e₃ − (T/m)·R·e₃ + F_air/m. The telemetry gives the attitude R
(ATTITUDE) and the ground velocity (LOCAL_POSITION_NED / GLOBAL_POSITION_INT); the acceleration is
the velocity's derivative. The thrust is taken from the vertical balance, T/m = (g − p̈_d)/R₃₃ (no
vertical air force: hover or level flight, no vertical wind), not from the motor outputs: a stock
vehicle's PWM→thrust map is unknown, the vertical balance needs none. So the horizontal air force is

    F_air,h / m = p̈_h + (g − p̈_d)·(R·e₃)_h / R₃₃       (quasi-steady: ≈ g·tan(tilt) along the tilt)

and m_nom·F_air,h/m inverted through the nominal drag model (``wind_from_air_force``, per body axis)
gives the air-relative velocity, and wind = v_ground − v_air. The cost of the vertical balance is the
mass ratio: the force reads m_nom/m_true of the true one (a heavier vehicle tilts no more for the same
drag, but the model divides by less mass).

Everything goes through one first-order low-pass (``GROUND_WIND_TAU_S``, twice the on-board reading's):
the velocity, whose discrete derivative is then the low-passed acceleration, and the tilt term. An
operator reads a wind, not the nav solution's noise.

The drag the inversion uses is the nominal model's only until the airframe's own is known: an airframe
profile (``set_model``), or the scale identified in flight jointly with the wind
(``drag_calibration``: a survey's opposite lines separate drag and wind, a hover cannot). Until then the
reading's bearing holds but its speed does not (``calibration.calibrated`` False: "bearing only; speed
not yet calibrated" on the page).

Valid (``WindEstimate.valid``: the reading's bearing; its speed only once calibrated) when the filter has run ``GROUND_WIND_SETTLE_S`` since its last
(re)start, the vehicle is in the air, it is not accelerating harder than ``WIND_MAX_ACCEL_M_S2``
(the drag model is a steady-flight model; checked on a faster filter, ``ACCEL_CHECK_TAU_S``), its tilt
is below ``GROUND_WIND_MAX_TILT_DEG`` (beyond that a stock autopilot is at its tilt limit and the balance
says nothing about the drag) and no motor output is at its end stop — these three for one time
constant on end, since the low-passed reading still carries what came before. It restarts after a gap of more than ``GROUND_WIND_GAP_S`` in the samples,
a non-finite sample, or on the ground.
"""
from __future__ import annotations

import math
from typing import Optional, Sequence

from app.control.nominal import GRAVITY_M_S2, NominalModel
from app.control.wind_estimate import WIND_FILTER_TAU_S, WIND_MAX_ACCEL_M_S2, WindEstimate, wind_from_air_force
from app.vehicles.mavlink_link.drag_calibration import DragCalibration, DragCalibrator

# s: the low-pass of everything the estimate reads. Twice the on-board reading's: the nav velocity's
# error (an EKF's, correlated over seconds) is all the ground side has to go on, and the vehicle's
# own loop tilts it in answer to that error; measured (bench/bench_wind_estimate.py, 4 m/s) 2 s read
# 9.8 % / 5.2° RMS, 4 s 8.0 % / 3.1°, 6 s 8.7 % / 2.2°.
GROUND_WIND_TAU_S = 2.0 * WIND_FILTER_TAU_S
GROUND_WIND_SETTLE_S = 8.0  # s after a (re)start before the estimate is valid (two time constants)
GROUND_WIND_GAP_S = 0.5  # s: a longer gap between samples restarts the filter
GROUND_WIND_MAX_TILT_DEG = 30.0  # ArduCopter's default ANGLE_MAX; PX4 allows 45° (MPC_TILTMAX_AIR)
MOTOR_END_STOP_FRACTION = 0.02  # a motor within 2 % of zero or full thrust is saturated
MIN_INPUT_HZ = 4.0  # velocity samples a second below which the reading is not valid (a starved radio link)
# s: the acceleration the validity flag checks, filtered this fast (the reading's own low-pass would
# notice a hard manoeuvre only seconds into it)
ACCEL_CHECK_TAU_S = 0.5


class GroundWindEstimator:
    """One velocity + attitude sample at a time (``update``); the latest reading in ``estimate``."""

    def __init__(self, model: Optional[NominalModel] = None, profile: bool = False) -> None:
        self.model = model or NominalModel()
        self.profile = profile  # the model is this airframe's own (an airframe profile): its speed holds as is
        self.calibrator = DragCalibrator(self.model)  # otherwise the drag is identified in flight
        self._interval_s = 0.0
        self.reset()

    @property
    def calibration(self) -> DragCalibration:
        """The drag identification as it stands (``drag_calibration``); from the profile when there is one."""
        if self.profile:
            return DragCalibration(calibrated=True, scale=1.0, source="profile")
        return self.calibrator.calibration

    def set_model(self, model: NominalModel, profile: bool = True) -> None:
        """Another airframe (an airframe profile): the calibration starts anew."""
        self.model, self.profile = model, profile
        self.calibrator = DragCalibrator(model)
        self.reset()

    @property
    def input_hz(self) -> float:
        """The rate of the velocity + attitude samples coming in (Hz, over the last ~2 s)."""
        return 1.0 / self._interval_s if self._interval_s > 0 else 0.0

    @property
    def starved(self) -> bool:
        """Fewer than MIN_INPUT_HZ samples a second: the low-pass and its derivative are not valid then."""
        return self.input_hz < MIN_INPUT_HZ

    def forget_airframe(self) -> None:
        """A new vehicle (or a reboot): what was identified of the last one goes."""
        self.calibrator.reset()
        self.reset()

    def reset(self) -> None:
        self.last_t_s: Optional[float] = None
        self.running_s = 0.0
        self._vel_lp = [0.0, 0.0, 0.0]
        self._accel_lp = [0.0, 0.0, 0.0]
        self._vel_fast = [0.0, 0.0]
        self.accel_h_m_s2 = 0.0  # the horizontal acceleration, through ACCEL_CHECK_TAU_S
        self.steady_s = 0.0  # how long the validity conditions have held
        self._tilt_lp = [0.0, 0.0]
        self._guess = (0.0, 0.0)
        self.estimate: Optional[WindEstimate] = None  # None: no reading (restarting, on the ground)

    def update(self, t_s: float, eta_rad: Sequence[float], velocity_ned_m_s: Sequence[float],
               in_air: bool = True, motor_thrust_n: Optional[Sequence[float]] = None) -> Optional[WindEstimate]:
        """One sample: the vehicle's time (s), attitude (roll, pitch, yaw rad), ground velocity (NED m/s),
        whether it flies, and its motor thrusts (N, nominal map) where it sends them."""
        eta_rad = tuple(float(x) for x in eta_rad)
        velocity_ned_m_s = tuple(float(x) for x in velocity_ned_m_s)
        if not in_air or not all(math.isfinite(x) for x in eta_rad + velocity_ned_m_s + (t_s,)):
            self.reset()
            return None
        roll, pitch, yaw = eta_rad
        sr, cr, sp, cp = math.sin(roll), math.cos(roll), math.sin(pitch), math.cos(pitch)
        sy, cy = math.sin(yaw), math.cos(yaw)
        r33 = cr * cp  # R·e₃ = body z in NED: cos(tilt) down
        thrust_n_dir, thrust_e_dir = cr * sp * cy + sr * sy, cr * sp * sy - sr * cy
        if r33 < 0.2:  # beyond ~78° of tilt: no balance to speak of
            self.reset()
            return None
        dt = None if self.last_t_s is None else t_s - self.last_t_s
        if dt is not None and dt <= 0.0:
            return self.estimate  # the same sample again (or out of order): nothing new
        if dt is not None:  # the input rate, over ~2 s (a link budget may starve it)
            self._interval_s += (min(dt, 1.0) - self._interval_s) * min(1.0, dt / 2.0)
        if dt is None or dt > GROUND_WIND_GAP_S:
            self.reset()
            self.last_t_s = t_s
            self._vel_lp = list(velocity_ned_m_s)
            self._vel_fast = list(velocity_ned_m_s[:2])
            self._tilt_lp = [GRAVITY_M_S2 * thrust_n_dir / r33, GRAVITY_M_S2 * thrust_e_dir / r33]
            return None
        self.last_t_s = t_s
        self.running_s += dt
        k = 1.0 - math.exp(-dt / GROUND_WIND_TAU_S)
        for i in range(3):
            step = k * (velocity_ned_m_s[i] - self._vel_lp[i])
            self._vel_lp[i] += step
            self._accel_lp[i] = step / dt  # the derivative of the low-passed velocity = the low-passed accel
        kf = 1.0 - math.exp(-dt / ACCEL_CHECK_TAU_S)
        fast = [kf * (velocity_ned_m_s[i] - self._vel_fast[i]) for i in range(2)]
        self._vel_fast = [self._vel_fast[i] + fast[i] for i in range(2)]
        self.accel_h_m_s2 = math.hypot(fast[0], fast[1]) / dt
        specific_thrust = (GRAVITY_M_S2 - self._accel_lp[2]) / r33  # T/m from the vertical balance
        self._tilt_lp[0] += k * (specific_thrust * thrust_n_dir - self._tilt_lp[0])
        self._tilt_lp[1] += k * (specific_thrust * thrust_e_dir - self._tilt_lp[1])
        accel_air = (self._accel_lp[0] + self._tilt_lp[0], self._accel_lp[1] + self._tilt_lp[1])  # F_air,h / m
        tilt_deg = math.degrees(math.acos(min(1.0, r33)))
        steady = (self.accel_h_m_s2 < WIND_MAX_ACCEL_M_S2 and tilt_deg < GROUND_WIND_MAX_TILT_DEG
                  and not _at_end_stop(motor_thrust_n, self.model.motor_thrust_max_n))
        self.steady_s = self.steady_s + dt if steady else 0.0
        # the low-passed reading still carries what happened before: steady for one time constant
        valid = self.running_s >= GROUND_WIND_SETTLE_S and self.steady_s >= GROUND_WIND_TAU_S
        if valid and not self.profile:  # a steady sample for the drag identification (low-passed alike)
            self.calibrator.add(t_s, accel_air, self._vel_lp, eta_rad)
        cal = self.calibration
        scale = cal.scale if cal.calibrated and cal.scale else 1.0  # this airframe's drag per mass vs the model's
        mass = self.model.mass_kg
        force = (mass * accel_air[0] / scale, mass * accel_air[1] / scale)
        wn, we = wind_from_air_force(self.model, force, velocity_ned_m_s, eta_rad, self._guess)
        if not (math.isfinite(wn) and math.isfinite(we)):
            self.reset()
            return None
        self._guess = (wn, we)
        self.estimate = WindEstimate(wn, we, valid)
        return self.estimate


def _at_end_stop(motor_thrust_n: Optional[Sequence[float]], thrust_max_n: float) -> bool:
    if motor_thrust_n is None:
        return False
    margin = MOTOR_END_STOP_FRACTION * thrust_max_n
    return any(t <= margin or t >= thrust_max_n - margin for t in motor_thrust_n)
