"""Disturbance observers for one attitude axis, η̈ = u + δ, all behind one interface.

- ``Dhgo``: the paper's discontinuous high-gain observer (eq. 11) with S∞⁻¹Cᵀ = (2h, h²),
  δ̂̇ = −Ω(h)·sign(C e_o), Ω(h) = f(h)·‖e_o‖, f(h) = c·h², e_o = x̂ − x.
- ``DhgoSat``: the same with sat(e₁/ε) for sign(e₁) (a boundary layer against chattering).
- ``Eso``: a linear extended-state observer in Gao's bandwidth form, poles at −h (triple).

All are fed the input that was actually applied *as the model predicts it* (the command
through the nominal motor lag) and measure the angle and its rate (paper assumption 3).
The maths is the numba kernels' (app/control/kernels/observer.py); these classes are Python
handles on one axis's state for code that runs an observer by itself (the ground-side estimator,
studies, tests). The firmware runs the same kernels on its own state vector.
"""
from __future__ import annotations

from typing import Protocol

import numpy as np

from app.control.kernels import layout as L
from app.control.kernels import observer as KO
from app.control.kernels.observer import MAX_H_DT, TWO_PI  # noqa: F401  (re-exported)


def wrap_pi(angle: float) -> float:
    return KO.wrap_pi(angle)


class AxisObserver(Protocol):
    estimate: float  # δ̂, rad/s²
    angle_hat: float
    rate_hat: float

    def set_gains(self, h: float, c: float, eps: float) -> None: ...
    def reset(self, angle_rad: float, rate_rad_s: float, estimate: float = 0.0) -> None: ...
    def update(self, angle_rad: float, rate_rad_s: float, u_applied: float, dt_s: float) -> float: ...


class _HighGainBase:
    """One axis's state (kernels/layout.py O_* slots) and the kernel that advances it."""

    KIND = L.KIND_DHGO

    def __init__(self, h: float = 30.0, c: float = 1.0, eps: float = 0.002, wrap: bool = False) -> None:
        self.wrap = bool(wrap)
        self._o = np.zeros(L.OBS_N)
        self._model_tau_s = getattr(self, "_model_tau_s", 0.02)
        self._o[L.O_TAU] = self._model_tau_s
        self.set_gains(h, c, eps)
        self.reset(0.0, 0.0)

    def set_gains(self, h: float, c: float, eps: float) -> None:
        if not (h > 0 and c > 0 and eps > 0):
            raise ValueError(f"observer gains must be positive (h={h}, c={c}, eps={eps})")
        self.h, self.c, self.eps = float(h), float(c), float(eps)

    estimate = property(lambda self: float(self._o[L.O_EST]),
                        lambda self, v: self._o.__setitem__(L.O_EST, v))
    angle_hat = property(lambda self: float(self._o[L.O_ANGLE]),
                         lambda self, v: self._o.__setitem__(L.O_ANGLE, v))
    rate_hat = property(lambda self: float(self._o[L.O_RATE]),
                        lambda self, v: self._o.__setitem__(L.O_RATE, v))

    def reset(self, angle_rad: float, rate_rad_s: float, estimate: float = 0.0) -> None:
        KO.axis_reset(self._o, 0, self.KIND, angle_rad, rate_rad_s, estimate)

    def update(self, angle_rad: float, rate_rad_s: float, u_applied: float, dt_s: float) -> float:
        """Advance by dt_s with the measured angle/rate and the applied input; returns δ̂."""
        return KO.axis_update(self._o, 0, self.KIND, self.h, self.c, self.eps, self.wrap, self._model_tau_s,
                              angle_rad, rate_rad_s, u_applied, dt_s)


class Dhgo(_HighGainBase):
    """The paper's DHGO (eq. 11), degree-2 f(h) = c·h²."""

    KIND = L.KIND_DHGO


class DhgoSat(Dhgo):
    """DHGO with a boundary layer: sat(e₁/ε) replaces sign(e₁)."""

    KIND = L.KIND_SAT


class Eso(_HighGainBase):
    """Linear ESO (Han/Gao bandwidth form): z = (η̂, η̂̇, δ̂), gains (3h, 3h², h³); uses the angle only."""

    KIND = L.KIND_ESO
