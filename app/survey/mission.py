"""Flying a survey plan on the simulator: line following, camera triggers, photo records.

The mission
-----------
``build_trajectory(plan, config)`` turns a ``SurveyPlan`` into a time-parameterised
reference that the position controller tracks (``Setpoint(mode="position")`` with the
moving position, its velocity as feed-forward, and the yaw):

* **Line segments.**  Each planned line is extended by a run-in before its first
  trigger and a run-out after its last one, both ``run_in_m = speed²/(2·accel) +
  speed·run_in_s`` long: the reference accelerates from rest at ``accel_m_s2``, holds the
  survey speed for ``run_in_s`` before the first trigger (so the position loop has
  settled on the moving reference), flies the line, and brakes to rest after the run-out.
  The yaw is along the line.
* **Transits.**  From the run-out end of one line to the run-in start of the next, a
  straight rest-to-rest move at the survey speed (same trapezoidal profile).  The yaw turns
  from one line's heading to the next one's during the transit, in proportion to the
  distance covered, turning towards the next line (right turn when the next line lies to
  the right).  Multirotor survey modes stop at the turns like this; photos are never
  triggered in the turnarounds.
* **Start.**  The simulator starts in the air at the first run-in point, at the plan's
  altitude (``d = -altitude_m``, above home as the planner flies), and hovers for
  ``settle_s`` so the integrators and the observer have settled in the wind.  Take-off and
  the transit from home are not flown.

The camera trigger and what a photo records: ``app/survey/camera_trigger.py`` (``SurveyCamera``).

The flight runs in one compiled loop (``app/survey/mission_loop.py``) when it can, else tick by
tick through ``SimVehicle.tick`` with the reference and the camera as its hooks
(``app/survey/mission_ticks.py``): measure → trigger/exposure bookkeeping → ``fc.update`` →
``sim.step``, the true state of the measured instant at hand in the recorder hook.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from app.control.firmware import Setpoint
from app.vehicles.sim_vehicle import SimVehicle

from .camera import Photo
from .camera_trigger import ExposureRecord, SurveyCamera, line_unit
from .mission_loop import TRACK_COLUMNS
from .mission_ticks import PerTickMission
from .planner import SurveyPlan
from .segment_profile import segment_reference, trapezoid

__all__ = ["MissionConfig", "Segment", "Trajectory", "build_trajectory", "ExposureRecord",
           "MissionResult", "fly_mission", "SurveyCamera", "TRACK_COLUMNS", "start_position_ned"]

TWO_PI = 2.0 * math.pi

# TRACK_COLUMNS (imported above): the columns of ``MissionResult.track`` (one row per track sample), the
# names of the compiled loop's TRACK table (app/survey/mission_loop.py), by which both loops write a row


def _check(name: str, value: float, lo: float, hi: float = math.inf, lo_open: bool = False) -> float:
    v = float(value)
    if not math.isfinite(v) or v < lo or v > hi or (lo_open and v <= lo):
        rng = f"> {lo:g}" if lo_open else f">= {lo:g}"
        if math.isfinite(hi):
            rng += f" and <= {hi:g}"
        raise ValueError(f"{name} must be {rng}, got {value!r}")
    return v


@dataclass(frozen=True)
class MissionConfig:
    """How the plan is flown and photographed (see the module docstring)."""

    accel_m_s2: float = 1.0           # reference acceleration/braking, m/s²
    run_in_s: float = 4.0             # time at survey speed before the first / after the last trigger
    settle_s: float = 5.0             # hover at the first run-in point before the first line
    trigger_lag_min_s: float = 0.010  # shutter lag: exposure after the logged trigger, uniform in [min, max]
    trigger_lag_max_s: float = 0.020
    track_hz: float = 10.0            # rate of the recorded track (path for display and metrics)
    seed: int = 0                     # seeds the shutter-lag draws
    #: TRUE state recorded every tick for this long from each exposure on (``Photo.motion``,
    #: for the rolling shutter); 0 = not recorded
    motion_window_s: float = 0.0
    #: the gimbal's roll/pitch stabilisation bandwidth: its residual tilt e obeys
    #: ė = (p, q) − 2π·f·e, integrated every tick and recorded with the motion
    gimbal_bandwidth_hz: float = 10.0

    def __post_init__(self) -> None:
        _check("motion_window_s", self.motion_window_s, 0.0, 1.0)
        _check("gimbal_bandwidth_hz", self.gimbal_bandwidth_hz, 0.0, 1000.0, lo_open=True)
        _check("accel_m_s2", self.accel_m_s2, 0.0, 10.0, lo_open=True)
        _check("run_in_s", self.run_in_s, 0.0, 60.0)
        _check("settle_s", self.settle_s, 0.0, 600.0)
        _check("trigger_lag_min_s", self.trigger_lag_min_s, 0.0, 1.0)
        _check("trigger_lag_max_s", self.trigger_lag_max_s, 0.0, 1.0)
        if self.trigger_lag_max_s < self.trigger_lag_min_s:
            raise ValueError(f"trigger lag: max ({self.trigger_lag_max_s:g} s) must be >= min "
                             f"({self.trigger_lag_min_s:g} s)")
        _check("track_hz", self.track_hz, 0.0, 1000.0, lo_open=True)
        if isinstance(self.seed, bool) or int(self.seed) != self.seed or self.seed < 0:
            raise ValueError(f"seed must be an integer >= 0, got {self.seed!r}")


# --- the reference trajectory --------------------------------------------------------

@dataclass(frozen=True)
class Segment:
    """A straight rest-to-rest move with a trapezoidal (or triangular) speed profile.

    ``kind`` is ``"line"`` (a survey line with its run-in/run-out; ``line_index`` >= 0) or
    ``"transit"`` (``line_index`` = the line it leaves).  The yaw goes from ``yaw0_rad`` to
    ``yaw0_rad + dyaw_rad`` in proportion to the distance covered.
    """

    kind: str
    line_index: int
    t0_s: float
    start_ned: tuple[float, float, float]
    unit_ned: tuple[float, float, float]
    length_m: float
    v_peak_m_s: float
    accel_m_s2: float
    yaw0_rad: float
    dyaw_rad: float

    @property
    def t_acc_s(self) -> float:
        return self.v_peak_m_s / self.accel_m_s2

    @property
    def duration_s(self) -> float:
        if self.length_m <= 0.0:
            return 0.0
        d_acc = self.v_peak_m_s * self.t_acc_s        # accelerating + braking distance
        return 2.0 * self.t_acc_s + (self.length_m - d_acc) / self.v_peak_m_s

    @property
    def t1_s(self) -> float:
        return self.t0_s + self.duration_s

    @property
    def end_ned(self) -> tuple[float, float, float]:
        return tuple(self.start_ned[i] + self.length_m * self.unit_ned[i] for i in range(3))

    def reference(self, t_s: float) -> tuple[float, float, float, float, float, float, float, float]:
        """``segment_profile.segment_reference`` at mission time ``t_s``: (position N, E, D, velocity
        N, E, D, yaw, distance along the segment)."""
        p0, u = self.start_ned, self.unit_ned
        return segment_reference(t_s - self.t0_s, self.duration_s, self.length_m, self.accel_m_s2, self.v_peak_m_s,
                                 self.t_acc_s, p0[0], p0[1], p0[2], u[0], u[1], u[2], self.yaw0_rad, self.dyaw_rad)

    def profile(self, t_s: float) -> tuple[float, float]:
        """(distance along the segment, speed) at mission time ``t_s`` (clamped to the segment)."""
        return trapezoid(t_s - self.t0_s, self.duration_s, self.length_m, self.accel_m_s2, self.v_peak_m_s,
                         self.t_acc_s)

    def setpoint(self, t_s: float) -> tuple[tuple[float, float, float], tuple[float, float, float], float]:
        """(position NED, velocity NED, yaw) of the reference at ``t_s``."""
        pn, pe, pd, vn, ve, vd, yaw, _s = self.reference(t_s)
        return ((pn, pe, pd), (vn, ve, vd), yaw)


def _wrap(a: float) -> float:
    return (a + math.pi) % TWO_PI - math.pi


def _segment(kind: str, line: int, t0: float, a: tuple, b: tuple, speed: float, accel: float,
             yaw0: float, dyaw: float) -> Segment:
    d = (b[0] - a[0], b[1] - a[1], b[2] - a[2])
    length = math.sqrt(d[0] ** 2 + d[1] ** 2 + d[2] ** 2)
    u = (d[0] / length, d[1] / length, d[2] / length) if length > 0 else (1.0, 0.0, 0.0)
    # a short move never reaches the survey speed: triangular profile
    v_peak = min(speed, math.sqrt(accel * length)) if length > 0 else speed
    return Segment(kind, line, t0, tuple(a), u, length, max(v_peak, 1e-9), accel, yaw0, dyaw)


@dataclass(frozen=True)
class Trajectory:
    """The reference for a whole plan: segments back to back, starting at ``start_s``."""

    segments: tuple[Segment, ...]
    start_s: float
    start_ned: tuple[float, float, float]
    start_yaw_rad: float
    run_in_m: float

    @property
    def end_s(self) -> float:
        return self.segments[-1].t1_s if self.segments else self.start_s

    def segment_index(self, t_s: float) -> int:
        """Index of the segment active at ``t_s`` (-1 before the start; the last one after the end)."""
        if t_s < self.start_s:
            return -1
        for i, seg in enumerate(self.segments):
            if t_s < seg.t1_s:
                return i
        return len(self.segments) - 1

    def setpoint(self, t_s: float):
        """(position NED, velocity NED, yaw) at mission time ``t_s``."""
        i = self.segment_index(t_s)
        if i < 0:
            return (self.start_ned, (0.0, 0.0, 0.0), self.start_yaw_rad)
        return self.segments[i].setpoint(t_s)


def build_trajectory(plan: SurveyPlan, config: MissionConfig | None = None) -> Trajectory:
    """The reference trajectory for ``plan`` (see the module docstring)."""
    config = config or MissionConfig()
    if not plan.lines:
        raise ValueError("the survey plan has no lines")
    speed, accel = plan.speed_m_s, config.accel_m_s2
    run_in = speed * speed / (2.0 * accel) + speed * config.run_in_s
    ext = []
    for k, (a, b) in enumerate(plan.lines):
        u = line_unit(plan, k)
        ext.append((tuple(a[i] - run_in * u[i] for i in range(3)),
                    tuple(b[i] + run_in * u[i] for i in range(3))))
    segs: list[Segment] = []
    t = config.settle_s
    for k, (a, b) in enumerate(ext):
        yaw = plan.line_yaws_rad[k]
        seg = _segment("line", k, t, a, b, speed, accel, yaw, 0.0)
        segs.append(seg)
        t = seg.t1_s
        if k + 1 < len(ext):
            nxt = ext[k + 1][0]
            u = seg.unit_ned
            dn, de = nxt[0] - b[0], nxt[1] - b[1]
            dyaw = _wrap(plan.line_yaws_rad[k + 1] - yaw)
            if abs(abs(dyaw) - math.pi) < 1e-9:       # a U-turn: turn towards the next line
                right = u[0] * de - u[1] * dn >= 0.0  # NED: + is clockwise seen from above
                dyaw = math.pi if right else -math.pi
            tr = _segment("transit", k, t, b, nxt, speed, accel, yaw, dyaw)
            segs.append(tr)
            t = tr.t1_s
    return Trajectory(tuple(segs), config.settle_s, ext[0][0], plan.line_yaws_rad[0], run_in)


def start_position_ned(plan: SurveyPlan, config: MissionConfig | None = None) -> tuple[float, float, float]:
    """Where the simulator should start: the first line's run-in point, at altitude."""
    return build_trajectory(plan, config).start_ned


