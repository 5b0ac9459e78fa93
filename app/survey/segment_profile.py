"""The survey reference on one straight segment: the trapezoidal speed profile, the yaw turn and the
moving setpoint, written once and compiled (numba), for every path that flies a survey.

A segment is a rest-to-rest move of ``length_m`` along the unit vector ``u`` from ``p0``: it
accelerates at ``accel_m_s2`` for ``t_acc_s`` to ``v_peak_m_s``, cruises, and brakes for ``t_acc_s``
to rest at ``duration_s`` (a short move never reaches the survey speed: ``v_peak_m_s`` is then
√(accel·length) and there is no cruise). ``tau`` is the time since the segment's start:

* ``tau <= 0`` (before or at the start): at rest at the start, distance 0;
* ``tau >= duration_s`` (after the end; a zero-length segment has ``duration_s`` 0): at rest at the
  end, distance ``length_m``;
* otherwise the accelerating, cruising or braking phase.

The yaw goes from ``yaw0_rad`` to ``yaw0_rad + dyaw_rad`` in proportion to the distance covered,
wrapped to [-π, π); with ``dyaw_rad`` 0 it is ``yaw0_rad`` as given.

``app.survey.mission`` (``Segment.profile`` / ``setpoint``, the per-tick batch loop),
``app.survey.mission_loop`` (the compiled batch loop) and ``app.survey.live_mission`` (the live
loop) all call ``segment_reference``, so they fly the same reference to the bit.
"""
from __future__ import annotations

import math

from sim.kernel import kernel

TWO_PI = 2.0 * math.pi


@kernel(nogil=True)
def trapezoid(tau, duration_s, length_m, accel_m_s2, v_peak_m_s, t_acc_s):
    """(distance along the segment m, speed m/s) at ``tau`` s after its start (see the module docstring)."""
    if tau <= 0.0:
        return 0.0, 0.0
    if tau >= duration_s:
        return length_m, 0.0
    if tau < t_acc_s:
        return 0.5 * accel_m_s2 * tau * tau, accel_m_s2 * tau
    if tau > duration_s - t_acc_s:
        r = duration_s - tau
        return length_m - 0.5 * accel_m_s2 * r * r, accel_m_s2 * r
    return 0.5 * v_peak_m_s * t_acc_s + v_peak_m_s * (tau - t_acc_s), v_peak_m_s


@kernel(nogil=True)
def segment_reference(tau, duration_s, length_m, accel_m_s2, v_peak_m_s, t_acc_s, p0_n, p0_e, p0_d, u_n, u_e, u_d,
                      yaw0_rad, dyaw_rad):
    """The reference ``tau`` s after the segment's start: (position N, E, D m, velocity N, E, D m/s,
    yaw rad, distance along the segment m)."""
    s, v = trapezoid(tau, duration_s, length_m, accel_m_s2, v_peak_m_s, t_acc_s)
    if dyaw_rad != 0.0:
        yaw = yaw0_rad + dyaw_rad * (s / length_m if length_m > 0.0 else 1.0)
        yaw = (yaw + math.pi) % TWO_PI - math.pi
    else:
        yaw = yaw0_rad
    return (p0_n + s * u_n, p0_e + s * u_e, p0_d + s * u_d, v * u_n, v * u_e, v * u_d, yaw, s)
