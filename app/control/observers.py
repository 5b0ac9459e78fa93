"""Disturbance observers for one attitude axis, η̈ = u + δ, all behind one interface.

- ``Dhgo``: the paper's discontinuous high-gain observer (eq. 11) with S∞⁻¹Cᵀ = (2h, h²),
  δ̂̇ = −Ω(h)·sign(C e_o), Ω(h) = f(h)·‖e_o‖, f(h) = c·h², e_o = x̂ − x.
- ``DhgoSat``: the same with sat(e₁/ε) for sign(e₁) (a boundary layer against chattering).
- ``Eso``: a linear extended-state observer in Gao's bandwidth form, poles at −h (triple).

All are fed the input that was actually applied *as the model predicts it* (the command
through the nominal motor lag) and measure the angle and its rate (paper assumption 3).
Plain floats: these run once per axis per control tick.
"""
from __future__ import annotations

import math
from typing import Protocol

TWO_PI = 2.0 * math.pi
# keep each Euler sub-step's h·dt small; the discrete loop goes unstable near h·dt ≈ 0.3
MAX_H_DT = 0.05


def wrap_pi(angle: float) -> float:
    return (angle + math.pi) % TWO_PI - math.pi


class AxisObserver(Protocol):
    estimate: float  # δ̂, rad/s²
    angle_hat: float
    rate_hat: float

    def set_gains(self, h: float, c: float, eps: float) -> None: ...
    def reset(self, angle_rad: float, rate_rad_s: float, estimate: float = 0.0) -> None: ...
    def update(self, angle_rad: float, rate_rad_s: float, u_applied: float, dt_s: float) -> float: ...


class _HighGainBase:
    """Shared state and sub-stepping of the three observers."""

    def __init__(self, h: float = 30.0, c: float = 1.0, eps: float = 0.002, wrap: bool = False) -> None:
        self.wrap = wrap
        self.set_gains(h, c, eps)
        self.reset(0.0, 0.0)

    def set_gains(self, h: float, c: float, eps: float) -> None:
        if not (h > 0 and c > 0 and eps > 0):
            raise ValueError(f"observer gains must be positive (h={h}, c={c}, eps={eps})")
        self.h, self.c, self.eps = float(h), float(c), float(eps)

    def reset(self, angle_rad: float, rate_rad_s: float, estimate: float = 0.0) -> None:
        self.angle_hat = angle_rad
        self.rate_hat = rate_rad_s
        self.estimate = estimate

    def update(self, angle_rad: float, rate_rad_s: float, u_applied: float, dt_s: float) -> float:
        """Advance by dt_s with the measured angle/rate and the applied input; returns δ̂."""
        n = max(1, math.ceil(self.h * dt_s / MAX_H_DT))
        sub = dt_s / n
        for _ in range(n):
            e1 = self.angle_hat - angle_rad
            if self.wrap:
                e1 = wrap_pi(e1)
            self._advance(e1, self.rate_hat - rate_rad_s, u_applied, sub)
        if self.wrap:
            self.angle_hat = wrap_pi(self.angle_hat)
        return self.estimate

    def _advance(self, e1: float, e2: float, u: float, dt: float) -> None:
        raise NotImplementedError


class Dhgo(_HighGainBase):
    """The paper's DHGO (eq. 11), degree-2 f(h) = c·h²."""

    def _switch(self, e1: float) -> float:
        return 1.0 if e1 > 0.0 else (-1.0 if e1 < 0.0 else 0.0)

    def _advance(self, e1: float, e2: float, u: float, dt: float) -> None:
        h = self.h
        omega = self.c * h * h * math.sqrt(e1 * e1 + e2 * e2)
        d = self.estimate
        self.angle_hat += dt * (self.rate_hat - 2.0 * h * e1)
        self.rate_hat += dt * (u + d - h * h * e1)
        self.estimate = d - dt * omega * self._switch(e1)


class DhgoSat(Dhgo):
    """DHGO with a boundary layer: sat(e₁/ε) replaces sign(e₁)."""

    def _switch(self, e1: float) -> float:
        return max(-1.0, min(1.0, e1 / self.eps))


class Eso(_HighGainBase):
    """Linear ESO (Han/Gao bandwidth form): z = (η̂, η̂̇, δ̂), gains (3h, 3h², h³); uses the angle only."""

    def _advance(self, e1: float, e2: float, u: float, dt: float) -> None:
        h = self.h
        d = self.estimate
        self.angle_hat += dt * (self.rate_hat - 3.0 * h * e1)
        self.rate_hat += dt * (u + d - 3.0 * h * h * e1)
        self.estimate = d - dt * h * h * h * e1


OBSERVERS = {"dhgo": Dhgo, "dhgo-sat": DhgoSat, "eso": Eso}


def make_observer(kind: str, h: float, c: float, eps: float, wrap: bool = False) -> AxisObserver:
    try:
        cls = OBSERVERS[kind]
    except KeyError:
        raise ValueError(f"unknown observer {kind!r} (choose from {', '.join(OBSERVERS)})") from None
    return cls(h, c, eps, wrap)


def _lag_dhgo(h: float, c: float, eps: float, wrap: bool = False) -> AxisObserver:
    """Beyond the paper: the DHGO that learns the actuator lag (its own module, which subclasses Dhgo)."""
    from app.control.lag_observer import LagDhgo

    return LagDhgo(h, c, eps, wrap)


OBSERVERS["dhgo-lag"] = _lag_dhgo
