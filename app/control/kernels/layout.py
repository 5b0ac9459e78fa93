"""Slots of the controller state vector ``x`` and the parameter vector ``p`` (float64 arrays).

Booleans are stored as 0.0 / 1.0. Indices are module constants, so numba folds them.
"""
from __future__ import annotations

# -- one axis observer: OBS_N slots from its base index --------------------------------------
O_ANGLE, O_RATE, O_EST = 0, 1, 2  # x̂₁, x̂₂, δ̂
O_TAU, O_HAS_PREV, O_U_PREV, O_U_HAT = 3, 4, 5, 6  # lag-learning DHGO: τ̂, its input memory and û
O_RATE_LP, O_U_LP, O_Y_HP, O_PHI_HP, O_PHI2, O_SINCE = 7, 8, 9, 10, 11, 12
OBS_N = 13
# INDI (kernels/indi.py) in the same slots: O_RATE the filtered rate, O_EST δ̂ = η̈_f − u_f, and
I_ACCEL_F, I_U_F, I_U_F_RATE, I_PRIMED = 4, 5, 6, 7  # η̈_f, u_f, du_f/dt, 1 once the filters started
I_U_SYNC = 8  # u through the synchronisation lag (the measurement delay the torque estimate is matched to)
INDI_SLOTS = 9  # slots 0..8 (O_TAU, slot 3, is left alone)

# observer kinds (p[P_OBS_KIND], p[P_POS_KIND]); INDI is an attitude kind only
KIND_DHGO, KIND_SAT, KIND_ESO, KIND_LAG, KIND_INDI = 0, 1, 2, 3, 4
KIND_CODES = {"dhgo": KIND_DHGO, "dhgo-sat": KIND_SAT, "eso": KIND_ESO, "dhgo-lag": KIND_LAG, "indi": KIND_INDI}

# -- controller gains in use (slewed): N_GAINS values, in this order ---------------------------
SLEW_GAINS = ("att_kp", "rate_kd", "rate_ki", "yaw_kp", "yaw_kd", "yaw_ki", "pos_kp", "pos_kd", "pos_ki", "tilt_max")
G_ATT_KP, G_RATE_KD, G_RATE_KI, G_YAW_KP, G_YAW_KD, G_YAW_KI, G_POS_KP, G_POS_KD, G_POS_KI, G_TILT = range(10)
N_GAINS = len(SLEW_GAINS)


def _slots():
    n = 0

    def take(k: int = 1) -> int:
        nonlocal n
        i = n
        n += k
        return i

    return take, lambda: n


