"""X-quadrotor mixer (PX4 motor order) with saturation that keeps roll/pitch authority before yaw.

Motors: 0 front-right (CCW), 1 rear-left (CCW), 2 front-left (CW), 3 rear-right (CW).
Thrust along body −z; torques body FRD.
"""
from __future__ import annotations

import math

from app.control.nominal import NominalModel


class Mixer:
    def __init__(self, model: NominalModel) -> None:
        self.arm_axis_m = model.arm_m / math.sqrt(2.0)
        self.yaw_k_m = model.yaw_per_thrust_m
        self.t_min = model.motor_thrust_min_n
        self.t_max = model.motor_thrust_max_n

    def mix(self, thrust_n: float, tx: float, ty: float, tz: float):
        """Motor thrust commands (N) and the wrench they actually produce.

        Returns (t0, t1, t2, t3), (thrust_n, tx, ty, tz) achieved. Priority: roll/pitch,
        then collective thrust, then yaw.
        """
        a, k = self.arm_axis_m, self.yaw_k_m
        lo, hi = self.t_min, self.t_max
        rx, ry, rz = tx / (4.0 * a), ty / (4.0 * a), tz / (4.0 * k)
        rp = [-rx + ry, rx - ry, rx + ry, -rx - ry]
        span = max(rp) - min(rp)
        if span > hi - lo:  # not even roll/pitch fits: scale it down
            s = (hi - lo) / span
            rp = [x * s for x in rp]
        base = min(max(thrust_n / 4.0, lo - min(rp)), hi - max(rp))
        yaw = [rz, rz, -rz, -rz]
        scale = 1.0
        for r, y in zip(rp, yaw):
            t = base + r
            if y > 0 and t + y > hi:
                scale = min(scale, (hi - t) / y)
            elif y < 0 and t + y < lo:
                scale = min(scale, (lo - t) / y)
        scale = max(0.0, scale)
        t = [base + r + scale * y for r, y in zip(rp, yaw)]
        t0, t1, t2, t3 = t
        achieved = (t0 + t1 + t2 + t3, a * (-t0 + t1 + t2 - t3), a * (t0 - t1 + t2 - t3), k * (t0 + t1 - t2 - t3))
        return (t0, t1, t2, t3), achieved