# --- flying it -----------------------------------------------------------------------

@dataclass
class MissionResult:
    """What ``fly_mission`` flew and photographed."""

    photos: list[Photo]
    exposures: list[ExposureRecord]
    missed_triggers: list[int]
    track: np.ndarray              # (K, len(TRACK_COLUMNS)) at config.track_hz
    trajectory: Trajectory
    sim_seconds: float
    wall_seconds: float
    ticks: int
    rate_hz: float
    alerts: list[str] = field(default_factory=list)

    def track_column(self, name: str) -> np.ndarray:
        return self.track[:, TRACK_COLUMNS.index(name)]

    def line_tracking(self, plan: SurveyPlan) -> dict:
        """Cross-track error (TRUE position vs the planned line) over the photographed part
        of every line (from its first to its last trigger), from the track samples."""
        seg = self.track_column("segment").astype(int)
        n, e = self.track_column("true_n_m"), self.track_column("true_e_m")
        d = self.track_column("true_d_m")
        xt, alt = [], []
        for i, s in enumerate(self.trajectory.segments):
            if s.kind != "line":
                continue
            sel = seg == i
            a, b = plan.lines[s.line_index]
            u = s.unit_ned
            L = math.hypot(b[0] - a[0], b[1] - a[1])
            along = (n[sel] - a[0]) * u[0] + (e[sel] - a[1]) * u[1]
            cross = -(n[sel] - a[0]) * u[1] + (e[sel] - a[1]) * u[0]
            on = (along >= 0.0) & (along <= L)
            xt.append(cross[on])
            alt.append(d[sel][on] - a[2])
        xt = np.concatenate(xt) if xt else np.zeros(0)
        alt = np.concatenate(alt) if alt else np.zeros(0)
        if xt.size == 0:
            return {"cross_track_rms_m": None, "cross_track_max_m": None, "altitude_rms_m": None}
        return {"cross_track_rms_m": float(np.sqrt(np.mean(xt * xt))),
                "cross_track_max_m": float(np.max(np.abs(xt))),
                "altitude_rms_m": float(np.sqrt(np.mean(alt * alt)))}


