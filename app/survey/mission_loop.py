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
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from numba import njit
from sim import rigid_body as rb
from sim.kernel import kernel
from sim.sensors import sensors_measure

from app.control.faults import record_events
from app.control.kernels.layout import M_PD, M_PE, M_PITCH, M_PN, M_ROLL, M_YAW, N_M, S_MODE, S_POS, S_VEL, S_YAW
from app.control.kernels.tick import tick
from app.headless import hover_loop
from app.survey.segment_profile import segment_reference

# segment columns
(SG_T0, SG_T1, SG_P0N, SG_P0E, SG_P0D, SG_UN, SG_UE, SG_UD, SG_L, SG_ACC, SG_VPK, SG_TACC, SG_T, SG_YAW0, SG_DYAW,
 SG_IS_LINE, SG_LINE) = range(17)
N_SG = 17
# trigger record columns: tick, trigger index, line, t, s_nav, nav pos (3), nav att (3), due tick
TR_K, TR_IDX, TR_LINE, TR_T, TR_SNAV, TR_POS, TR_ATT, TR_DUE = 0, 1, 2, 3, 4, 5, 8, 11
N_TR = 12
# exposure record columns: trigger record row, tick, t, state (13)
EX_TRIGGER, EX_K, EX_T, EX_STATE = 0, 1, 2, 3
N_EX = 16
TRIGGER_ROOM_VISITS = 4  # the trigger records have room for this many visits of every line


