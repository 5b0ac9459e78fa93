"""The survey camera's distance trigger and shutter, tick by tick, for every survey path (the batch
flight's ``fly_mission`` per tick, the live survey; the compiled loop app/survey/mission_loop.py
does the same in numba from ``SurveyCamera``'s planned triggers and lags).

The camera trigger
------------------
As an autopilot's distance-based camera trigger does, the trigger works on the
NAVIGATION solution (``vehicle.measurement``, with its Gauss–Markov GNSS error), not on the
truth: while line ``k`` is active (from the start of its segment until the next line's
segment starts) the along-line distance of the navigation position from the line's start,
``s_nav = (p_nav − start)·u``, is compared with the planned trigger distances; trigger ``j``
fires at the first tick where ``s_nav ≥ s_j``.  Triggers not fired by the time the next
line starts are reported as missed.

What a photo records (the logged-pose model)
--------------------------------------------
At the trigger tick the autopilot writes its camera-log entry (like ArduPilot's ``CAM`` /
PX4's ``camera_capture`` without hot-shoe feedback): the navigation position and the
attitude estimate *at the trigger*.  The camera, however, exposes a **shutter lag** later,
drawn per photo uniformly in ``[trigger_lag_min_s, trigger_lag_max_s]`` (default 10–20 ms,
typical of a PWM/GPIO-triggered camera; the mean part of the lag is what an operator might
calibrate out, the jitter is not).  The ``Photo`` therefore holds

* ``true_position_ned`` / ``true_euler_rad`` / ``body_rate_rad_s`` / ``velocity_ned_m_s``:
  the TRUE state at the exposure tick (``sim.state`` at the same instant as the
  measurement of that tick);
* ``logged_position_ned``: the navigation position at the trigger tick = true position at
  the trigger + GNSS/EKF error; it differs from the true exposure position by that error
  plus the distance flown during the lag (``velocity × lag``, ~7.5 cm at 5 m/s);
* ``logged_euler_rad``: the attitude estimate at the trigger tick = true attitude at the
  trigger + attitude-estimate noise; it differs from the true exposure attitude by that
  noise plus ``η̇ × lag``.

This lag is the mechanism by which body rates (wind) reach the DEM in direct
georeferencing: an attitude error δ moves every ray's ground point by about
``H·tan δ`` (1.4 m per degree at 80 m), so a rate of 10 °/s over 15 ms (0.15°) costs ~0.2 m.
A lag of zero (``trigger_lag_min_s = trigger_lag_max_s = 0``) logs the pose of the
exposure tick itself: what is left is the navigation error and the attitude noise.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from sim.rigid_body import quat_to_euler

from .planner import SurveyPlan


def line_unit(plan: SurveyPlan, k: int) -> tuple[float, float, float]:
    (a, b) = plan.lines[k]
    dn, de = b[0] - a[0], b[1] - a[1]
    L = math.hypot(dn, de)
    if L > 0:
        return (dn / L, de / L, 0.0)
    yaw = plan.line_yaws_rad[k]
    return (math.cos(yaw), math.sin(yaw), 0.0)


@dataclass(frozen=True)
class ExposureRecord:
    """Bookkeeping of one photo beyond the ``Photo`` itself (metres, seconds)."""

    index: int                     # planned trigger index (= Photo.index)
    line_index: int
    planned_ned: tuple[float, float, float]
    trigger_time_s: float          # when the navigation solution passed the trigger point
    exposure_time_s: float         # trigger + shutter lag (= Photo.time_s)
    lag_s: float
    nav_along_m: float             # navigation along-line distance at the trigger (>= planned)
    along_error_m: float           # TRUE exposure position minus the planned point, along the line
    cross_track_m: float           # TRUE exposure position off the line (+ = right of the direction of flight)


class SurveyCamera:
    """The distance trigger and the shutter of the module docstring, tick by tick.

    ``fly_mission`` and the live survey (``app/survey/live_mission.py``) both fly their camera
    with it.  Per tick: ``begin_line`` when a line segment starts, ``trigger`` while
    ``s_next`` is finite (the navigation solution of the tick), and ``expose`` when
    ``pending`` holds an exposure due at this tick (the TRUE state of the tick); ``finish``
    at the end gives the missed triggers."""

    def __init__(self, plan: SurveyPlan, config, dt_s: float) -> None:
        """``config``: the flight's ``mission.MissionConfig`` (its shutter-lag range and seed)."""
        self.plan = plan
        self.config = config
        self.dt_s = dt_s
        lag_rng = np.random.default_rng([config.seed, 0x5EED])
        self.lags = lag_rng.uniform(config.trigger_lag_min_s, config.trigger_lag_max_s,
                                     size=max(1, plan.photo_count)).tolist()
        # planned triggers per line: (index, along distance from the line start, planned point)
        per_line: list[list[tuple[int, float, tuple]]] = [[] for _ in plan.lines]
        for tp in plan.triggers:
            a, _b = plan.lines[tp.line_index]
            u = line_unit(plan, tp.line_index)
            s = (tp.position_ned[0] - a[0]) * u[0] + (tp.position_ned[1] - a[1]) * u[1]
            per_line[tp.line_index].append((tp.index, s, tp.position_ned))
        for lst in per_line:
            lst.sort(key=lambda x: x[1])
        self.per_line = per_line
        self.line = -1                 # the active camera line (-1: none yet)
        self._list: list = []
        self._next = 0
        self.s_next = math.inf         # along distance of the next trigger on the active line
        self._a = (0.0, 0.0)
        self._u = (1.0, 0.0)
        self.pending: list[tuple] = []   # (exposure tick, trigger record) in tick order
        self.missed: list[int] = []

    def begin_line(self, line_index: int) -> None:
        """A new line: what the previous one did not fire is missed."""
        if line_index == self.line:
            return
        if self.line >= 0:
            self.missed.extend(idx for idx, _s, _p in self._list[self._next:])
        self.line = line_index
        self._list = self.per_line[line_index]
        self._next = 0
        self.s_next = self._list[0][1] if self._list else math.inf
        a, _b = self.plan.lines[line_index]
        self._a = (a[0], a[1])
        u = line_unit(self.plan, line_index)
        self._u = (u[0], u[1])

    def trigger(self, k: int, t: float, m) -> bool:
        """Fire the next trigger if the navigation solution ``m`` has passed it (tick ``k``, time ``t``)."""
        s_nav = (m.pos_n_m - self._a[0]) * self._u[0] + (m.pos_e_m - self._a[1]) * self._u[1]
        if s_nav < self.s_next:
            return False
        idx, _s_plan, p_plan = self._list[self._next]
        lag = self.lags[idx] if idx < len(self.lags) else self.config.trigger_lag_max_s
        n_lag = int(round(lag / self.dt_s))
        trig = (idx, self.line, p_plan, t, lag, s_nav,
                (m.pos_n_m, m.pos_e_m, m.pos_d_m), (m.roll_rad, m.pitch_rad, m.yaw_rad), self._u)
        self.pending.append((k + n_lag, trig))
        self._next += 1
        self.s_next = self._list[self._next][1] if self._next < len(self._list) else math.inf
        return True

    def expose(self, k: int, t: float, st: list) -> list[tuple[dict, ExposureRecord]]:
        """The exposures due at tick ``k``: (``Photo`` keyword arguments, record) from the TRUE
        state ``st`` (``sim.state.tolist()``) of this instant."""
        out = []
        while self.pending and self.pending[0][0] <= k:
            _, (idx, li, p_plan, t_trig, lag, s_nav, nav_pos, nav_att, u2) = self.pending.pop(0)
            euler = quat_to_euler(st[6], st[7], st[8], st[9])
            kw = dict(true_position_ned=(st[0], st[1], st[2]),
                      true_euler_rad=(float(euler[0]), float(euler[1]), float(euler[2])),
                      logged_position_ned=nav_pos, logged_euler_rad=nav_att,
                      body_rate_rad_s=(st[10], st[11], st[12]), time_s=t,
                      velocity_ned_m_s=(st[3], st[4], st[5]), line_index=li, index=idx)
            dn, de = st[0] - p_plan[0], st[1] - p_plan[1]
            out.append((kw, ExposureRecord(idx, li, tuple(p_plan), t_trig, t, t - t_trig, s_nav,
                                           dn * u2[0] + de * u2[1], -dn * u2[1] + de * u2[0])))
        return out

    def finish(self) -> list[int]:
        """The missed triggers (sorted): the rest of the active line and the lines never reached."""
        missed = list(self.missed)
        if self.line >= 0:
            missed.extend(idx for idx, _s, _p in self._list[self._next:])
        for li in range(self.line + 1, len(self.per_line)):
            missed.extend(idx for idx, _s, _p in self.per_line[li])
        return sorted(missed)
