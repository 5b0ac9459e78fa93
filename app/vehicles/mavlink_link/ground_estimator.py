"""The ground-side estimate for a stock vehicle (no gustguard on board): the paper's observer
run on the telemetry stream."""
from __future__ import annotations

import math
from typing import Optional

from app.control.firmware import body_to_euler_accel, euler_rates
from app.control.nominal import NominalModel
from app.control.observer_registry import make_observer
from app.control.observers import wrap_pi
from app.control.params import DEFAULT_OBSERVER, Gains, default_gains
from app.vehicles.frames import QUAD_X, Frame, FrameGeometry

ESTIMATE_LIMIT_RAD_S2 = 400.0  # beyond this the estimate has diverged: restart the observers
GROUND_OBSERVER_GAINS = ("obs_h", "obs_c", "obs_eps")  # the gains that can be set on a stock vehicle


class GroundEstimator:
    """A DHGO per axis on the telemetry stream (attitude + rates at the ATTITUDE rate).

    The applied input u = W⁻¹ J_nom⁻¹ τ is modelled from the motor outputs (through the
    nominal motor lag, as on board) when the vehicle sends them, else from ATTITUDE_TARGET
    through the nominal attitude loop u = K_d (K_p (η_ref − η) − η̇); with neither, u = 0 and
    δ̂ is the whole angular acceleration. A nominal 450-quad model: on another airframe
    δ̂ also carries that model error.

    ``frame``: the motor geometry (``app.vehicles.frames``) the link read from the vehicle;
    None while it is not known yet, an ``UnknownFrame`` for one the model does not cover. In
    both cases there is no estimate (``update`` returns None, ``input_model`` says why): a
    torque mixed with the wrong geometry would be a confident wrong answer.
    """

    def __init__(self, gains: Gains | None = None, observer: str = DEFAULT_OBSERVER, model: NominalModel | None = None) -> None:
        self.model = model or NominalModel()
        self.kind = observer
        self.gains = gains or default_gains()
        g = self.gains
        self.observers = [make_observer(observer, g["obs_h"], g["obs_c"], g["obs_eps"], wrap=(i == 2)) for i in range(3)]
        self.input_model = "none"
        self.frame: Optional[Frame] = QUAD_X
        self.reset()

    def set_frame(self, frame: Optional[Frame]) -> None:
        self.frame = frame
        self.reset()

    def set_gains(self, gains: Gains) -> None:
        self.gains = gains
        for obs in self.observers:
            obs.set_gains(gains["obs_h"], gains["obs_c"], gains["obs_eps"])

    def reset(self) -> None:
        self.last_t_s: Optional[float] = None
        self.torque_lag = [0.0, 0.0, 0.0]
        self.estimate: Optional[tuple[float, float, float]] = None
        self.resets = 0

    def _torque(self, thrust_n) -> tuple[float, float, float]:
        return self.frame.torque(thrust_n, self.model.arm_m, self.model.yaw_per_thrust_m)

    def update(self, t_s: float, eta, body_rates, motor_thrust_n=None, eta_ref=None):
        """One ATTITUDE sample; returns δ̂ (rad/s², Euler axes) or None while (re)starting."""
        if not isinstance(self.frame, FrameGeometry):
            self.input_model = "frame_pending" if self.frame is None else "frame_unknown"
            self.estimate = None
            self.last_t_s = None
            return None
        roll, pitch, yaw = eta
        eta_dot = euler_rates(roll, pitch, *body_rates)
        if self.last_t_s is None or not 0.0 < t_s - self.last_t_s <= 0.5 or abs(pitch) > math.radians(80):
            for i, obs in enumerate(self.observers):
                obs.reset(eta[i], eta_dot[i])
            self.last_t_s = t_s
            self.estimate = None
            return None
        dt = t_s - self.last_t_s
        self.last_t_s = t_s
        jx, jy, jz = self.model.inertia_kg_m2
        if motor_thrust_n is not None:
            self.input_model = "actuator_outputs"
            tau = self._torque(motor_thrust_n)
            alpha = 1.0 - math.exp(-dt / self.model.motor_tau_s)
            tl = self.torque_lag
            for i in range(3):
                tl[i] += alpha * (tau[i] - tl[i])
            u = body_to_euler_accel(roll, pitch, tl[0] / jx, tl[1] / jy, tl[2] / jz)
        elif eta_ref is not None:
            self.input_model = "attitude_target"
            g = self.gains
            kp = (g["att_kp"], g["att_kp"], g["yaw_kp"])
            kd = (g["rate_kd"], g["rate_kd"], g["yaw_kd"])
            err = (eta_ref[0] - roll, eta_ref[1] - pitch, wrap_pi(eta_ref[2] - yaw))
            u = tuple(kd[i] * (kp[i] * err[i] - eta_dot[i]) for i in range(3))
        else:
            self.input_model = "none"
            u = (0.0, 0.0, 0.0)
        est = tuple(self.observers[i].update(eta[i], eta_dot[i], u[i], dt) for i in range(3))
        if not all(math.isfinite(x) and abs(x) < ESTIMATE_LIMIT_RAD_S2 for x in est):
            self.resets += 1
            for i, obs in enumerate(self.observers):
                obs.reset(eta[i], eta_dot[i])
            self.estimate = None
            return None
        self.estimate = est
        return est
