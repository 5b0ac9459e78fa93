"""The vehicle's battery: a 4S 5000 mAh LiPo; current from the motor thrust (P ∝ T^1.5)."""
from __future__ import annotations

from typing import Optional, Sequence

BATTERY_CELLS = 4
BATTERY_CAPACITY_MAH = 5000.0
BATTERY_R_OHM = 0.03
BASE_CURRENT_A = 0.5
MOTOR_CURRENT_K = 0.496  # A per N^1.5 per motor: ~14 A total in hover
BATTERY_LOW, BATTERY_CRITICAL = 0.20, 0.10  # state of charge (fraction)


class Battery:
    """Charge used (mAh), present current (A), and which warning was given (0 none, 1 low, 2 critical)."""

    def __init__(self) -> None:
        self.mah_used = 0.0
        self.current_a = 0.0
        self.warned = 0

    @property
    def soc(self) -> float:
        """State of charge, 0..1."""
        return max(0.0, 1.0 - self.mah_used / BATTERY_CAPACITY_MAH)

    @property
    def voltage_v(self) -> float:
        return BATTERY_CELLS * (3.5 + 0.7 * self.soc) - BATTERY_R_OHM * self.current_a

    def discharge(self, motor_thrust_n: Sequence[float], dt_s: float) -> Optional[str]:
        """Draw the current of these motor thrusts for ``dt_s``; "critical" or "low" when the
        charge has just fallen below that level (each said once), else None."""
        current = BASE_CURRENT_A + MOTOR_CURRENT_K * sum(max(0.0, float(x)) ** 1.5 for x in motor_thrust_n)
        self.current_a = current
        self.mah_used += current * dt_s / 3.6
        soc = self.soc
        if soc < BATTERY_CRITICAL and self.warned < 2:
            self.warned = 2
            return "critical"
        if soc < BATTERY_LOW and self.warned < 1:
            self.warned = 1
            return "low"
        return None