_take, _size = _slots()
X_OBS = _take(3 * OBS_N)  # attitude observers, roll/pitch/yaw
X_POS_OBS = _take(3 * OBS_N)  # translational observers, north/east/down
X_POS_RUNNING = _take()  # s since the translational observer's reset
X_EST = _take(3)  # δ̂ (rad/s²)
X_APPLIED = _take(3)  # what the compensation cancels (δ̂ through the blend)
X_ETA = _take(3)
X_ETA_DOT = _take(3)
X_ETA_REF = _take(3)
X_THRUST = _take()  # achieved collective (N)
X_CMD = _take(4)  # motor commands (N)
X_TORQUE_LAG = _take(3)  # applied torque through the nominal lag (N·m)
X_THRUST_LAG = _take()  # collective through the nominal lag (N)
X_OBS_FRESH, X_REINIT, X_TRANS_FRESH, X_TRANS_REINIT = _take(), _take(), _take(), _take()
X_HAS_GOOD = _take()
X_GOOD = _take(13)  # last plausible measurement (t, η, pqr, pos, vel)
X_POS_EST = _take(3)  # δ̂_p (m/s²)
X_ACCEL_APPLIED = _take(3)
X_AIR_LP = _take(2)  # δ̂_p,h through the wind reading's low-pass
X_WIND_GUESS = _take(2)
X_WIND_CACHED = _take()  # 1: X_WIND holds this tick's wind estimate
X_WIND = _take(3)  # north, east, valid
# attitude loop
X_ATT_COMP = _take()
X_ATT_INT = _take(3)
X_ATT_TRANSFER = _take(3)
X_ATT_SAT = _take(3)
X_ATT_U = _take(3)
X_ATT_ERR = _take(3)
# position loop
X_POS_COMP = _take()
X_POS_INT = _take(3)
X_POS_TRANSFER = _take(3)
X_ACC_CMD = _take(3)
X_POS_SAT = _take()
# gains in use, and their slew
X_GAINS = _take(N_GAINS)
X_SLEW_FROM = _take(N_GAINS)
X_SLEW_TO = _take(N_GAINS)
X_SLEW_FRACTION = _take()
X_SLEW_DURATION = _take()
# the compensation blend
X_BLEND_WEIGHT = _take()
X_BLEND_DURATION = _take()
X_BLEND_FROM = _take(3)
# what a tick derives from dt, the motor lag and two gains, kept while they stay the same
# (loops.hand_over_decay, motor_alpha, tan_tilt, yaw_setpoint_trig); a key of 0 (a zeroed state)
# matches no dt, lag or tilt limit, and X_YAW_SP_OK = 0 means not computed yet
X_DECAY_DT, X_ATT_DECAY, X_POS_DECAY = _take(), _take(), _take()  # the hand-over terms' decay per tick
X_ALPHA_DT, X_ALPHA_TAU, X_MOTOR_ALPHA = _take(), _take(), _take()  # 1 − exp(−dt/τ): a tick of the motor lag
X_TILT_KEY, X_TAN_TILT = _take(), _take()  # tan of the tilt limit (G_TILT, deg) it was computed for
X_YAW_SP_OK, X_YAW_SP_KEY, X_COS_YAW_SP, X_SIN_YAW_SP = _take(), _take(), _take(), _take()
N_X = _size()

# -- parameters -------------------------------------------------------------------------------
P_MASS, P_JX, P_JY, P_JZ, P_ARM_AXIS, P_YAW_K, P_TMIN, P_TMAX, P_MOTOR_TAU = range(9)
P_OBS_KIND, P_OBS_H, P_OBS_C, P_OBS_EPS = 9, 10, 11, 12
P_POS_KIND, P_POS_H, P_POS_C, P_POS_EPS = 13, 14, 15, 16
P_RAW_INPUT, P_COMMANDED_INPUT, P_LAG_MODEL_TAU = 17, 18, 19
P_DRAG_LXY, P_DRAG_QXY, P_DRAG_LZ, P_DRAG_QZ = 20, 21, 22, 23
P_INDI_W = 24  # INDI's filter natural frequency, rad/s (2π × the cutoff)
P_INDI_SYNC_TAU = 25  # INDI's synchronisation lag on its torque estimate, s (0: none)
N_P = 26

# -- setpoint ---------------------------------------------------------------------------------
S_MODE, S_POS, S_VEL, S_YAW, S_ATT, S_THRUST_FRACTION = 0, 1, 4, 7, 8, 11  # mode: 0 position, 1 attitude
N_S = 12

# -- measurement (sim.sensors.Measurement order) ----------------------------------------------
M_T, M_ROLL, M_PITCH, M_YAW, M_P, M_Q, M_R, M_PN, M_PE, M_PD, M_VN, M_VE, M_VD = range(13)
N_M = 13

# -- what a tick reports (bit flags) ----------------------------------------------------------
F_SENSOR = 1  # implausible measurement: baseline on the last good one
F_ATT_DIVERGED = 2
F_POS_DIVERGED = 4
F_ATT_COMP_OFF = 8  # the attitude compensation was switched off by the sensor / attitude fault
F_POS_COMP_OFF = 16  # the position compensation was switched off by the sensor / attitude fault
F_POS_COMP_OFF_TRANS = 32  # ... by the translational divergence
