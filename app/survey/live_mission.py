"""The survey plan flown by the built-in simulator's live loop, tick by tick.

``SimFlightLoop`` (app/live/flight.py) owns one ``LiveMission`` while a survey is flown and, while it
``steering``, flies every tick of its real-time loop with ``SimVehicle.tick`` given the mission's
hooks (``reference`` for the setpoint, ``recorder`` for the camera and the track; the tick driver of
app/control/tick_driver.py), then ``advance``.
What it flies is the batch survey's: ``build_trajectory`` (the path, the speed profile, the
run-ins and the turns of ``app/survey/mission.py``) and ``SurveyCamera`` (the distance trigger on
the navigation solution and the shutter lag), with two live additions (``with_approach`` /
``with_return``): the vehicle flies from where it hovers to the first run-in point and settles
there for ``APPROACH_SETTLE_S``, and with end action ``"return"`` flies back to where it started.

Everything here runs in the loop thread except ``status`` / ``photos`` / ``lines_summary`` /
``report`` (read by the API and the view: they copy what they read) and the quality report,
computed once in its own thread when the survey is done (``assess_survey``, the batch survey's
direct-georeferencing numbers, on the photos this flight took; the sfm pipeline is too slow for
the dashboard's process, which must keep the loop in real time).

Per line, over its photographed part (the TRUE position between its first and last trigger),
sampled every ``SAMPLE_EVERY`` ticks: tilt RMS (body z from straight down), body-rate RMS
(|ω|) and the cross-track error (RMS and max).
"""
from __future__ import annotations

import dataclasses
import logging
import math
import threading
from typing import Optional

import numpy as np

from app.control.firmware import Setpoint

from .camera import Photo
from .live_status import END_ACTIONS, MissionPhoto, MissionStatus
from .quality import tilt_deg
from .mission import (APPROACH_SETTLE_S, SurveyCamera, Trajectory, build_trajectory, planned_time_s,
                      with_approach, with_return)
from .segment_profile import segment_reference

log = logging.getLogger(__name__)

SAMPLE_EVERY = 10       # ticks between track samples / line statistics (100 Hz at 1 kHz)
TRACK_KEEP = 20000      # track samples kept for the view (200 s at 100 Hz; older ones thinned)


@dataclasses.dataclass
class _LineStats:
    n: int = 0
    tilt2: float = 0.0
    rate2: float = 0.0
    xt2: float = 0.0
    xt_max: float = 0.0
    photos: int = 0
    photos_comp: int = 0

    def to_api(self, line: int, state: str) -> dict:
        def rms(x: float) -> Optional[float]:
            return math.sqrt(x / self.n) if self.n else None
        t, r = rms(self.tilt2), rms(self.rate2)
        return {"line": line, "state": state, "photos": self.photos, "photos_compensated": self.photos_comp,
                "tilt_rms_deg": None if t is None else math.degrees(t),
                "body_rate_rms_deg_s": None if r is None else math.degrees(r),
                "cross_track_rms_m": rms(self.xt2), "cross_track_max_m": self.xt_max if self.n else None}