@njit(cache=True, nogil=True)
def mission_loop(x, p, s, state, motors, airframe, sensor_config, sensor_state, nav_noise, meas_noise, wind,
                 wind_noise, dryden, thrust_gain, dt, n_ticks, segs, start_s, cam_off, cam_s, cam_idx, cam_lag, line_a, line_u,
                 track_every, n_window, g_decay, g_gain, track, triggers, exposures, motion, missed, alerts, out):
    """Fly n_ticks (see the module docstring). ``out`` receives the counts: tracks, triggers,
    exposures, motion rows, missed, alert events (all of them, even past the room in ``alerts``), the
    last camera line and its next trigger, and 1 if the triggers or the missed ones found no room (the
    flight stopped there)."""
    _mission_ticks(x, p, s, state, motors, airframe, sensor_config, sensor_state, nav_noise, meas_noise, wind,
                   wind_noise, dryden, thrust_gain, dt, n_ticks, segs, start_s, cam_off, cam_s, cam_idx, cam_lag, line_a, line_u,
                   track_every, n_window, g_decay, g_gain, track, triggers, exposures, motion, missed, alerts, out,
                   np.empty(N_M), np.empty(4), np.empty(rb.N_TRUTH))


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
    wn, we, wd = wind[0, 0], wind[0, 1], wind[0, 2]
    si = -1
    seg_t1 = start_s
    have_seg = False
    sg = segs[0]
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
            sg = segs[si] if si >= 0 else segs[n_seg - 1]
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
        roll, pitch, yw = rb.quat_to_euler(state[6], state[7], state[8], state[9])
        sensors_measure(sensor_state, sensor_config, meas_noise[k + 1], t_sim, roll, pitch, yw, state[10], state[11],
                        state[12], state[0], state[1], state[2], state[3], state[4], state[5], m)
        if cam_s_next != math.inf:
            s_nav = (m[M_PN] - line_a[cam_line, 0]) * line_u[cam_line, 0] + (m[M_PE] - line_a[cam_line, 1]) * \
                line_u[cam_line, 1]
            if s_nav >= cam_s_next:
                if n_trig == triggers.shape[0]:
                    full = True
                    break
                j = cam_off[cam_line] + cam_next
                tr = triggers[n_trig]
                tr[TR_K], tr[TR_IDX], tr[TR_LINE], tr[TR_T], tr[TR_SNAV] = k, cam_idx[j], cam_line, t, s_nav
                tr[TR_POS], tr[TR_POS + 1], tr[TR_POS + 2] = m[M_PN], m[M_PE], m[M_PD]
                tr[TR_ATT], tr[TR_ATT + 1], tr[TR_ATT + 2] = m[M_ROLL], m[M_PITCH], m[M_YAW]
                tr[TR_DUE] = k + cam_lag[j]
                n_trig += 1
                cam_next += 1
                cam_s_next = cam_s[cam_off[cam_line] + cam_next] if cam_next < cam_n else math.inf
        # --- exposures due now: the TRUE state of this instant -----------------------------
        while pend_head < n_trig and triggers[pend_head, TR_DUE] <= k:
            ex = exposures[n_exp]
            ex[EX_TRIGGER], ex[EX_K], ex[EX_T] = pend_head, k, t
            for i in range(13):
                ex[EX_STATE + i] = state[i]
            n_exp += 1
            pend_head += 1
            if n_window >= 0:
                recording_until = k + n_window
        # --- the gimbal's residual tilt; motion windows ------------------------------------
        if n_window >= 0:
            g_roll = g_decay * g_roll + g_gain * state[10]
            g_pitch = g_decay * g_pitch + g_gain * state[11]
            if k <= recording_until:
                row = motion[n_motion]
                row[0], row[1] = k, t
                row[2], row[3], row[4] = state[0], state[1], state[2]
                for i in range(7):
                    row[5 + i] = state[6 + i]
                row[12], row[13] = g_roll, g_pitch
                n_motion += 1
        # --- track -------------------------------------------------------------------------
        if k % track_every == 0:
            tr = track[n_track]
            tr[0], tr[1], tr[2], tr[3] = t, state[0], state[1], state[2]
            tr[4], tr[5], tr[6] = m[M_PN], m[M_PE], m[M_PD]
            tr[7], tr[8], tr[9] = roll, pitch, yw
            tr[10], tr[11], tr[12] = state[10], state[11], state[12]
            tr[13], tr[14], tr[15] = wn, we, wd
            tr[16], tr[17], tr[18] = s[S_POS], s[S_POS + 1], s[S_POS + 2]
            tr[19] = si
            n_track += 1
        # --- control and physics -----------------------------------------------------------
        flags = tick(x, p, s, m, dt, sensor_repeat)
        sensor_repeat, n_alerts = hover_loop.log_faults(flags, k, sensor_repeat, alerts, n_alerts)
        hover_loop.plant_step(x, thrust_gain, state, motors, wn, we, wd, dt, airframe, sensor_state, sensor_config,
                              nav_noise[k + 1], True, cmd, tv)
        wn, we, wd = hover_loop.next_wind(wind, wind_noise, dryden, k, -state[2])
        t_sim += dt
    out[0], out[1], out[2], out[3], out[4], out[5] = n_track, n_trig, n_exp, n_motion, n_missed, n_alerts
    out[6], out[7], out[8] = cam_line, cam_next, 1 if full else 0


@dataclass
class CompiledMission:
    """What a compiled survey flight recorded, in the shapes ``fly_mission``'s result holds."""

    photos: list  # camera.Photo, in the order they were exposed
    exposures: list[tuple]  # the fields of each mission.ExposureRecord, in its field order
    missed: list[int]  # the trigger indices not fired, sorted
    track: np.ndarray  # rows of mission.TRACK_COLUMNS
    ticks: int
    wall_s: float


