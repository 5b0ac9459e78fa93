"""Position hold / waypoint tracking: PID on the navigation solution → desired
acceleration → collective thrust and roll/pitch references (yaw held).

Position compensation (``comp_pos``, DESIGN "Beyond the paper"): the acceleration command
becomes a_cmd = K_p e + K_d ė − δ̂_p, the translational observer's estimate replacing the
integrator. Switching is bumpless as on the attitude loop: off→on hands the integrator's
value to a term that decays while −δ̂_p takes over; on→off starts the integrator at −δ̂_p.
Off, the loop is today's PID, unchanged.
"""
from __future__ import annotations

import math

from app.control.handover import hand_over
from app.control.nominal import GRAVITY_M_S2
from app.control.params import Gains

POS_INTEGRATOR_LIMIT_M_S2 = 3.0
POS_BUMPLESS_TAU_S = 1.0  # the hand-over term's decay; the position loop is ~10× slower than attitude


class PositionController:
    def __init__(self, gains: Gains, mass_kg: float, observer=None) -> None:
        """``observer``: the translational observer whose gains (``obs_hp``, ``obs_cp``) this
        loop's ``set_gains`` keeps in step; its estimate arrives in ``update``."""
        self.mass_kg = mass_kg
        self.observer = observer
        self.compensation = bool(gains.get("comp_pos", 0.0))
        self.estimate = (0.0, 0.0, 0.0)  # the last δ̂_p seen (m/s²), for the bumpless hand-over
        self.set_gains(gains)
        self.reset()

    def set_gains(self, g: Gains) -> None:
        self.kp, self.kd, self.ki = g["pos_kp"], g["pos_kd"], g["pos_ki"]
        self.tilt_max_rad = math.radians(g["tilt_max"])
        if self.observer is not None and "obs_hp" in g:
            self.observer.set_gains(g["obs_hp"], g["obs_cp"])
        if "comp_pos" in g:  # the firmware's slew passes gains without the switch
            self.set_compensation(bool(g["comp_pos"]), self.estimate)

    def reset(self) -> None:
        self.integral = [0.0, 0.0, 0.0]
        self.transfer = [0.0, 0.0, 0.0]
        self.acc_cmd = (0.0, 0.0, 0.0)
        self.saturated = False  # the tilt limit clipped the horizontal command this tick

    def set_compensation(self, enabled: bool, estimate) -> None:
        """Switch between −δ̂_p and the integrator without a bump in the acceleration command."""
        if enabled == self.compensation:
            return
        self.integral, self.transfer = hand_over(enabled, self.integral, self.transfer, estimate,
                                                 (POS_INTEGRATOR_LIMIT_M_S2,) * 3)
        self.compensation = enabled

    def update(self, pos, vel, pos_sp, vel_ff, yaw_sp: float, eta, dt_s: float, estimate=(0.0, 0.0, 0.0)):
        """(thrust_n, roll_ref, pitch_ref, yaw_ref) from NED position/velocity and a setpoint;
        ``estimate`` is δ̂_p (m/s²), subtracted when position compensation is on."""
        kp, kd, ki = self.kp, self.kd, self.ki
        acc = [0.0, 0.0, 0.0]
        self.estimate = estimate
        if self.compensation:
            decay = math.exp(-dt_s / POS_BUMPLESS_TAU_S)
            tr = self.transfer
            for i in range(3):
                tr[i] *= decay
                acc[i] = kp * (pos_sp[i] - pos[i]) + kd * (vel_ff[i] - vel[i]) - estimate[i] + tr[i]
        else:
            it, lim = self.integral, POS_INTEGRATOR_LIMIT_M_S2
            for i in range(3):
                e = pos_sp[i] - pos[i]
                it[i] = min(lim, max(-lim, it[i] + ki * e * dt_s))
                acc[i] = kp * e + kd * (vel_ff[i] - vel[i]) + it[i]
        self.acc_cmd = (acc[0], acc[1], acc[2])
        # vertical: never ask for less than 30 % of g upward specific force
        up = max(0.3 * GRAVITY_M_S2, GRAVITY_M_S2 - acc[2])
        horiz = math.hypot(acc[0], acc[1])
        horiz_max = up * math.tan(self.tilt_max_rad)
        self.saturated = horiz > horiz_max
        if horiz > horiz_max:
            s = horiz_max / horiz
            acc[0] *= s
            acc[1] *= s
        # desired body z axis b3 ∝ (g e3 − a) = (−a_n, −a_e, up)
        zx, zy, zz = -acc[0], -acc[1], up
        norm = math.sqrt(zx * zx + zy * zy + zz * zz)
        zx, zy, zz = zx / norm, zy / norm, zz / norm
        cy, sy = math.cos(yaw_sp), math.sin(yaw_sp)
        xr = cy * zx + sy * zy
        yr = -sy * zx + cy * zy
        roll_ref = math.asin(max(-1.0, min(1.0, -yr)))
        pitch_ref = math.atan2(xr, zz)
        # collective: the thrust whose projection on the current body axis gives the wanted force
        sr, cr = math.sin(eta[0]), math.cos(eta[0])
        sp, cp = math.sin(eta[1]), math.cos(eta[1])
        cyaw, syaw = math.cos(eta[2]), math.sin(eta[2])
        b3x = cr * sp * cyaw + sr * syaw
        b3y = cr * sp * syaw - sr * cyaw
        b3z = cr * cp
        proj = b3x * zx + b3y * zy + b3z * zz
        thrust = self.mass_kg * norm * max(proj, 0.5)
        return thrust, roll_ref, pitch_ref, yaw_sp
