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
flight) unless ``forget_lag()`` is called. The maths is ``app.control.kernels.observer.lag_update``.
"""
from __future__ import annotations

from app.control.kernels import layout as L
from app.control.kernels.observer import (ADAPT_TAU_S, AVERAGE_TAU_S, BAND_HIGH_RAD_S,  # noqa: F401 (re-exported)
                                          BAND_LOW_RAD_S, EXCITATION_FLOOR, TAU_HAT_MAX_S, TAU_HAT_MIN_S)
from app.control.nominal import NominalModel
from app.control.observers import Dhgo

TAU_HAT_RANGE_S = (TAU_HAT_MIN_S, TAU_HAT_MAX_S)


class LagDhgo(Dhgo):
    """The DHGO on an input passed through a learnt motor lag (see the module docstring)."""

    KIND = L.KIND_LAG

    def __init__(self, h: float = 30.0, c: float = 1.0, eps: float = 0.002, wrap: bool = False,
                 model_tau_s: float | None = None) -> None:
        self._model_tau_s = NominalModel().motor_tau_s if model_tau_s is None else float(model_tau_s)
        if not self._model_tau_s > 0:
            raise ValueError(f"model_tau_s must be > 0, got {model_tau_s}")
        super().__init__(h, c, eps, wrap)

    @property
    def model_tau_s(self) -> float:
        return self._model_tau_s

    tau_hat_s = property(lambda self: float(self._o[L.O_TAU]), lambda self, v: self._o.__setitem__(L.O_TAU, v))

    def forget_lag(self) -> None:
        self.tau_hat_s = self._model_tau_s
