"""A whole survey flight in one compiled loop: the reference trajectory, the camera triggers on the
navigation solution, the exposures with their shutter lag, the gimbal and motion windows, the
track, the firmware's tick and the physics, at the simulator's rate (1 kHz).

The per-tick loop of ``app.survey.mission.fly_mission`` step for step (the reference from
``app.survey.segment_profile``, as there), on the same kernels as
``app.headless.hover_loop`` (sensors, rigid body, ``app.control.kernels.tick``), with the wind and the
noise drawn beforehand; the Photos, the exposure records and the missed triggers are built in Python
from what the loop records (``CompiledMission``, which ``fly_mission`` makes its result of: this
module does not import ``mission``). ``fly_compiled`` returns None when the plant or the wind needs
the per-tick loop (sensor delay, a wind model the loop does not know).

Every array the loop reads or writes is addressed by name: the body state and the measurement by
``sim``'s and the controller's tables, its own rows (segments, lines, trigger and exposure records,
motion and track rows, the counts it returns) by the tables below (``sim.slots.Layout``); the track's
and Photo.motion's column names come from the same tables (``TRACK_COLUMNS``, ``PHOTO_MOTION_COLUMNS``).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from numba import njit
from sim import rigid_body as rb
from sim.kernel import kernel
from sim.rigid_body import (B_PD, B_PE, B_PN, B_QW, B_QX, B_QY, B_QZ, B_VD, B_VE, B_VN, B_WX, B_WY, B_WZ, N_MOTORS,
                            N_STATE)
from sim.sensors import sensors_measure
from sim.slots import Layout
from sim.wind_series import WIND_D, WIND_E, WIND_N

from app.control.faults import record_events
from app.control.kernels.layout import M_PD, M_PE, M_PITCH, M_PN, M_ROLL, M_YAW, N_M, S_MODE, S_POS, S_VEL, S_YAW
from app.control.kernels.tick import tick
from app.headless import hover_loop
from app.survey.segment_profile import segment_reference


def _columns(layout: Layout, prefix: str) -> tuple[str, ...]:
    """The name of every slot of ``layout`` in order (a field's parts, else the field), lower case,
    without ``prefix``: a table's column names for the code that reads its rows by name."""
    names = [n for f in layout.fields for n in (f.parts or (f.name,))]
    return tuple(n[len(prefix):].lower() for n in names)


# a segment row: one of Trajectory.segments as the loop reads it
SEGMENT = Layout("survey segment row")
SG_T0, SG_T1 = SEGMENT.slots("SG_T0", "SG_T1")  # start, end (s)
SG_P0 = SEGMENT.slot("SG_P0", parts=("SG_P0N", "SG_P0E", "SG_P0D"))  # start point NED (m)
SG_U = SEGMENT.slot("SG_U", parts=("SG_UN", "SG_UE", "SG_UD"))  # unit direction NED
# length (m), acceleration (m/s²), peak speed (m/s), time accelerating (s), duration (s), start yaw and
# yaw turn (rad), 1.0 on a survey line, the line's index
SG_L, SG_ACC, SG_VPK, SG_TACC, SG_T, SG_YAW0, SG_DYAW, SG_IS_LINE, SG_LINE = SEGMENT.slots(
    "SG_L", "SG_ACC", "SG_VPK", "SG_TACC", "SG_T", "SG_YAW0", "SG_DYAW", "SG_IS_LINE", "SG_LINE")
SG_P0N, SG_P0E, SG_P0D = SEGMENT.parts("SG_P0")
SG_UN, SG_UE, SG_UD = SEGMENT.parts("SG_U")
N_SG = SEGMENT.size
# a line row (the line's start, its unit direction): north, east
LINE = Layout("survey line row")
LN_N, LN_E = LINE.slots("LN_N", "LN_E")
N_LN = LINE.size
# a trigger record: tick, trigger index, line, t (s), along-line distance of the navigation solution (m),
# the logged pose (navigation position NED, m; attitude, rad), the tick its exposure is due
TRIGGER = Layout("trigger record row")
TR_K, TR_IDX, TR_LINE, TR_T, TR_SNAV = TRIGGER.slots("TR_K", "TR_IDX", "TR_LINE", "TR_T", "TR_SNAV")
TR_POS = TRIGGER.slot("TR_POS", parts=("TR_PN", "TR_PE", "TR_PD"))
TR_ATT = TRIGGER.slot("TR_ATT", parts=("TR_ROLL", "TR_PITCH", "TR_YAW"))
TR_DUE = TRIGGER.slot("TR_DUE")
TR_PN, TR_PE, TR_PD = TRIGGER.parts("TR_POS")
TR_ROLL, TR_PITCH, TR_YAW = TRIGGER.parts("TR_ATT")
N_TR = TRIGGER.size
# an exposure record: its trigger record's row, tick, t (s), the TRUE rigid-body state of that instant
EXPOSURE = Layout("exposure record row")
EX_TRIGGER, EX_K, EX_T = EXPOSURE.slots("EX_TRIGGER", "EX_K", "EX_T")
EX_STATE = EXPOSURE.slot("EX_STATE", record=rb.BODY)
N_EX = EXPOSURE.size
# a motion row: the tick, then a row of Photo.motion (rolling_shutter.MOTION_COLUMNS: time, TRUE position,
# quaternion, body rates, the gimbal's residual tilt)
MOTION = Layout("motion row")
MO_K, MO_T_S = MOTION.slots("MO_K", "MO_T_S")
MO_POS = MOTION.slot("MO_POS", parts=("MO_N_M", "MO_E_M", "MO_D_M"))
MO_QUAT = MOTION.slot("MO_QUAT", parts=("MO_QW", "MO_QX", "MO_QY", "MO_QZ"))
MO_RATE = MOTION.slot("MO_RATE", parts=("MO_P_RAD_S", "MO_Q_RAD_S", "MO_R_RAD_S"))
MO_GIMBAL = MOTION.slot("MO_GIMBAL", parts=("MO_GIMBAL_ROLL_RAD", "MO_GIMBAL_PITCH_RAD"))
MO_N_M, MO_E_M, MO_D_M = MOTION.parts("MO_POS")
MO_QW, MO_QX, MO_QY, MO_QZ = MOTION.parts("MO_QUAT")
MO_P_RAD_S, MO_Q_RAD_S, MO_R_RAD_S = MOTION.parts("MO_RATE")
MO_GIMBAL_ROLL_RAD, MO_GIMBAL_PITCH_RAD = MOTION.parts("MO_GIMBAL")
N_MO = MOTION.size
PHOTO_MOTION_COLUMNS = _columns(MOTION, "MO_")[MO_T_S:]  # Photo.motion's columns, as the loop writes them
# a track row (MissionResult.track, its column names TRACK_COLUMNS): t (s), TRUE and navigation position
# NED (m), TRUE attitude (rad) and body rates (rad/s), the wind (m/s), the setpoint's position (m), the segment
TRACK = Layout("survey track row")
TK_T_S = TRACK.slot("TK_T_S")
TK_TRUE = TRACK.slot("TK_TRUE", parts=("TK_TRUE_N_M", "TK_TRUE_E_M", "TK_TRUE_D_M"))
TK_NAV = TRACK.slot("TK_NAV", parts=("TK_NAV_N_M", "TK_NAV_E_M", "TK_NAV_D_M"))
TK_EULER = TRACK.slot("TK_EULER", parts=("TK_ROLL_RAD", "TK_PITCH_RAD", "TK_YAW_RAD"))
TK_RATE = TRACK.slot("TK_RATE", parts=("TK_P_RAD_S", "TK_Q_RAD_S", "TK_R_RAD_S"))
TK_WIND = TRACK.slot("TK_WIND", parts=("TK_WIND_N_M_S", "TK_WIND_E_M_S", "TK_WIND_D_M_S"))
TK_SP = TRACK.slot("TK_SP", parts=("TK_SP_N_M", "TK_SP_E_M", "TK_SP_D_M"))
TK_SEGMENT = TRACK.slot("TK_SEGMENT")
TK_TRUE_N_M, TK_TRUE_E_M, TK_TRUE_D_M = TRACK.parts("TK_TRUE")
TK_NAV_N_M, TK_NAV_E_M, TK_NAV_D_M = TRACK.parts("TK_NAV")
TK_ROLL_RAD, TK_PITCH_RAD, TK_YAW_RAD = TRACK.parts("TK_EULER")
TK_P_RAD_S, TK_Q_RAD_S, TK_R_RAD_S = TRACK.parts("TK_RATE")
TK_WIND_N_M_S, TK_WIND_E_M_S, TK_WIND_D_M_S = TRACK.parts("TK_WIND")
TK_SP_N_M, TK_SP_E_M, TK_SP_D_M = TRACK.parts("TK_SP")
N_TK = TRACK.size
TRACK_COLUMNS = _columns(TRACK, "TK_")
# what the loop returns in ``out``: the counts of tracks, triggers, exposures, motion rows, missed triggers
# and alert events (all of them, even past the room in ``alerts``), the last camera line and its next
# trigger, 1 if the triggers or the missed ones found no room (the flight stopped there)
COUNTS = Layout("survey loop counts")
OUT_TRACK, OUT_TRIGGERS, OUT_EXPOSURES, OUT_MOTION, OUT_MISSED, OUT_ALERTS = COUNTS.slots(
    "OUT_TRACK", "OUT_TRIGGERS", "OUT_EXPOSURES", "OUT_MOTION", "OUT_MISSED", "OUT_ALERTS")
OUT_CAM_LINE, OUT_CAM_NEXT, OUT_FULL = COUNTS.slots("OUT_CAM_LINE", "OUT_CAM_NEXT", "OUT_FULL")
N_OUT = COUNTS.size
TRIGGER_ROOM_VISITS = 4  # the trigger records have room for this many visits of every line


@njit(cache=True, nogil=True)
def mission_loop(x, p, s, state, motors, airframe, sensor_config, sensor_state, nav_noise, meas_noise, wind,
                 wind_noise, dryden, thrust_gain, dt, n_ticks, segs, start_s, cam_off, cam_s, cam_idx, cam_lag, line_a, line_u,
                 track_every, n_window, g_decay, g_gain, track, triggers, exposures, motion, missed, alerts, out):
    """Fly n_ticks (see the module docstring); rows of ``segs``, ``line_a``/``line_u``, ``triggers``,
    ``exposures``, ``motion`` and ``track`` are the SEGMENT, LINE, TRIGGER, EXPOSURE, MOTION and TRACK
    tables above; ``out`` receives the COUNTS."""
    _mission_ticks(x, p, s, state, motors, airframe, sensor_config, sensor_state, nav_noise, meas_noise, wind,
                   wind_noise, dryden, thrust_gain, dt, n_ticks, segs, start_s, cam_off, cam_s, cam_idx, cam_lag, line_a, line_u,
                   track_every, n_window, g_decay, g_gain, track, triggers, exposures, motion, missed, alerts, out,
                   np.empty(N_M), np.empty(N_MOTORS), np.empty(rb.N_TRUTH))


@kernel(nogil=True)
def _mission_ticks(x, p, s, state, motors, airframe, sensor_config, sensor_state, nav_noise, meas_noise, wind,
                   wind_noise, dryden, thrust_gain, dt, n_ticks, segs, start_s, cam_off, cam_s, cam_idx, cam_lag, line_a, line_u,
                   track_every, n_window, g_decay, g_gain, track, triggers, exposures, motion, missed, alerts, out,
                   m, cmd, tv):
    """mission_loop's ticks on its scratch arrays (measurement ``m``, motor commands ``cmd``, truth ``tv``)."""
    n_seg = segs.shape[0]
    t_sim = 0.0
    n_alerts = 0
    sensor_repeat = False
    wn, we, wd = wind[0, WIND_N], wind[0, WIND_E], wind[0, WIND_D]
    si = -1
    seg_t1 = start_s
    have_seg = False
    last_seg = n_seg - 1
    sg = segs[last_seg]  # not read before the first segment begins (have_seg)
    cam_line = -1
    cam_next = 0
    cam_n = 0
    cam_s_next = math.inf
    n_track = n_trig = n_exp = n_motion = n_missed = 0
    pend_head = 0  # triggers[pend_head:n_trig] are pending, in order
    recording_until = -1  # the last tick of the motion windows open now
    g_roll = g_pitch = 0.0
    full = False  # a trigger or missed record found no room: the flight stops there
    for k in range(n_ticks):
        t = k * dt
        # --- the reference ---------------------------------------------------------------
        if t >= seg_t1 and si + 1 < n_seg:
            while si + 1 < n_seg and t >= segs[si + 1, SG_T0]:
                si += 1
            sg = segs[si] if si >= 0 else segs[last_seg]
            have_seg = True
            seg_t1 = sg[SG_T1]
            line = int(sg[SG_LINE])
            if sg[SG_IS_LINE] != 0.0 and line != cam_line:
                if cam_line >= 0:  # a new line: what the previous one did not fire is missed
                    if n_missed + cam_n - cam_next > missed.shape[0]:
                        full = True
                        break
                    for i in range(cam_next, cam_n):
                        missed[n_missed] = cam_idx[cam_off[cam_line] + i]
                        n_missed += 1
                cam_line = line
                cam_n = cam_off[line + 1] - cam_off[line]
                cam_next = 0
                cam_s_next = cam_s[cam_off[line]] if cam_n > 0 else math.inf
        if have_seg:
            s[S_MODE] = 0.0
            (s[S_POS], s[S_POS + 1], s[S_POS + 2], s[S_VEL], s[S_VEL + 1], s[S_VEL + 2], s[S_YAW],
             _sd) = segment_reference(t - sg[SG_T0], sg[SG_T], sg[SG_L], sg[SG_ACC], sg[SG_VPK], sg[SG_TACC],
                                      sg[SG_P0N], sg[SG_P0E], sg[SG_P0D], sg[SG_UN], sg[SG_UE], sg[SG_UD],
                                      sg[SG_YAW0], sg[SG_DYAW])
        # --- measure; camera trigger on the navigation solution ----------------------------
        roll, pitch, yw = rb.quat_to_euler(state[B_QW], state[B_QX], state[B_QY], state[B_QZ])
        sensors_measure(sensor_state, sensor_config, meas_noise[k + 1], t_sim, roll, pitch, yw, state[B_WX],
                        state[B_WY], state[B_WZ], state[B_PN], state[B_PE], state[B_PD], state[B_VN], state[B_VE],
                        state[B_VD], m)
        if cam_s_next != math.inf:
            s_nav = (m[M_PN] - line_a[cam_line, LN_N]) * line_u[cam_line, LN_N] + \
                (m[M_PE] - line_a[cam_line, LN_E]) * line_u[cam_line, LN_E]
            if s_nav >= cam_s_next:
                if n_trig == triggers.shape[0]:
                    full = True
                    break
                j = cam_off[cam_line] + cam_next
                tr = triggers[n_trig]
                tr[TR_K], tr[TR_IDX], tr[TR_LINE], tr[TR_T], tr[TR_SNAV] = k, cam_idx[j], cam_line, t, s_nav
                tr[TR_PN], tr[TR_PE], tr[TR_PD] = m[M_PN], m[M_PE], m[M_PD]
                tr[TR_ROLL], tr[TR_PITCH], tr[TR_YAW] = m[M_ROLL], m[M_PITCH], m[M_YAW]
                tr[TR_DUE] = k + cam_lag[j]
                n_trig += 1
                cam_next += 1
                cam_s_next = cam_s[cam_off[cam_line] + cam_next] if cam_next < cam_n else math.inf
        # --- exposures due now: the TRUE state of this instant -----------------------------
        while pend_head < n_trig and triggers[pend_head, TR_DUE] <= k:
            ex = exposures[n_exp]
            ex[EX_TRIGGER], ex[EX_K], ex[EX_T] = pend_head, k, t
            for i in range(N_STATE):
                ex[EX_STATE + i] = state[i]
            n_exp += 1
            pend_head += 1
            if n_window >= 0:
                recording_until = k + n_window
        # --- the gimbal's residual tilt; motion windows ------------------------------------
        if n_window >= 0:
            g_roll = g_decay * g_roll + g_gain * state[B_WX]
            g_pitch = g_decay * g_pitch + g_gain * state[B_WY]
            if k <= recording_until:
                row = motion[n_motion]
                row[MO_K], row[MO_T_S] = k, t
                row[MO_N_M], row[MO_E_M], row[MO_D_M] = state[B_PN], state[B_PE], state[B_PD]
                row[MO_QW], row[MO_QX], row[MO_QY], row[MO_QZ] = state[B_QW], state[B_QX], state[B_QY], state[B_QZ]
                row[MO_P_RAD_S], row[MO_Q_RAD_S], row[MO_R_RAD_S] = state[B_WX], state[B_WY], state[B_WZ]
                row[MO_GIMBAL_ROLL_RAD], row[MO_GIMBAL_PITCH_RAD] = g_roll, g_pitch
                n_motion += 1
        # --- track -------------------------------------------------------------------------
        if k % track_every == 0:
            tk = track[n_track]
            tk[TK_T_S] = t
            tk[TK_TRUE_N_M], tk[TK_TRUE_E_M], tk[TK_TRUE_D_M] = state[B_PN], state[B_PE], state[B_PD]
            tk[TK_NAV_N_M], tk[TK_NAV_E_M], tk[TK_NAV_D_M] = m[M_PN], m[M_PE], m[M_PD]
            tk[TK_ROLL_RAD], tk[TK_PITCH_RAD], tk[TK_YAW_RAD] = roll, pitch, yw
            tk[TK_P_RAD_S], tk[TK_Q_RAD_S], tk[TK_R_RAD_S] = state[B_WX], state[B_WY], state[B_WZ]
            tk[TK_WIND_N_M_S], tk[TK_WIND_E_M_S], tk[TK_WIND_D_M_S] = wn, we, wd
            tk[TK_SP_N_M], tk[TK_SP_E_M], tk[TK_SP_D_M] = s[S_POS], s[S_POS + 1], s[S_POS + 2]
            tk[TK_SEGMENT] = si
            n_track += 1
        # --- control and physics -----------------------------------------------------------
        flags = tick(x, p, s, m, dt, sensor_repeat)
        sensor_repeat, n_alerts = hover_loop.log_faults(flags, k, sensor_repeat, alerts, n_alerts)
        hover_loop.plant_step(x, thrust_gain, state, motors, wn, we, wd, dt, airframe, sensor_state, sensor_config,
                              nav_noise[k + 1], True, cmd, tv)
        wn, we, wd = hover_loop.next_wind(wind, wind_noise, dryden, k, -state[B_PD])
        t_sim += dt
    out[OUT_TRACK], out[OUT_TRIGGERS], out[OUT_EXPOSURES], out[OUT_MOTION] = n_track, n_trig, n_exp, n_motion
    out[OUT_MISSED], out[OUT_ALERTS] = n_missed, n_alerts
    out[OUT_CAM_LINE], out[OUT_CAM_NEXT], out[OUT_FULL] = cam_line, cam_next, 1 if full else 0


@dataclass
class CompiledMission:
    """What a compiled survey flight recorded, in the shapes ``fly_mission``'s result holds."""

    photos: list  # camera.Photo, in the order they were exposed
    exposures: list[tuple]  # the fields of each mission.ExposureRecord, in its field order
    missed: list[int]  # the trigger indices not fired, sorted
    track: np.ndarray  # rows of mission.TRACK_COLUMNS
    ticks: int
    wall_s: float


def fly_compiled(lines, line_units, vehicle, config, traj, per_line, lags):
    """``fly_mission``'s flight in the compiled loop (a CompiledMission), or None (fly it per tick).

    ``lines``: the plan's lines ((start, end) NED points); ``line_units``: each one's unit vector
    (north, east, down); ``per_line``: the planned triggers of each line, sorted along it ((index,
    along distance, planned point)); ``lags``: the shutter lag of each trigger index (s). The track's
    rows are TRACK's (columns TRACK_COLUMNS)."""
    from app.survey.camera import Photo

    sim, fc = vehicle.sim, vehicle.fc
    dt = vehicle.dt_s
    rate = 1.0 / dt
    segs = traj.segments
    if not segs:
        return None
    end_s = traj.end_s + config.trigger_lag_max_s + config.motion_window_s + 2.0 * dt
    n_ticks = int(math.ceil(end_s * rate - 1e-9))
    inputs = hover_loop.prepare(sim, n_ticks)
    if inputs is None:
        return None
    track_every = max(1, int(round(rate / config.track_hz)))
    n_window = int(math.ceil(config.motion_window_s * rate - 1e-9)) if config.motion_window_s > 0 else -1
    g_decay = math.exp(-2.0 * math.pi * config.gimbal_bandwidth_hz * dt)
    g_gain = (1.0 - g_decay) / (2.0 * math.pi * config.gimbal_bandwidth_hz)
    seg_rows = np.empty((len(segs), N_SG))
    for row, sg in zip(seg_rows, segs):
        row[SG_T0], row[SG_T1] = sg.t0_s, sg.t1_s
        row[SG_P0N], row[SG_P0E], row[SG_P0D] = sg.start_ned
        row[SG_UN], row[SG_UE], row[SG_UD] = sg.unit_ned
        row[SG_L], row[SG_ACC], row[SG_VPK], row[SG_TACC] = sg.length_m, sg.accel_m_s2, sg.v_peak_m_s, sg.t_acc_s
        row[SG_T], row[SG_YAW0], row[SG_DYAW] = sg.duration_s, sg.yaw0_rad, sg.dyaw_rad
        row[SG_IS_LINE], row[SG_LINE] = float(sg.kind == "line"), float(sg.line_index)
    n_lines = len(lines)
    cam_off = np.zeros(n_lines + 1, dtype=np.int64)
    cam_s, cam_idx, cam_lag = [], [], []
    for li, lst in enumerate(per_line):
        for idx, s_plan, _p in lst:
            lag = lags[idx] if idx < len(lags) else config.trigger_lag_max_s
            cam_s.append(s_plan)
            cam_idx.append(idx)
            cam_lag.append(int(round(lag / dt)))
        cam_off[li + 1] = len(cam_s)
    n_cam = len(cam_s)
    line_a, line_u = np.empty((n_lines, N_LN)), np.empty((n_lines, N_LN))
    for li, ((a, _b), u) in enumerate(zip(lines, line_units)):
        line_a[li, LN_N], line_a[li, LN_E] = a[0], a[1]
        line_u[li, LN_N], line_u[li, LN_E] = u[0], u[1]
    track = np.empty((n_ticks // track_every + 2, N_TK))
    # a line visited twice fires its triggers again: room for a few visits
    cap = TRIGGER_ROOM_VISITS * n_cam + 4
    triggers = np.empty((cap, N_TR))
    exposures = np.empty((cap, N_EX))
    motion = np.empty((cap * (n_window + 1) + 1 if n_window >= 0 else 1, N_MO))
    missed = np.empty(cap, dtype=np.int64)
    alerts = np.zeros((hover_loop.MAX_ALERT_EVENTS, hover_loop.ALERT_COLUMNS), dtype=np.int64)
    out = np.zeros(N_OUT, dtype=np.int64)
    x = fc.x.copy()
    s = fc.s.copy()
    flown = (x, s, inputs.state, inputs.motors, inputs.sensor_state, inputs.dryden)
    start = [a.copy() for a in flown]
    wall0 = time.perf_counter()
    while True:
        mission_loop(x, fc.p, s, inputs.state, inputs.motors, inputs.airframe, inputs.sensor_config,
                     inputs.sensor_state, inputs.nav_noise, inputs.meas_noise, inputs.wind, inputs.wind_noise,
                     inputs.dryden, inputs.thrust_gain, dt, n_ticks, seg_rows, traj.start_s, cam_off,
                     np.array(cam_s, dtype=float), np.array(cam_idx, dtype=np.int64), np.array(cam_lag, dtype=np.int64),
                     line_a, line_u, track_every, n_window, g_decay, g_gain, track, triggers, exposures, motion, missed,
                     alerts, out)
        if out[OUT_FULL]:
            return None  # more triggers than room: the per-tick loop flies it
        if out[OUT_ALERTS] <= len(alerts):
            break
        # more alert events than room (a diverging flight logs one a tick): the same flight again, with room
        for arr, arr0 in zip(flown, start):
            arr[:] = arr0
        alerts = np.zeros((int(out[OUT_ALERTS]), hover_loop.ALERT_COLUMNS), dtype=np.int64)
    wall = time.perf_counter() - wall0
    n_track, n_exp, n_motion = int(out[OUT_TRACK]), int(out[OUT_EXPOSURES]), int(out[OUT_MOTION])
    n_missed, n_alerts = int(out[OUT_MISSED]), int(out[OUT_ALERTS])
    cam_line, cam_next = int(out[OUT_CAM_LINE]), int(out[OUT_CAM_NEXT])
    fc.x[:] = x  # its gains read the compensation switches from there
    fc.s[:] = s
    record_events(vehicle.alerts, alerts[:n_alerts], dt)
    photos, records = [], []
    mk = motion[:n_motion, MO_K]
    for e in range(n_exp):
        ex = exposures[e]
        tr = triggers[int(ex[EX_TRIGGER])]
        idx, li, k_exp, t = int(tr[TR_IDX]), int(tr[TR_LINE]), int(ex[EX_K]), float(ex[EX_T])
        st = ex[EX_STATE:EX_STATE + N_STATE].tolist()
        roll, pitch, yaw = rb.quat_to_euler(st[B_QW], st[B_QX], st[B_QY], st[B_QZ])
        kw = dict(true_position_ned=(st[B_PN], st[B_PE], st[B_PD]),
                  true_euler_rad=(float(roll), float(pitch), float(yaw)),
                  logged_position_ned=(float(tr[TR_PN]), float(tr[TR_PE]), float(tr[TR_PD])),
                  logged_euler_rad=(float(tr[TR_ROLL]), float(tr[TR_PITCH]), float(tr[TR_YAW])),
                  body_rate_rad_s=(st[B_WX], st[B_WY], st[B_WZ]), time_s=t,
                  velocity_ned_m_s=(st[B_VN], st[B_VE], st[B_VD]), line_index=li, index=idx)
        if n_window >= 0:
            lo, hi = np.searchsorted(mk, k_exp), np.searchsorted(mk, k_exp + n_window, side="right")
            photos.append(Photo(**kw, motion=motion[lo:hi, MO_T_S:].copy()))
        else:
            photos.append(Photo(**kw))
        p_plan = next(pp for i, _s, pp in per_line[li] if i == idx)
        u2 = (float(line_u[li, LN_N]), float(line_u[li, LN_E]))
        dn, de = st[B_PN] - p_plan[0], st[B_PE] - p_plan[1]
        t_trig = float(tr[TR_T])
        records.append((idx, li, tuple(p_plan), t_trig, t, t - t_trig, float(tr[TR_SNAV]),
                        dn * u2[0] + de * u2[1], -dn * u2[1] + de * u2[0]))
    missed_list = missed[:n_missed].tolist()
    if cam_line >= 0:
        missed_list.extend(idx for idx, _s, _p in per_line[cam_line][cam_next:])
    for li in range(cam_line + 1, len(per_line)):
        missed_list.extend(idx for idx, _s, _p in per_line[li])
    return CompiledMission(photos, records, sorted(missed_list), track[:n_track].copy(), n_ticks, wall)