def fly_mission(plan: SurveyPlan, vehicle: SimVehicle, config: MissionConfig | None = None,
                trajectory: Trajectory | None = None, per_tick: bool = False) -> MissionResult:
    """Fly ``plan`` with ``vehicle`` (a fresh ``SimVehicle`` started at
    ``start_position_ned(plan, config)``) and photograph it; see the module docstring. The flight
    runs in one compiled loop unless the plant or wind needs this per-tick loop (``per_tick``
    forces it: the same result, slower)."""
    config = config or MissionConfig()
    traj = trajectory or build_trajectory(plan, config)
    fc = vehicle.fc
    dt = vehicle.dt_s
    rate = 1.0 / dt
    cam = SurveyCamera(plan, config, dt)
    if not per_tick:  # the same flight in one compiled loop (app/survey/mission_loop.py) when it can
        from app.survey.mission_loop import fly_compiled

        fc.setpoint = Setpoint(mode="position", position_ned_m=tuple(traj.start_ned),
                               velocity_ned_m_s=(0.0, 0.0, 0.0), yaw_rad=traj.start_yaw_rad)
        flown = fly_compiled(plan.lines, [line_unit(plan, k) for k in range(len(plan.lines))], vehicle, config,
                             traj, cam.per_line, cam.lags)
        if flown is not None:
            return MissionResult(flown.photos, [ExposureRecord(*fields) for fields in flown.exposures], flown.missed,
                                 flown.track, traj, flown.ticks * dt, flown.wall_s, flown.ticks, rate,
                                 vehicle.alert_texts())

    f = PerTickMission(vehicle, config, traj, cam, len(TRACK_COLUMNS)).fly()
    return MissionResult(f.photos, f.exposures, cam.finish(), f.track[:f.n_track].copy(), traj,
                         f.n_ticks * dt, f.wall_s, f.n_ticks, rate, vehicle.alert_texts())


