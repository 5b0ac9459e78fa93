"""A flat ground at home level (NED d = 0): the simplest contact, applied after each physics step.

The simulator's own vehicle starts in the air and hovers; a flight controller that boots
disarmed on the ground, takes off and lands (the simulated MAVLink vehicle) needs a ground.
``GroundContact.apply(sim)`` keeps the vehicle from going below d = 0; resting on the ground
(down-force not exceeding weight) it is level at its yaw, without rates and without sliding.
"""
from __future__ import annotations

import math

GROUND_D_M = 0.0


class GroundContact:
    def __init__(self, mass_kg: float, gravity_m_s2: float = 9.80665) -> None:
        self.weight_n = mass_kg * gravity_m_s2
        self.on_ground = False

    def apply(self, sim) -> bool:
        """Clamp the simulator state to the ground; True when the vehicle rests on it."""
        s = sim.state
        if s[2] < GROUND_D_M:
            self.on_ground = False
            return False
        thrust = float(sum(sim.motor_thrust_n))
        s[2] = GROUND_D_M
        if s[5] > 0.0:
            s[5] = 0.0
        if thrust < self.weight_n:  # resting: the ground reacts, the vehicle sits level
            qw, qx, qy, qz = s[6], s[7], s[8], s[9]
            yaw = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
            s[6], s[7], s[8], s[9] = math.cos(0.5 * yaw), 0.0, 0.0, math.sin(0.5 * yaw)
            s[3] = s[4] = s[5] = 0.0
            s[10] = s[11] = s[12] = 0.0
            self.on_ground = True
        else:  # lifting off
            self.on_ground = False
        return self.on_ground
