"""Position hold / waypoint tracking: PID on the navigation solution → desired
acceleration → collective thrust and roll/pitch references (yaw held).
"""
from __future__ import annotations

import math

from app.control.nominal import GRAVITY_M_S2
from app.control.params import Gains

POS_INTEGRATOR_LIMIT_M_S2 = 3.0


class PositionController:
    def __init__(self, gains: Gains, mass_kg: float) -> None:
        self.mass_kg = mass_kg
        self.set_gains(gains)
        self.reset()

    def set_gains(self, g: Gains) -> None:
        self.kp, self.kd, self.ki = g["pos_kp"], g["pos_kd"], g["pos_ki"]
        self.tilt_max_rad = math.radians(g["tilt_max"])

    def reset(self) -> None:
        self.integral = [0.0, 0.0, 0.0]

    def update(self, pos, vel, pos_sp, vel_ff, yaw_sp: float, eta, dt_s: float):
        """(thrust_n, roll_ref, pitch_ref, yaw_ref) from NED position/velocity and a setpoint."""
        kp, kd, ki = self.kp, self.kd, self.ki
        acc = [0.0, 0.0, 0.0]
        it, lim = self.integral, POS_INTEGRATOR_LIMIT_M_S2
        for i in range(3):
            e = pos_sp[i] - pos[i]
            it[i] = min(lim, max(-lim, it[i] + ki * e * dt_s))
            acc[i] = kp * e + kd * (vel_ff[i] - vel[i]) + it[i]
        # vertical: never ask for less than 30 % of g upward specific force
        up = max(0.3 * GRAVITY_M_S2, GRAVITY_M_S2 - acc[2])
        horiz = math.hypot(acc[0], acc[1])
        horiz_max = up * math.tan(self.tilt_max_rad)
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
