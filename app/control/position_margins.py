"""Stability margins of the position loop: one horizontal axis, linearised around hover, with the
closed attitude loop inside it, broken at the position controller's output a_cmd (m/s²).

In hover (yaw 0) the north axis commands pitch θ_ref = −a_cmd/g and flies a = −g·θ (the east axis
is the same through roll), so the airframe's acceleration is ``T_att(s)·a_cmd`` with T_att the
closed attitude loop ``app/control/margins.py`` linearises (η/η_ref = P₀R/(1 + L_att), R the
attitude law's reference path: K_d K_p with compensation, (K_d + K_i/s)K_p for the PID). Body drag
(a little extra damping) and the vertical loop are left out.

    PID             a_cmd = −(K_p + K_d s + K_i/s)·p_nav
    compensated     a_cmd = −(K_p + K_d s)·p_nav − δ̂_p,   δ̂_p = F_p(s)(s² p_nav − a_model)

where p_nav is the navigation solution (e^(−sT_n)·e^(−sT) p: T the airframe's sensor delay, T_n an
extra delay of the navigation solution alone, a GNSS/EKF latency) and a_model the specific force as
the controller's model predicts it from the measured attitude (e^(−sT)·T_att·a_cmd). So

    L = e^(−sT_n)·A + B,  A = e^(−sT)·T_att·((K_p + K_d s + K_i/s)/s² + F_p),  B = −F_p·e^(−sT)·T_att

(the PID: F_p = 0). With no navigation delay the translational observer drops out, as the attitude
observer does with an exact model. F_p is the translational observer's: the ESO's, or for the
(boundary-layer) DHGO its describing function, at h_p, c_p.

The **position airframe delay margin** is the extra navigation-solution delay T_n that destabilises
the loop (Nyquist scan, then bisection) — the attitude measurement is not delayed with it; with
compensation it is smaller than PM/ω_c because the observer's model input (the attitude) is not
delayed with the nav solution.
"""
from __future__ import annotations

from typing import Mapping

import numpy as np

from app.control.margins import (SCAN_DECIMATION, AxisLoop, Margins, _first_unstable, default_grid, dhgo_limit_c,
                                  loop_margins, unstable_closed_loop_poles)

NAV_DELAY_SCAN_S = (0.0, 2.0, 0.005)  # from, to, step of the navigation-delay scan


def attitude_reference_path(loop: AxisLoop, s: np.ndarray) -> np.ndarray:
    """R(s): the attitude law's u per unit of η_ref (rad/s² per rad)."""
    if loop.compensation:
        return loop.kd * loop.kp * np.ones_like(s)
    return (loop.kd + loop.ki / s) * loop.kp


def attitude_closed_loop(loop: AxisLoop, w_rad_s: np.ndarray) -> np.ndarray:
    """T_att(jω) = η/η_ref of the attitude axis (the true angle; the observer and the delay inside)."""
    s = 1j * np.asarray(w_rad_s, dtype=float)
    p0 = loop.plant_gain / (s * s * (loop.plant_motor_tau_s * s + 1.0))
    return p0 * attitude_reference_path(loop, s) / (1.0 + loop.response(w_rad_s))


def translational_filter(kind: str, h: float, c: float, s: np.ndarray,
                         linearisation: str = "describing-function") -> np.ndarray:
    """F_p(s) of the translational observer (``kind`` eso, or a DHGO treated by its describing function)."""
    obs = "eso" if kind == "eso" else "dhgo"
    return AxisLoop(1.0, 1.0, 0.0, True, obs, h=h, c=c, linearisation=linearisation).observer_filter(s)


def position_margins(attitude: AxisLoop, kp: float, kd: float, ki: float, compensation: bool,
                     observer_kind: str = "dhgo-sat", h: float = 5.0, c: float = 1.0,
                     w_rad_s: np.ndarray | None = None) -> Margins:
    """The position loop's margins around ``attitude`` (the roll or pitch loop as flown): gain, phase,
    crossover, PM/ω_c, and as ``delay_margin_s`` the navigation delay that destabilises it (None:
    beyond the scan). ``motor_lag_limit_s`` is not computed here (the attitude loop's comes first)."""
    w = default_grid() if w_rad_s is None else np.asarray(w_rad_s, dtype=float)
    integrators = 3 if (not compensation and ki > 0) else 2

    def pieces(wr: np.ndarray):
        s = 1j * wr
        t_att = attitude_closed_loop(attitude, wr) * np.exp(-s * attitude.delay_s)
        ctrl = (kp + kd * s + (0.0 if compensation else ki / s)) / (s * s)
        if not compensation:
            return ctrl * t_att, np.zeros_like(s)
        f = translational_filter(observer_kind, h, c, s, attitude.linearisation)
        return (ctrl + f) * t_att, -f * t_att

    def response(wr: np.ndarray) -> np.ndarray:
        a, b = pieces(np.asarray(wr, dtype=float))
        return a + b

    m = loop_margins(response, integrators, w)
    observer_unstable = compensation and observer_kind != "eso" and c >= dhgo_limit_c(h, attitude.linearisation)
    if observer_unstable or not m.stable:
        return Margins(False, None, None, m.phase_margin_deg, m.crossover_rad_s, 0.0, 0.0, None, 0.0, None, 0.0)
    wd = w[::SCAN_DECIMATION]
    a0, b0 = pieces(wd)
    rot = -1j * wd

    def stable_with_nav_delay(extra_s: float) -> bool:
        return unstable_closed_loop_poles(1.0 + a0 * np.exp(rot * extra_s) + b0, integrators) == 0

    delay = _first_unstable(stable_with_nav_delay, *NAV_DELAY_SCAN_S)
    return Margins(True, m.gain_margin_db, m.gain_margin_low_db, m.phase_margin_deg, m.crossover_rad_s,
                   m.loop_delay_margin_s, delay, None, m.disk_alpha, m.disk_gain_margin_db, m.disk_phase_margin_deg)


def position_report(gains: Mapping[str, float], attitude: AxisLoop, pos_observer_kind: str,
                    attitude_stable: bool = True) -> dict:
    """JSON: the horizontal position loop's margins with ``gains`` (its mode from comp_pos) around the
    pitch loop ``attitude``; ``compensation`` says which position law it is. With an unstable
    attitude loop (``attitude_stable`` False) the position loop is reported unstable too."""
    comp = bool(gains["comp_pos"])
    m = position_margins(attitude, gains["pos_kp"], gains["pos_kd"], gains["pos_ki"], comp, pos_observer_kind,
                         gains["obs_hp"], gains["obs_cp"])
    if not attitude_stable:
        m = Margins(False, None, None, m.phase_margin_deg, m.crossover_rad_s, 0.0, 0.0, None, 0.0, None, 0.0)
    out = m.as_dict()
    del out["motor_lag_limit_s"]
    out["compensation"] = comp
    out["observer"] = pos_observer_kind if comp else None
    out["delay_margin_meaning"] = "extra navigation-solution delay (GNSS/EKF latency) that destabilises the loop"
    return out

