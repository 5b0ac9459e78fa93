"""The slots of the controller's float64 arrays, each declared once as an ordered table (sim/slots.py).

``X`` the controller state ``x``, ``P`` the parameters ``p``, ``S`` the setpoint ``s``, ``MEASUREMENT``
the measurement ``m`` (sim/sensors.py, Measurement's order), ``OBS`` one axis observer's slots from
its base in ``x`` (and ``INDI`` the same slots as INDI reads them), ``GAINS`` the controller gains
from ``X_GAINS``. Every offset is derived from its table and bound to a module constant of the
field's name, which numba folds into the compiled code; no kernel indexes these arrays by a number
(``tests/control/test_kernel_layout.py``). Booleans are stored as 0.0 / 1.0.
"""
from __future__ import annotations

from sim.sensors import (M_ETA, M_P, M_PD, M_PE, M_PITCH, M_PN, M_POS, M_Q, M_R, M_RATE, M_ROLL,  # noqa: F401
                         M_T, M_VD, M_VE, M_VEL, M_VN, M_YAW, MEASUREMENT, N_M)
from sim.rigid_body import MOTORS
from sim.slots import Layout

# -- one axis observer: OBS_N slots from its base index --------------------------------------
OBS = Layout("axis observer")
O_ANGLE = OBS.slot("O_ANGLE")  # x̂₁
O_RATE = OBS.slot("O_RATE")  # x̂₂
O_EST = OBS.slot("O_EST")  # δ̂
# the lag-learning DHGO: τ̂, its input memory and û, its band-pass filters and averages
O_TAU = OBS.slot("O_TAU")
O_HAS_PREV = OBS.slot("O_HAS_PREV")
O_U_PREV = OBS.slot("O_U_PREV")
O_U_HAT = OBS.slot("O_U_HAT")
O_RATE_LP = OBS.slot("O_RATE_LP")
O_U_LP = OBS.slot("O_U_LP")
O_Y_HP = OBS.slot("O_Y_HP")
O_PHI_HP = OBS.slot("O_PHI_HP")
O_PHI2 = OBS.slot("O_PHI2")
O_SINCE = OBS.slot("O_SINCE")
OBS_N = OBS.size

# INDI (kernels/indi.py) reads the same slots otherwise: the first three as the observers do
# (O_RATE the filtered rate, O_EST δ̂ = η̈_f − u_f), O_TAU left alone (a later lag observer keeps τ̂)
INDI = Layout("INDI axis (the observer slots as INDI reads them)")
INDI.slot("O_ANGLE")
INDI.slot("O_RATE")
INDI.slot("O_EST")
INDI.slot("O_TAU")
I_ACCEL_F = INDI.slot("I_ACCEL_F")  # η̈_f
I_U_F = INDI.slot("I_U_F")  # u_f
I_U_F_RATE = INDI.slot("I_U_F_RATE")  # du_f/dt
I_PRIMED = INDI.slot("I_PRIMED")  # 1 once the filters started
I_U_SYNC = INDI.slot("I_U_SYNC")  # u through the synchronisation lag (matched to the measurement delay)
INDI_SLOTS = INDI.size

# observer kinds (p[P_OBS_KIND], p[P_POS_KIND]); INDI is an attitude kind only
KIND_DHGO, KIND_SAT, KIND_ESO, KIND_LAG, KIND_INDI = 0, 1, 2, 3, 4
KIND_CODES = {"dhgo": KIND_DHGO, "dhgo-sat": KIND_SAT, "eso": KIND_ESO, "dhgo-lag": KIND_LAG, "indi": KIND_INDI}

# -- controller gains in use (slewed): N_GAINS values from X_GAINS, in this order ----------------
SLEW_GAINS = ("att_kp", "rate_kd", "rate_ki", "yaw_kp", "yaw_kd", "yaw_ki", "pos_kp", "pos_kd", "pos_ki", "tilt_max")
GAINS = Layout("controller gains")
G_ATT_KP, G_RATE_KD, G_RATE_KI, G_YAW_KP, G_YAW_KD, G_YAW_KI = GAINS.slots(
    "G_ATT_KP", "G_RATE_KD", "G_RATE_KI", "G_YAW_KP", "G_YAW_KD", "G_YAW_KI")
G_POS_KP, G_POS_KD, G_POS_KI = GAINS.slots("G_POS_KP", "G_POS_KD", "G_POS_KI")
G_TILT = GAINS.slot("G_TILT")  # the tilt limit, deg
N_GAINS = GAINS.size

