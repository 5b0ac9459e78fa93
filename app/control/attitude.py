"""Attitude control, paper eq. 26–27 with the sign made consistent.

Per axis: r = K_p (η_ref − η) (limited to a maximum rate), e_c = r − η̇ and
- compensation on:  u = K_d e_c − δ̂      (η̈ = u + δ, so cancelling δ needs −δ̂; the paper prints +δ̂)
- compensation off: u = K_d e_c + K_i ∫e_c dt   (the classic PID baseline, same K_p, K_d)
Switching is bumpless: off→on hands the integrator's value over to a term that decays
while −δ̂ takes over; on→off starts the integrator at −δ̂.
"""
from __future__ import annotations

import math

from app.control.handover import hand_over
from app.control.observers import wrap_pi
from app.control.params import Gains

BUMPLESS_TAU_S = 0.3
# rate-command limits, as autopilots have them (PX4 MC_ROLLRATE_MAX 220 °/s; yaw kept gentler):
# without them a large yaw step (a survey turn) winds up the yaw integrator
RATE_LIMIT_RAD_S = (math.radians(220.0), math.radians(220.0), math.radians(90.0))
# about the roll/pitch authority of the airframe (one side at full thrust, the other idle): a
# tighter clamp starves the PID baseline at survey airspeeds (17 m/s into wind needs ~67 rad/s²)
INTEGRATOR_LIMIT_RAD_S2 = (150.0, 150.0, 10.0)  # yaw authority is only ~8 rad/s²


class AttitudeController:
    def __init__(self, gains: Gains, compensation: bool = True) -> None:
        self.compensation = compensation
        self.set_gains(gains)
        self.reset()

    def set_gains(self, g: Gains) -> None:
        self.kp = (g["att_kp"], g["att_kp"], g["yaw_kp"])
        self.kd = (g["rate_kd"], g["rate_kd"], g["yaw_kd"])
        self.ki = (g["rate_ki"], g["rate_ki"], g["yaw_ki"])

    def reset(self) -> None:
        self.integral = [0.0, 0.0, 0.0]
        self.saturated = [False, False, False]  # set by the owner when the mixer could not deliver an axis
        self.transfer = [0.0, 0.0, 0.0]
        self.u = (0.0, 0.0, 0.0)
        self.error_rad = (0.0, 0.0, 0.0)

    def set_compensation(self, enabled: bool, estimate) -> None:
        """Switch between compensation and the PID baseline without a bump in u."""
        if enabled == self.compensation:
            return
        self.integral, self.transfer = hand_over(enabled, self.integral, self.transfer, estimate,
                                                 INTEGRATOR_LIMIT_RAD_S2)
        self.compensation = enabled

    def update(self, eta, eta_dot, eta_ref, estimate, dt_s: float):
        """The virtual input u = commanded η̈ (rad/s²) for the three axes."""
        e0 = eta_ref[0] - eta[0]
        e1 = eta_ref[1] - eta[1]
        e2 = wrap_pi(eta_ref[2] - eta[2])
        self.error_rad = (e0, e1, e2)
        kp, kd, lim = self.kp, self.kd, RATE_LIMIT_RAD_S
        r0 = min(lim[0], max(-lim[0], kp[0] * e0))
        r1 = min(lim[1], max(-lim[1], kp[1] * e1))
        r2 = min(lim[2], max(-lim[2], kp[2] * e2))
        ec = (r0 - eta_dot[0], r1 - eta_dot[1], r2 - eta_dot[2])
        if self.compensation:
            decay = math.exp(-dt_s / BUMPLESS_TAU_S)
            tr = self.transfer
            tr[0] *= decay
            tr[1] *= decay
            tr[2] *= decay
            u = (kd[0] * ec[0] - estimate[0] + tr[0],
                 kd[1] * ec[1] - estimate[1] + tr[1],
                 kd[2] * ec[2] - estimate[2] + tr[2])
        else:
            it, ki, lim = self.integral, self.ki, INTEGRATOR_LIMIT_RAD_S2
            for i in range(3):
                step = ki[i] * ec[i] * dt_s
                if self.saturated[i] and step * it[i] > 0:  # anti-windup: don't push further into saturation
                    step = 0.0
                it[i] = min(lim[i], max(-lim[i], it[i] + step))
            u = (kd[0] * ec[0] + it[0], kd[1] * ec[1] + it[1], kd[2] * ec[2] + it[2])
        self.u = u
        return u
