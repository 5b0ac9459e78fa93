"""Beyond the paper: a DHGO that carries the actuator lag as a state and learns it online.

Why: the paper's DHGO (``observers.Dhgo``) is fed the command through the *nominal* motor lag
(DESIGN). When the airframe's motors are slower than the controller believes, the difference
between what the observer thinks was applied and what really was applied, ≈ −(τ_p − τ_n)·u̇, lands
in δ̂ at the observer's bandwidth, and the compensation feeds it straight back: the linearised loop
(``app/control/margins.py``) goes unstable at a plant lag of ≈ 35 ms for h = 30 (20 ms assumed).

What this observer does, per axis:
1. Recovers the achieved command u from the nominally lagged input the firmware hands it (the
   exact inverse of the firmware's first-order filter), and passes it through its *own* lag
   estimate τ̂ instead: û = u/(τ̂ s + 1). The DHGO (same h, c, sign()) then runs on û.
2. Learns τ̂ from the measured rate: with a lag error, the apparent disturbance η̈ − û contains
   −(τ_p − τ̂)·dû/dt. Both signals are band-passed the same way (a dirty derivative at ω_lp for η̈
   and dû/dt, a high-pass at ω_hp that removes the slow wind, which is uncorrelated with dû/dt
   anyway), and τ̂ follows the normalised gradient of y² (y = the band-passed η̈ − û, ∂y/∂τ̂ ≈ φ =
   the band-passed dû/dt): τ̂' = −γ·y·φ/⟨φ²⟩, γ = 1/ADAPT_TAU_S. A sensor delay is learnt as
   extra lag (its first-order equivalent). Adaptation pauses while the command is too quiet to
   tell (⟨φ²⟩ below a floor), and τ̂ stays within [5, 150] ms.

Same interface as the other observers (``observers.AxisObserver``); selected as ``dhgo-lag``.
``tau_hat_s`` is the learnt lag; ``reset`` keeps it (it is a property of the airframe, not of the
flight) unless ``forget_lag()`` is called.
"""
from __future__ import annotations

import math

from app.control.nominal import NominalModel
from app.control.observers import Dhgo

TAU_HAT_RANGE_S = (0.005, 0.15)
BAND_LOW_RAD_S = 10.0  # high-pass corner: below it the wind dominates η̈
BAND_HIGH_RAD_S = 80.0  # dirty-derivative corner: above it the gyro noise dominates
AVERAGE_TAU_S = 1.0  # averaging of φ², the gradient's normalisation
ADAPT_TAU_S = 4.0  # τ̂ converges with about this time constant (1/γ of the gradient law)
EXCITATION_FLOOR = 0.25  # rad²/s⁶: ⟨φ²⟩ below this, the command is too quiet to learn from


class _FirstOrder:
    """y' = (x − y)/τ, discretised exactly for a held input."""

    __slots__ = ("y",)

    def __init__(self) -> None:
        self.y = 0.0

    def step(self, x: float, a: float) -> float:
        self.y += a * (x - self.y)
        return self.y


class LagDhgo(Dhgo):
    """The DHGO on an input passed through a learnt motor lag (see the module docstring)."""

    def __init__(self, h: float = 30.0, c: float = 1.0, eps: float = 0.002, wrap: bool = False,
                 model_tau_s: float | None = None) -> None:
        self.model_tau_s = NominalModel().motor_tau_s if model_tau_s is None else float(model_tau_s)
        if not self.model_tau_s > 0:
            raise ValueError(f"model_tau_s must be > 0, got {model_tau_s}")
        self.forget_lag()
        super().__init__(h, c, eps, wrap)

    def forget_lag(self) -> None:
        self.tau_hat_s = self.model_tau_s

    def reset(self, angle_rad: float, rate_rad_s: float, estimate: float = 0.0) -> None:
        super().reset(angle_rad, rate_rad_s, estimate)
        self._u_model_prev: float | None = None  # the firmware's lagged input, last tick
        self._u_hat = 0.0
        self._rate_lp, self._u_lp = _FirstOrder(), _FirstOrder()
        self._y_hp, self._phi_hp = _FirstOrder(), _FirstOrder()  # the slow parts, subtracted
        self._phi2 = 0.0
        self._since_reset_s = 0.0  # adaptation waits one averaging time after a reset (⟨φ²⟩ builds up)

    def update(self, angle_rad: float, rate_rad_s: float, u_applied: float, dt_s: float) -> float:
        # 1. the achieved command, then through the learnt lag
        a_model = 1.0 - math.exp(-dt_s / self.model_tau_s)
        if self._u_model_prev is None:
            u_raw = u_applied
            self._u_hat = u_applied
            self._rate_lp.y = rate_rad_s
            self._u_lp.y = u_applied
        else:
            u_raw = self._u_model_prev + (u_applied - self._u_model_prev) / a_model
        self._u_model_prev = u_applied
        self._u_hat += (1.0 - math.exp(-dt_s / self.tau_hat_s)) * (u_raw - self._u_hat)
        u_hat = self._u_hat
        # 2. the DHGO on û (the parent's sub-stepping)
        estimate = super().update(angle_rad, rate_rad_s, u_hat, dt_s)
        # 3. learn the lag: y = BP[η̈ − û], φ = BP[dû/dt], lag error = −⟨yφ⟩/⟨φ²⟩
        a_lp = 1.0 - math.exp(-dt_s * BAND_HIGH_RAD_S)
        accel = BAND_HIGH_RAD_S * (rate_rad_s - self._rate_lp.y)  # s·LP[η̇] (before the update)
        du = BAND_HIGH_RAD_S * (u_hat - self._u_lp.y)  # s·LP[û]
        u_lp = self._u_lp.y
        self._rate_lp.step(rate_rad_s, a_lp)
        self._u_lp.step(u_hat, a_lp)
        a_hp = 1.0 - math.exp(-dt_s * BAND_LOW_RAD_S)
        y_raw = accel - u_lp
        y = y_raw - self._y_hp.step(y_raw, a_hp)
        phi = du - self._phi_hp.step(du, a_hp)
        # normalised gradient on y² (∂y/∂τ̂ ≈ φ): τ̂' = −γ·y·φ/⟨φ²⟩, paused when the command is quiet
        a_avg = 1.0 - math.exp(-dt_s / AVERAGE_TAU_S)
        self._phi2 += a_avg * (phi * phi - self._phi2)
        self._since_reset_s += dt_s
        if self._since_reset_s > AVERAGE_TAU_S and self._phi2 > EXCITATION_FLOOR:
            tau = self.tau_hat_s - dt_s / ADAPT_TAU_S * y * phi / self._phi2
            self.tau_hat_s = min(TAU_HAT_RANGE_S[1], max(TAU_HAT_RANGE_S[0], tau))
        return estimate