# -- the controller state x -------------------------------------------------------------------
X = Layout("controller state")
X_OBS_ROLL = X.slot("X_OBS_ROLL", record=OBS)  # the attitude observers
X_OBS_PITCH = X.slot("X_OBS_PITCH", record=OBS)
X_OBS_YAW = X.slot("X_OBS_YAW", record=OBS)
X_POS_OBS_N = X.slot("X_POS_OBS_N", record=OBS)  # the translational observers
X_POS_OBS_E = X.slot("X_POS_OBS_E", record=OBS)
X_POS_OBS_D = X.slot("X_POS_OBS_D", record=OBS)
X_OBS = X.span("X_OBS", "X_OBS_ROLL", "X_OBS_YAW")  # axis i's observer at X_OBS + i * OBS_N
X_POS_OBS = X.span("X_POS_OBS", "X_POS_OBS_N", "X_POS_OBS_D")
X_POS_RUNNING = X.slot("X_POS_RUNNING")  # s since the translational observer's reset
X_EST = X.slot("X_EST", 3)  # δ̂ (rad/s²)
X_APPLIED = X.slot("X_APPLIED", 3)  # what the compensation cancels (δ̂ through the blend)
X_ETA = X.slot("X_ETA", 3)
X_ETA_DOT = X.slot("X_ETA_DOT", 3)
X_ETA_REF = X.slot("X_ETA_REF", 3)
X_THRUST = X.slot("X_THRUST")  # achieved collective (N)
X_CMD = X.slot("X_CMD", record=MOTORS)  # motor commands (N, sim.rigid_body's motor order)
X_TORQUE_LAG = X.slot("X_TORQUE_LAG", 3)  # applied torque through the nominal lag (N·m)
X_THRUST_LAG = X.slot("X_THRUST_LAG")  # collective through the nominal lag (N)
X_OBS_FRESH = X.slot("X_OBS_FRESH")
X_REINIT = X.slot("X_REINIT")
X_TRANS_FRESH = X.slot("X_TRANS_FRESH")
X_TRANS_REINIT = X.slot("X_TRANS_REINIT")
X_HAS_GOOD = X.slot("X_HAS_GOOD")
X_GOOD = X.slot("X_GOOD", record=MEASUREMENT)  # last plausible measurement
X_POS_EST = X.slot("X_POS_EST", 3)  # δ̂_p (m/s²)
X_ACCEL_APPLIED = X.slot("X_ACCEL_APPLIED", 3)
X_AIR_LP = X.slot("X_AIR_LP", 2)  # δ̂_p,h through the wind reading's low-pass
X_WIND_GUESS = X.slot("X_WIND_GUESS", 2)
X_WIND_CACHED = X.slot("X_WIND_CACHED")  # 1: X_WIND holds this tick's wind estimate
X_WIND = X.slot("X_WIND", parts=("X_WIND_N", "X_WIND_E", "X_WIND_VALID"))
X_WIND_N, X_WIND_E, X_WIND_VALID = X.parts("X_WIND")
# attitude loop
X_ATT_COMP = X.slot("X_ATT_COMP")
X_ATT_INT = X.slot("X_ATT_INT", 3)
X_ATT_TRANSFER = X.slot("X_ATT_TRANSFER", 3)
X_ATT_SAT = X.slot("X_ATT_SAT", 3)
X_ATT_U = X.slot("X_ATT_U", 3)
X_ATT_ERR = X.slot("X_ATT_ERR", 3)
# position loop
X_POS_COMP = X.slot("X_POS_COMP")
X_POS_INT = X.slot("X_POS_INT", 3)
X_POS_TRANSFER = X.slot("X_POS_TRANSFER", 3)
X_ACC_CMD = X.slot("X_ACC_CMD", 3)
X_POS_SAT = X.slot("X_POS_SAT")
# gains in use, and their slew
X_GAINS = X.slot("X_GAINS", record=GAINS)
X_SLEW_FROM = X.slot("X_SLEW_FROM", record=GAINS)
X_SLEW_TO = X.slot("X_SLEW_TO", record=GAINS)
X_SLEW_FRACTION = X.slot("X_SLEW_FRACTION")
X_SLEW_DURATION = X.slot("X_SLEW_DURATION")
# the compensation blend
X_BLEND_WEIGHT = X.slot("X_BLEND_WEIGHT")
X_BLEND_DURATION = X.slot("X_BLEND_DURATION")
X_BLEND_FROM = X.slot("X_BLEND_FROM", 3)
# what a tick derives from dt, the motor lag and two gains, kept while they stay the same
# (loops.hand_over_decay, motor_alpha, tan_tilt, yaw_setpoint_trig); a key of 0 (a zeroed state)
# matches no dt, lag or tilt limit, and X_YAW_SP_OK = 0 means not computed yet
X_DECAY_DT = X.slot("X_DECAY_DT")  # the hand-over terms' decay per tick, for this dt
X_ATT_DECAY = X.slot("X_ATT_DECAY")
X_POS_DECAY = X.slot("X_POS_DECAY")
X_ALPHA_DT = X.slot("X_ALPHA_DT")  # 1 − exp(−dt/τ): a tick of the motor lag, for this dt and τ
X_ALPHA_TAU = X.slot("X_ALPHA_TAU")
X_MOTOR_ALPHA = X.slot("X_MOTOR_ALPHA")
X_TILT_KEY = X.slot("X_TILT_KEY")  # tan of the tilt limit (G_TILT, deg) it was computed for
X_TAN_TILT = X.slot("X_TAN_TILT")
X_YAW_SP_OK = X.slot("X_YAW_SP_OK")
X_YAW_SP_KEY = X.slot("X_YAW_SP_KEY")
X_COS_YAW_SP = X.slot("X_COS_YAW_SP")
X_SIN_YAW_SP = X.slot("X_SIN_YAW_SP")
N_X = X.size