class LiveMission:
    """One live survey: ``config`` an ``app.survey.config.SurveyConfig``; ``start_ned`` / ``start_yaw_rad``
    where the vehicle is when it starts; ``terrain`` / ``check_points`` for the report and the
    footprints (``app.survey.config.survey_terrain``, ``triangulate.check_points``)."""

    def __init__(self, config, plan, end_action: str, start_ned: tuple[float, float, float], start_yaw_rad: float,
                 dt_s: float, terrain=None, check_points=None) -> None:
        if end_action not in END_ACTIONS:
            raise ValueError(f"end_action must be one of {', '.join(END_ACTIONS)}, got {end_action!r}")
        self.config, self.plan, self.end_action = config, plan, end_action
        self.terrain, self.check_points = terrain, check_points
        self.dt_s = dt_s
        self.mission_config = dataclasses.replace(config.mission(), motion_window_s=0.0)
        base = build_trajectory(plan, self.mission_config)
        traj = with_approach(base, start_ned, start_yaw_rad, plan.speed_m_s, self.mission_config.accel_m_s2,
                             APPROACH_SETTLE_S)
        #: approach, settle, lines, run-ins and turns: the plan's figure (``planned_time_s``)
        self.planned_time_s = planned_time_s(plan, self.mission_config, start_ned)
        # the mission ends once the last line's last exposure (a shutter lag after its trigger) is in
        self.survey_end_s = traj.end_s + self.mission_config.trigger_lag_max_s + 2.0 * dt_s
        self.survey_segments = len(traj.segments)
        self.path_length_m = sum(s.length_m for s in traj.segments)
        if end_action == "return":
            traj = with_return(traj, start_ned, plan.speed_m_s, self.mission_config.accel_m_s2)
        self.trajectory: Trajectory = traj
        self.start_ned = tuple(start_ned)
        self.camera = SurveyCamera(plan, self.mission_config, dt_s)
        self.state = "flying"
        self._cut = False
        self.k = 0
        self.line = 0
        self._si = -1
        self._seg: Optional[tuple] = None
        self._seg_t1_s = self.trajectory.start_s  # the active segment's end (the start before the first)
        self._done_len = 0.0              # path length of the segments already finished
        self._ref_s = 0.0                 # along the active segment
        self._distance_m = 0.0
        self._last_pos: Optional[tuple] = None
        self.photos: list[Photo] = []
        self.mission_photos: list[MissionPhoto] = []
        self.photo_compensation: list[bool] = []
        self.missed_triggers: list[int] = []
        self._stats = [_LineStats() for _ in plan.lines]
        self._line_geo = []
        for (a, b) in plan.lines:
            L = math.hypot(b[0] - a[0], b[1] - a[1])
            u = ((b[0] - a[0]) / L, (b[1] - a[1]) / L) if L > 0 else (1.0, 0.0)
            self._line_geo.append((a, u, L))
        # track for the view: (t, n, e, d, compensation), every SAMPLE_EVERY ticks
        self.track: list[tuple[float, float, float, float, bool]] = []
        self._report: Optional[dict] = None
        self._report_error: Optional[str] = None
        self._report_thread: Optional[threading.Thread] = None

    # -- the loop thread -------------------------------------------------------------------
    @property
    def steering(self) -> bool:
        """Whether the mission still moves the setpoint (flying, or returning after the survey)."""
        if self.state == "flying":
            return True
        return (self.state == "done" and self.end_action == "return" and not self._cut
                and self.k * self.dt_s < self.trajectory.end_s)

    def reference(self) -> Setpoint:
        """The setpoint of this tick from the trajectory (the tick driver's reference hook)."""
        t = self.k * self.dt_s
        segs = self.trajectory.segments
        if t >= self._seg_t1_s and self._si + 1 < len(segs):  # the batch loops' rule (mission.fly_mission)
            self._next_segment(t)
        g = self._seg  # the active segment's numbers (t0, T, L, a, v_peak, t_acc, p0, u, yaw0, dyaw)
        if g is None:
            traj = self.trajectory
            return Setpoint("position", traj.start_ned, (0.0, 0.0, 0.0), traj.start_yaw_rad)
        t0, T, L, a, vp, ta, p0, u, yaw0, dyaw = g
        pn, pe, pd, vn, ve, vd, yaw, self._ref_s = segment_reference(t - t0, T, L, a, vp, ta, p0[0], p0[1], p0[2],
                                                                     u[0], u[1], u[2], yaw0, dyaw)
        return Setpoint("position", (pn, pe, pd), (vn, ve, vd), yaw)

    def recorder(self, vehicle):
        """The tick driver's recorder hook for ``vehicle``: the camera trigger on the measurement, the
        exposures due and the track sample, from the true state of the measured instant."""
        sim, fc = vehicle.sim, vehicle.fc

        def record(m) -> None:
            t = self.k * self.dt_s
            cam = self.camera
            if self.state == "flying":
                if cam.s_next != math.inf:
                    cam.trigger(self.k, t, m)
                if cam.pending and cam.pending[0][0] <= self.k:
                    comp = bool(fc.compensation)
                    for kw, _rec in cam.expose(self.k, t, sim.state.tolist()):
                        self._add_photo(Photo(**kw), comp)
            if self.k % SAMPLE_EVERY == 0:
                self._sample(sim.state.tolist(), bool(fc.compensation), t, self._si)
        return record

    def advance(self) -> None:
        """After the tick: the mission clock, and the end of the survey once its last exposure is in."""
        self.k += 1
        if self.state == "flying" and self.k * self.dt_s >= self.survey_end_s:
            self._finish()

    def tick(self, vehicle, override=None) -> None:
        """One tick of the live loop flown by this mission (``override``: the tick driver's)."""
        vehicle.tick(self.reference, override, self.recorder(vehicle))
        self.advance()

    def _next_segment(self, t: float) -> None:
        """Advance to the segment active at ``t`` (its numbers cached for ``segment_reference``: the
        loop has ~1 ms per tick)."""
        segs = self.trajectory.segments
        while self._si + 1 < len(segs) and t >= segs[self._si + 1].t0_s:
            self._si += 1
            if self._si > 0:
                self._done_len += segs[self._si - 1].length_m
            seg = segs[self._si]
            if seg.kind == "line" and self.state == "flying":
                self.camera.begin_line(seg.line_index)
                self.line = seg.line_index + 1
        seg = segs[self._si]
        self._seg_t1_s = seg.t1_s
        self._seg = (seg.t0_s, seg.duration_s, seg.length_m, seg.accel_m_s2, seg.v_peak_m_s, seg.t_acc_s,
                     seg.start_ned, seg.unit_ned, seg.yaw0_rad, seg.dyaw_rad)

    def _add_photo(self, ph: Photo, comp: bool) -> None:
        tilt = tilt_deg(ph.true_pose, self.plan.camera)
        w = ph.body_rate_rad_s
        rot = math.degrees(math.sqrt(w[0] ** 2 + w[1] ** 2 + w[2] ** 2) * self.plan.camera.exposure_s)
        self.photos.append(ph)
        self.photo_compensation.append(comp)
        st = self._stats[ph.line_index]
        st.photos += 1
        st.photos_comp += int(comp)
        self.mission_photos.append(MissionPhoto(
            index=len(self.mission_photos), line=ph.line_index + 1, t_s=ph.time_s,
            position_ned_m=tuple(float(x) for x in ph.true_position_ned),
            attitude_rad=tuple(float(x) for x in ph.true_euler_rad), tilt_deg=tilt, rotation_deg=rot,
            compensation=comp))

    def _sample(self, st: list, comp: bool, t: float, si: int) -> None:
        n, e, d = st[0], st[1], st[2]
        if self._last_pos is not None:
            p = self._last_pos
            self._distance_m += math.sqrt((n - p[0]) ** 2 + (e - p[1]) ** 2 + (d - p[2]) ** 2)
        self._last_pos = (n, e, d)
        self.track.append((t, n, e, d, comp))
        if len(self.track) > TRACK_KEEP:
            self.track = self.track[::2]
        if self.state != "flying" or si < 0:
            return
        seg = self.trajectory.segments[si]
        if seg.kind != "line":
            return
        a, u, L = self._line_geo[seg.line_index]
        along = (n - a[0]) * u[0] + (e - a[1]) * u[1]
        if not 0.0 <= along <= L:
            return
        cross = -(n - a[0]) * u[1] + (e - a[1]) * u[0]
        qx, qy = st[7], st[8]
        tilt = math.acos(max(-1.0, min(1.0, 1.0 - 2.0 * (qx * qx + qy * qy))))
        s = self._stats[seg.line_index]
        s.n += 1
        s.tilt2 += tilt * tilt
        s.rate2 += st[10] ** 2 + st[11] ** 2 + st[12] ** 2
        s.xt2 += cross * cross
        s.xt_max = max(s.xt_max, abs(cross))

    def _finish(self) -> None:
        self.state = "done"
        self.missed_triggers = self.camera.finish()
        self._report_thread = threading.Thread(target=self._compute_report, name="gustguard-mission-report",
                                               daemon=True)
        self._report_thread.start()

    def abort(self, vehicle) -> None:
        """Hold where it is (the navigation position and heading of now)."""
        if self.state not in ("flying", "done"):
            return
        m = vehicle.measurement
        vehicle.fc.setpoint = Setpoint("position", (m.pos_n_m, m.pos_e_m, m.pos_d_m), (0.0, 0.0, 0.0), m.yaw_rad)
        if self.state == "flying":
            self.missed_triggers = self.camera.finish()
        self.state = "aborted"

    def ended_by_reset(self) -> None:
        """The simulator was reset: the vehicle is back at home; the survey flies no more."""
        if self.state == "flying":
            self.missed_triggers = self.camera.finish()
            self.state = "aborted"
        self._cut = True  # no return leg either

    # -- readers (any thread) ------------------------------------------------------------
    def status(self) -> MissionStatus:
        t = self.k * self.dt_s
        flying = self.state == "flying"
        progress = 1.0 if self.state == "done" else min(1.0, (self._done_len + self._ref_s) / self.path_length_m) \
            if self.path_length_m > 0 else 0.0
        return MissionStatus(state=self.state, line=self.line, lines=self.plan.line_count,
                             photos_taken=len(self.mission_photos), photos_planned=self.plan.photo_count,
                             eta_s=max(0.0, self.survey_end_s - t) if flying else None,
                             progress=max(0.0, progress), distance_flown_m=self._distance_m,
                             end_action=self.end_action)

    def elapsed_s(self) -> float:
        return self.k * self.dt_s

    def lines_summary(self) -> list[dict]:
        out = []
        for i, s in enumerate(self._stats):
            line = i + 1
            state = ("done" if line < self.line or self.state == "done" else
                     "flying" if line == self.line and self.state == "flying" else
                     "cut short" if line == self.line else "planned")
            out.append(dataclasses.replace(s).to_api(line, state))
        return out

    def photos_since(self, since_index: int = 0) -> list[MissionPhoto]:
        return list(self.mission_photos[max(0, int(since_index)):])

    def report(self) -> Optional[dict]:
        """The quality report once the survey is done (None before, or while it is computed)."""
        if self._report_error is not None:
            return {"error": self._report_error}
        return self._report

    def wait_report(self, timeout_s: float) -> Optional[dict]:
        th = self._report_thread
        if th is not None:
            th.join(timeout_s)
        return self.report()

    def _compute_report(self) -> None:
        try:
            self._report = quality_report(self)
        except Exception as exc:  # never take anything down; say what went wrong
            log.exception("mission report failed")
            self._report_error = f"the quality report could not be computed: {exc}"


