"""The translational observer: the attitude observer family on the three NED axes.

Per axis j: p̈_j = a_j + δ_p,j (DESIGN "Beyond the paper"). It measures the navigation
position and velocity and is fed the specific force *actually applied as the model predicts
it*: a = g·e₃ − (T_lag / m_nom)·R(η_meas)·e₃, with T_lag the achieved collective through the
nominal motor lag and R from the measured attitude — never the position loop's commanded
acceleration (the attitude loop sits between the two, and feeding the command makes the
estimate swallow that loop's lag; ``applied_specific_force`` vs ``commanded`` in the tests).

Each axis is one ``app.control.observers`` observer (DHGO, boundary-layer DHGO or ESO) with
its own gains ``obs_hp`` / ``obs_cp``; δ̂_p is in m/s².
"""
from __future__ import annotations

from app.control.kernels.wind_force import applied_specific_force as _applied_specific_force
from app.control.observer_registry import make_observer

# boundary-layer width of the saturated DHGO on position (m). The nav solution's error moves by
# centimetres within the observer's time scale, so sign(e₁) flips at random and the plain DHGO's
# estimate chatters (measured in constant 4 m/s wind at h_p = 5: δ̂ std 0.28 m/s² with sign,
# 0.023 with sat(e/0.03 m); in the seed's wind the body-rate RMS 11 °/s against 5.4): the
# translational axes use the boundary layer when the attitude observer is the plain DHGO
POS_EPS_M = 0.03


def applied_specific_force(thrust_n: float, mass_kg: float, roll: float, pitch: float, yaw: float):
    """a = g·e₃ − (T/m)·R(η)·e₃ in NED (m/s²); R maps body FRD to NED (ZYX Euler)."""
    return _applied_specific_force(thrust_n, mass_kg, roll, pitch, yaw)


class TranslationalObserver:
    """Three axis observers on (north, east, down); ``estimate`` = δ̂_p (m/s²). A stand-alone handle on
    the observer kernels; the firmware runs the same kernels on its own state (kernels/tick.py)."""

    def __init__(self, kind: str = "dhgo", h: float = 5.0, c: float = 1.0) -> None:
        self.kind = kind
        self.axes = [make_observer(kind, h, c, POS_EPS_M) for _ in range(3)]
        self.estimate = (0.0, 0.0, 0.0)
        self.running_s = 0.0  # time since the last reset: the estimate needs a few 1/h to converge

    def set_gains(self, h: float, c: float) -> None:
        for obs in self.axes:
            obs.set_gains(h, c, POS_EPS_M)

    @property
    def h(self) -> float:
        return self.axes[0].h

    def reset(self, pos_ned_m, vel_ned_m_s, estimate=(0.0, 0.0, 0.0)) -> None:
        for i, obs in enumerate(self.axes):
            obs.reset(pos_ned_m[i], vel_ned_m_s[i], estimate[i])
        self.estimate = tuple(estimate)
        self.running_s = 0.0

    def update(self, pos_ned_m, vel_ned_m_s, accel_applied_m_s2, dt_s: float):
        """Advance by dt_s; returns δ̂_p (not yet stored: the owner checks it first)."""
        self.running_s += dt_s
        ax = self.axes
        return (ax[0].update(pos_ned_m[0], vel_ned_m_s[0], accel_applied_m_s2[0], dt_s),
                ax[1].update(pos_ned_m[1], vel_ned_m_s[1], accel_applied_m_s2[1], dt_s),
                ax[2].update(pos_ned_m[2], vel_ned_m_s[2], accel_applied_m_s2[2], dt_s))