# -- parameters p -----------------------------------------------------------------------------
P = Layout("controller parameters")
# the airframe as the controller models it
P_MASS, P_JX, P_JY, P_JZ, P_ARM_AXIS, P_YAW_K, P_TMIN, P_TMAX, P_MOTOR_TAU = P.slots(
    "P_MASS", "P_JX", "P_JY", "P_JZ", "P_ARM_AXIS", "P_YAW_K", "P_TMIN", "P_TMAX", "P_MOTOR_TAU")
# the attitude observer
P_OBS_KIND, P_OBS_H, P_OBS_C, P_OBS_EPS = P.slots(
    "P_OBS_KIND", "P_OBS_H", "P_OBS_C", "P_OBS_EPS")
# the translational observer
P_POS_KIND, P_POS_H, P_POS_C, P_POS_EPS = P.slots(
    "P_POS_KIND", "P_POS_H", "P_POS_C", "P_POS_EPS")
P_RAW_INPUT, P_COMMANDED_INPUT, P_LAG_MODEL_TAU = P.slots("P_RAW_INPUT", "P_COMMANDED_INPUT", "P_LAG_MODEL_TAU")
# the nominal drag (wind reading)
P_DRAG_LXY, P_DRAG_QXY, P_DRAG_LZ, P_DRAG_QZ = P.slots(
    "P_DRAG_LXY", "P_DRAG_QXY", "P_DRAG_LZ", "P_DRAG_QZ")
P_INDI_W = P.slot("P_INDI_W")  # INDI's filter natural frequency, rad/s (2π × the cutoff)
P_INDI_SYNC_TAU = P.slot("P_INDI_SYNC_TAU")  # INDI's synchronisation lag on its torque estimate, s (0: none)
N_P = P.size

# -- setpoint s -------------------------------------------------------------------------------
S = Layout("setpoint")
S_MODE = S.slot("S_MODE")  # 0 position, 1 attitude
S_POS = S.slot("S_POS", 3)  # NED (m)
S_VEL = S.slot("S_VEL", 3)  # velocity feed-forward (m/s)
S_YAW = S.slot("S_YAW")
S_ATT = S.slot("S_ATT", 3)  # attitude mode's roll, pitch, yaw (rad)
S_THRUST_FRACTION = S.slot("S_THRUST_FRACTION")
N_S = S.size

# -- the measurement m: sim/sensors.py's MEASUREMENT (M_*, N_M, imported above) -----------------

# -- what a tick reports (bit flags) ----------------------------------------------------------
F_SENSOR = 1  # implausible measurement: baseline on the last good one
F_ATT_DIVERGED = 2
F_POS_DIVERGED = 4
F_ATT_COMP_OFF = 8  # the attitude compensation was switched off by the sensor / attitude fault
F_POS_COMP_OFF = 16  # the position compensation was switched off by the sensor / attitude fault
F_POS_COMP_OFF_TRANS = 32  # ... by the translational divergence

# the tables, for the checks and for Python code that reads an array by name
LAYOUTS = {"x": X, "p": P, "s": S, "m": MEASUREMENT, "observer": OBS, "indi": INDI, "gains": GAINS}
