"""The control tick of four vehicles at once, in the lanes of one register (sim/lanes.py).

``tick_lanes(x, p, s, m, dt_s, att_kind, pos_kind, saved)`` runs tick.tick's common path (the rules
that keep it equal to tick.tick are in tick.py's docstring: read them before changing either) — a
plausible measurement, the observers running (not fresh, no new gains), no gain slew, no
compensation fade, position mode, the tick's derived numbers (loops.hand_over_decay, motor_alpha,
tan_tilt, yaw_setpoint_trig) already kept in x — for four vehicles whose x, p, s and m are
``LaneRows`` (a row a slot, a lane a vehicle) and whose observers are of the kinds ``att_kind`` and
``pos_kind``. It calls the kernels tick.tick calls (one copy of the maths), so each lane is its
vehicle's scalar tick to the bit.

If any lane is off that path — or an observer of any lane diverges this tick — it changes nothing
that the scalar tick would not write again the same (the observers' slots are put back from
``saved``) and returns False: the caller then runs tick.tick on each vehicle. True: the four
ticks are done, and none raised a fault flag.
"""
from __future__ import annotations

from sim.kernel import kernel
from sim.lanes import all_lanes, select

from app.control.kernels.layout import (INDI_SLOTS, KIND_INDI, KIND_LAG, OBS_N, P_MASS, P_MOTOR_TAU, S_MODE, S_YAW,
                                        X_ALPHA_DT, X_ALPHA_TAU, X_APPLIED, X_ATT_COMP, X_ATT_DECAY, X_BLEND_WEIGHT,
                                        X_COS_YAW_SP, X_DECAY_DT, X_EST, X_ETA_REF, X_GAINS, X_MOTOR_ALPHA, X_OBS,
                                        X_OBS_FRESH, X_POS_COMP, X_POS_DECAY, X_POS_OBS, X_POS_RUNNING,
                                        X_REINIT, X_SIN_YAW_SP, X_SLEW_FRACTION, X_TAN_TILT, X_TILT_KEY,
                                        X_TRANS_FRESH, X_TRANS_REINIT, X_WIND_CACHED, X_YAW_SP_KEY, X_YAW_SP_OK,
                                        G_TILT)
from app.control.kernels.loops import attitude_law, position_law
from app.control.kernels.tick import (ESTIMATE_LIMIT_RAD_S2, POS_ESTIMATE_LIMIT_M_S2, accept_translational,
                                      apply_law, attitude_observers, estimates_sound, plausible, take_measurement,
                                      translational_observers)

# what ``saved`` holds: the slots from X_OBS to X_POS_RUNNING, one block in x (layout.py) — the three
# attitude observers', the three translational ones', X_POS_RUNNING — of which a tick changes a few
assert X_POS_OBS == X_OBS + 3 * OBS_N and X_POS_RUNNING == X_POS_OBS + 3 * OBS_N
SAVED_ROWS = 6 * OBS_N + 1


@kernel
def on_common_path(x, p, s, m, dt_s):
    """Whether this tick takes tick.tick's common path (a Mask4 in lanes; see the module docstring)."""
    return (plausible(m) & (x[X_OBS_FRESH] == 0.0) & (x[X_REINIT] == 0.0) & (x[X_SLEW_FRACTION] >= 1.0)
            & (x[X_TRANS_FRESH] == 0.0) & (x[X_TRANS_REINIT] == 0.0) & (s[S_MODE] == 0.0)
            & (x[X_BLEND_WEIGHT] >= 1.0)
            & (((x[X_ATT_COMP] == 0.0) & (x[X_POS_COMP] == 0.0)) | (x[X_DECAY_DT] == dt_s))
            & (x[X_ALPHA_DT] == dt_s) & (x[X_ALPHA_TAU] == p[P_MOTOR_TAU])
            & (x[X_TILT_KEY] == x[X_GAINS + G_TILT])
            & (x[X_YAW_SP_OK] != 0.0) & (x[X_YAW_SP_KEY] == s[S_YAW]))


@kernel
def _observer_slots(kind):
    """How many slots an observer of ``kind`` changes in a tick, from its base."""
    return OBS_N if kind == KIND_LAG else (INDI_SLOTS if kind == KIND_INDI else 3)


@kernel
def _keep(x, saved, att_kind, pos_kind, restore):
    """Save (restore False) or put back the slots a tick's observers change: saved[k] is x[X_OBS + k]."""
    na, npos = _observer_slots(att_kind), _observer_slots(pos_kind)
    for axis in range(6):  # roll, pitch, yaw, then north, east, down
        for j in range(na if axis < 3 else npos):
            k = axis * OBS_N + j
            if restore:
                x[X_OBS + k] = saved[k]
            else:
                saved[k] = x[X_OBS + k]
    k = X_POS_RUNNING - X_OBS
    if restore:
        x[X_OBS + k] = saved[k]
    else:
        saved[k] = x[X_OBS + k]


@kernel
def tick_lanes(x, p, s, m, dt_s, att_kind, pos_kind, saved):
    """Four vehicles' ticks on the common path, or nothing and False (the module docstring)."""
    if not all_lanes(on_common_path(x, p, s, m, dt_s)):
        return False
    eta0, eta1, eta2, deta0, deta1, deta2, trig = take_measurement(x, m)
    _keep(x, saved, att_kind, pos_kind, False)
    d0, d1, d2 = attitude_observers(x, p, att_kind, trig, eta0, eta1, eta2, deta0, deta1, deta2, dt_s)
    if not all_lanes(estimates_sound(d0, d1, d2, ESTIMATE_LIMIT_RAD_S2)):
        _keep(x, saved, att_kind, pos_kind, True)
        return False
    x[X_EST], x[X_EST + 1], x[X_EST + 2] = d0, d1, d2
    x[X_WIND_CACHED] = 0.0
    f0, f1, f2 = translational_observers(x, p, pos_kind, m, trig, dt_s)
    if not all_lanes(estimates_sound(f0, f1, f2, POS_ESTIMATE_LIMIT_M_S2)):
        _keep(x, saved, att_kind, pos_kind, True)
        return False
    accept_translational(x, f0, f1, f2, dt_s)
    thrust, roll_ref, pitch_ref, yaw_ref = position_law(
        x, p[P_MASS], m, s, trig, dt_s, select(x[X_POS_COMP] != 0.0, x[X_POS_DECAY], 1.0), x[X_TAN_TILT],
        x[X_COS_YAW_SP], x[X_SIN_YAW_SP])
    x[X_ETA_REF], x[X_ETA_REF + 1], x[X_ETA_REF + 2] = roll_ref, pitch_ref, yaw_ref
    # no fade running: what is cancelled is δ̂ itself (fades.blend_apply)
    x[X_APPLIED], x[X_APPLIED + 1], x[X_APPLIED + 2] = d0, d1, d2
    u0, u1, u2 = attitude_law(x, eta0, eta1, eta2, deta0, deta1, deta2, roll_ref, pitch_ref, yaw_ref, d0, d1, d2,
                              dt_s, select(x[X_ATT_COMP] != 0.0, x[X_ATT_DECAY], 1.0))
    apply_law(x, p, trig, u0, u1, u2, thrust, x[X_MOTOR_ALPHA])
    return True
