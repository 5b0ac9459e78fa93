"""``fly_mission``'s flight tick by tick from Python: the tick driver (app/control/tick_driver.py)
with the survey's reference and camera as its hooks.

For what the compiled loop (app/survey/mission_loop.py) cannot fly (a sensor delay, a wind model it
does not know), and as the reference it is held to (tests/survey/test_mission_loop.py). Each tick:
``reference`` advances the active segment (the camera's line with it) and gives the setpoint of
``segment_profile.segment_reference``; ``record`` fires the distance trigger on the navigation
solution, takes the exposures due from the TRUE state of the measured instant, integrates the
gimbal's residual tilt, fills the motion windows and samples the track; then the controller and
the physics step.
"""
from __future__ import annotations

import math
import time

import numpy as np
from sim.rigid_body import B_PD, B_PE, B_PN, B_QW, B_QX, B_QY, B_QZ, B_WX, B_WY, B_WZ, quat_to_euler

from app.control.firmware import Setpoint

from . import mission_loop as tk
from .camera import Photo
from .segment_profile import segment_reference


class PerTickMission:
    """One survey flight of ``vehicle`` along ``traj`` with the camera ``cam`` (mission.SurveyCamera)."""

    def __init__(self, vehicle, config, traj, cam, track_columns: int) -> None:
        self.vehicle, self.config, self.traj, self.cam = vehicle, config, traj, cam
        dt = self.dt = vehicle.dt_s
        rate = 1.0 / dt
        end_s = traj.end_s + config.trigger_lag_max_s + config.motion_window_s + 2.0 * dt
        self.n_ticks = int(math.ceil(end_s * rate - 1e-9))
        self.track_every = max(1, int(round(rate / config.track_hz)))
        self.track = np.empty((self.n_ticks // self.track_every + 2, track_columns))
        self.n_track = 0
        self.photos: list[Photo] = []
        self.exposures: list = []
        self.k = 0
        self.si = -1  # the active segment (-1: before the first)
        self.seg_t1 = traj.start_s
        self.seg = None
        # motion windows of exposures being recorded: [photo kwargs, samples, last tick]
        self.n_window = int(math.ceil(config.motion_window_s * rate - 1e-9)) if config.motion_window_s > 0 else -1
        self.recording: list[list] = []
        self.g_roll = self.g_pitch = 0.0
        self.g_decay = math.exp(-2.0 * math.pi * config.gimbal_bandwidth_hz * dt)
        self.g_gain = (1.0 - self.g_decay) / (2.0 * math.pi * config.gimbal_bandwidth_hz)
        self.wall_s = 0.0

    def fly(self) -> "PerTickMission":
        traj, v = self.traj, self.vehicle
        v.fc.setpoint = Setpoint(mode="position", position_ned_m=tuple(traj.start_ned),
                                 velocity_ned_m_s=(0.0, 0.0, 0.0), yaw_rad=traj.start_yaw_rad)
        tick, reference, record = v.tick, self.reference, self.record
        wall0 = time.perf_counter()
        for k in range(self.n_ticks):
            self.k = k
            tick(reference, None, record)
        self.wall_s = time.perf_counter() - wall0
        for kw, rows, _ in self.recording:  # windows cut short by the end of the flight
            self.photos.append(Photo(**kw, motion=np.array(rows)))
        self.recording = []
        return self

    def reference(self):
        """The tick driver's reference hook: the setpoint on the active segment (None before the first)."""
        t = self.k * self.dt
        segs = self.traj.segments
        if t >= self.seg_t1 and self.si + 1 < len(segs):
            while self.si + 1 < len(segs) and t >= segs[self.si + 1].t0_s:
                self.si += 1
            seg = self.seg = segs[self.si]
            self.seg_t1 = seg.t1_s
            self._g = (seg.duration_s, seg.length_m, seg.accel_m_s2, seg.v_peak_m_s, seg.t_acc_s,
                       *seg.start_ned, *seg.unit_ned, seg.yaw0_rad, seg.dyaw_rad, seg.t0_s)
            if seg.kind == "line":
                self.cam.begin_line(seg.line_index)
        if self.seg is None:
            return None
        T, L, a, vp, ta, p0n, p0e, p0d, un, ue, ud, yaw0, dyaw, t0 = self._g
        pn, pe, pd, vn, ve, vd, yaw, _s = segment_reference(t - t0, T, L, a, vp, ta, p0n, p0e, p0d, un, ue, ud,
                                                            yaw0, dyaw)
        return Setpoint("position", (pn, pe, pd), (vn, ve, vd), yaw)

    def record(self, m) -> None:
        """The tick driver's recorder hook: trigger, exposures, gimbal, motion windows, track."""
        k, t, cam = self.k, self.k * self.dt, self.cam
        sim = self.vehicle.sim
        state = sim.state
        if cam.s_next != math.inf:
            cam.trigger(k, t, m)
        if cam.pending and cam.pending[0][0] <= k:
            for kw, rec in cam.expose(k, t, state.tolist()):
                if self.n_window >= 0:
                    self.recording.append([kw, [], k + self.n_window])
                else:
                    self.photos.append(Photo(**kw))
                self.exposures.append(rec)
        if self.n_window >= 0:
            self.g_roll = self.g_decay * self.g_roll + self.g_gain * state[10]
            self.g_pitch = self.g_decay * self.g_pitch + self.g_gain * state[11]
            recording = self.recording
            if recording:
                st = state.tolist()
                row = (t, st[0], st[1], st[2], st[6], st[7], st[8], st[9], st[10], st[11], st[12],
                       self.g_roll, self.g_pitch)
                for rec in recording:
                    rec[1].append(row)
                while recording and recording[0][2] <= k:
                    kw, rows, _ = recording.pop(0)
                    self.photos.append(Photo(**kw, motion=np.array(rows)))
        if k % self.track_every == 0:
            st = state.tolist()
            euler = quat_to_euler(st[B_QW], st[B_QX], st[B_QY], st[B_QZ])
            w = sim.wind_ned_m_s
            spp = self.vehicle.fc.setpoint.position_ned_m
            row = self.track[self.n_track]  # by the compiled loop's TRACK names
            row[tk.TK_T_S] = t
            row[tk.TK_TRUE_N_M], row[tk.TK_TRUE_E_M], row[tk.TK_TRUE_D_M] = st[B_PN], st[B_PE], st[B_PD]
            row[tk.TK_NAV_N_M], row[tk.TK_NAV_E_M], row[tk.TK_NAV_D_M] = m.pos_n_m, m.pos_e_m, m.pos_d_m
            row[tk.TK_ROLL_RAD], row[tk.TK_PITCH_RAD], row[tk.TK_YAW_RAD] = euler
            row[tk.TK_P_RAD_S], row[tk.TK_Q_RAD_S], row[tk.TK_R_RAD_S] = st[B_WX], st[B_WY], st[B_WZ]
            row[tk.TK_WIND_N_M_S], row[tk.TK_WIND_E_M_S], row[tk.TK_WIND_D_M_S] = w[0], w[1], w[2]
            row[tk.TK_SP_N_M], row[tk.TK_SP_E_M], row[tk.TK_SP_D_M] = spp
            row[tk.TK_SEGMENT] = self.si
            self.n_track += 1