def fly_compiled(lines, line_units, vehicle, config, traj, per_line, lags, track_columns: int):
    """``fly_mission``'s flight in the compiled loop (a CompiledMission), or None (fly it per tick).

    ``lines``: the plan's lines ((start, end) NED points); ``line_units``: each one's unit vector
    (north, east, down); ``per_line``: the planned triggers of each line, sorted along it ((index,
    along distance, planned point)); ``lags``: the shutter lag of each trigger index (s);
    ``track_columns``: the track's width."""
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
    seg_rows = np.array([(sg.t0_s, sg.t1_s, *sg.start_ned, *sg.unit_ned, sg.length_m, sg.accel_m_s2, sg.v_peak_m_s,
                          sg.t_acc_s, sg.duration_s, sg.yaw0_rad, sg.dyaw_rad, float(sg.kind == "line"),
                          float(sg.line_index)) for sg in segs])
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
    line_a = np.array([(a[0], a[1]) for a, _b in lines]).reshape(-1, 2)
    line_u = np.array([u[:2] for u in line_units]).reshape(-1, 2)
    track = np.empty((n_ticks // track_every + 2, track_columns))
    # a line visited twice fires its triggers again: room for a few visits
    cap = TRIGGER_ROOM_VISITS * n_cam + 4
    triggers = np.empty((cap, N_TR))
    exposures = np.empty((cap, N_EX))
    motion = np.empty((cap * (n_window + 1) + 1 if n_window >= 0 else 1, 14))
    missed = np.empty(cap, dtype=np.int64)
    alerts = np.zeros((hover_loop.MAX_ALERT_EVENTS, 2), dtype=np.int64)
    out = np.zeros(9, dtype=np.int64)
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
        if out[8]:
            return None  # more triggers than room: the per-tick loop flies it
        if out[5] <= len(alerts):
            break
        # more alert events than room (a diverging flight logs one a tick): the same flight again, with room
        for arr, arr0 in zip(flown, start):
            arr[:] = arr0
        alerts = np.zeros((int(out[5]), 2), dtype=np.int64)
    wall = time.perf_counter() - wall0
    n_track, n_trig, n_exp, n_motion, n_missed, n_alerts, cam_line, cam_next, _full = (int(v) for v in out)
    fc.x[:] = x  # its gains read the compensation switches from there
    fc.s[:] = s
    record_events(vehicle.alerts, alerts[:n_alerts], dt)
    photos, records = [], []
    mk = motion[:n_motion, 0]
    for e in range(n_exp):
        ex = exposures[e]
        tr = triggers[int(ex[EX_TRIGGER])]
        idx, li, k_exp, t = int(tr[TR_IDX]), int(tr[TR_LINE]), int(ex[EX_K]), float(ex[EX_T])
        st = ex[EX_STATE:EX_STATE + 13].tolist()
        euler = rb.quat_to_euler(st[6], st[7], st[8], st[9])
        kw = dict(true_position_ned=(st[0], st[1], st[2]),
                  true_euler_rad=(float(euler[0]), float(euler[1]), float(euler[2])),
                  logged_position_ned=tuple(tr[TR_POS:TR_POS + 3].tolist()),
                  logged_euler_rad=tuple(tr[TR_ATT:TR_ATT + 3].tolist()),
                  body_rate_rad_s=(st[10], st[11], st[12]), time_s=t,
                  velocity_ned_m_s=(st[3], st[4], st[5]), line_index=li, index=idx)
        if n_window >= 0:
            lo, hi = np.searchsorted(mk, k_exp), np.searchsorted(mk, k_exp + n_window, side="right")
            photos.append(Photo(**kw, motion=motion[lo:hi, 1:].copy()))
        else:
            photos.append(Photo(**kw))
        p_plan = next(pp for i, _s, pp in per_line[li] if i == idx)
        u2 = tuple(line_u[li].tolist())
        dn, de = st[0] - p_plan[0], st[1] - p_plan[1]
        t_trig = float(tr[TR_T])
        records.append((idx, li, tuple(p_plan), t_trig, t, t - t_trig, float(tr[TR_SNAV]),
                        dn * u2[0] + de * u2[1], -dn * u2[1] + de * u2[0]))
    missed_list = missed[:n_missed].tolist()
    if cam_line >= 0:
        missed_list.extend(idx for idx, _s, _p in per_line[cam_line][cam_next:])
    for li in range(cam_line + 1, len(per_line)):
        missed_list.extend(idx for idx, _s, _p in per_line[li])
    return CompiledMission(photos, records, sorted(missed_list), track[:n_track].copy(), n_ticks, wall)