# --- the live survey's additions: flying to the start from where the vehicle is, and back ----------

def _shifted(seg: Segment, dt_s: float) -> Segment:
    return Segment(seg.kind, seg.line_index, seg.t0_s + dt_s, seg.start_ned, seg.unit_ned, seg.length_m,
                   seg.v_peak_m_s, seg.accel_m_s2, seg.yaw0_rad, seg.dyaw_rad)


def with_approach(traj: Trajectory, from_ned: tuple[float, float, float], from_yaw_rad: float,
                  speed_m_s: float, accel_m_s2: float, settle_s: float) -> Trajectory:
    """``traj`` flown from where a vehicle already is: a straight rest-to-rest move (``"transit"``,
    ``line_index`` -1) from ``from_ned`` to the first run-in point, turning to the first line's
    heading, then a hover of ``settle_s`` there before the first line (instead of the batch
    mission's start in the air at the run-in point)."""
    app = _segment("transit", -1, 0.0, tuple(from_ned), traj.start_ned, speed_m_s, accel_m_s2, from_yaw_rad,
                   _wrap(traj.start_yaw_rad - from_yaw_rad))
    shift = app.t1_s + settle_s - traj.start_s
    return Trajectory((app,) + tuple(_shifted(s, shift) for s in traj.segments), 0.0, tuple(from_ned),
                      from_yaw_rad, traj.run_in_m)


#: hover at the first run-in point, after the approach, before the first line (the live survey)
APPROACH_SETTLE_S = 3.0


def planned_time_s(plan: SurveyPlan, config: MissionConfig, from_ned: tuple[float, float, float]) -> float:
    """Seconds the live survey of ``plan`` takes from ``from_ned`` to the end of its last line: the
    approach (climb and move to the first run-in point, rest to rest), the ``APPROACH_SETTLE_S``
    hover, then every line with its run-in and run-out and the turns between lines, at the plan's
    speed and ``config.accel_m_s2`` (``with_approach(build_trajectory(...)).end_s``; the approach's
    duration does not depend on the starting heading). The plan card, ``gustguard survey`` and the
    live survey all report this figure."""
    traj = with_approach(build_trajectory(plan, config), from_ned, 0.0, plan.speed_m_s, config.accel_m_s2,
                         APPROACH_SETTLE_S)
    return traj.end_s


def with_return(traj: Trajectory, to_ned: tuple[float, float, float], speed_m_s: float,
                accel_m_s2: float) -> Trajectory:
    """``traj`` followed by a straight move from its end back to ``to_ned`` (``"transit"``, the
    last line's index), keeping the last heading."""
    last = traj.segments[-1]
    yaw = _wrap(last.yaw0_rad + last.dyaw_rad)
    back = _segment("transit", last.line_index, traj.end_s, last.end_ned, tuple(to_ned), speed_m_s, accel_m_s2,
                    yaw, 0.0)
    return Trajectory(traj.segments + (back,), traj.start_s, traj.start_ned, traj.start_yaw_rad, traj.run_in_m)