def quality_report(mission: LiveMission) -> dict:
    """The batch survey's photo-quality and DEM numbers (``assess_survey``, direct georeferencing)
    on the photos this flight took, plus the flight's own: photos, missed triggers, cross-track
    error over the photographed lines, body-rate RMS at the exposures, how many photos were
    taken with compensation on."""
    from .quality import assess_survey
    photos = list(mission.photos)
    config, plan = mission.config, mission.plan
    comp = list(mission.photo_compensation)
    out: dict = {"pipeline": "direct", "photos": len(photos), "photos_planned": plan.photo_count,
                 "missed_triggers": len(mission.missed_triggers), "photos_compensated": int(sum(comp)),
                 "compensation": "on" if comp and all(comp) else "off" if not any(comp) else "mixed"}
    if photos and mission.terrain is not None and mission.check_points is not None:
        q = assess_survey(photos, mission.terrain, plan.camera, mission.check_points, seed=config.seed,
                          noise=config.pixel_noise())
        out.update(q.run_fields())
        out["blur_translational_px_p95"] = q.blur_translational_px_p95
        out["check_points"] = int(len(mission.check_points))
        out["photo_tilt_max_deg"] = float(max(pq.tilt_deg for pq in q.per_photo))
    if photos:
        w = np.degrees(np.array([p.body_rate_rad_s for p in photos]))
        out["body_rate_rms_deg_s"] = {a: float(np.sqrt(np.mean(w[:, i] ** 2))) for i, a in enumerate("pqr")}
    stats = [s for s in mission._stats if s.n]
    n = sum(s.n for s in stats)
    out["cross_track_rms_m"] = math.sqrt(sum(s.xt2 for s in stats) / n) if n else None
    out["cross_track_max_m"] = max((s.xt_max for s in stats), default=None)
    return out
