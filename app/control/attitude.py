"""Attitude control, paper eq. 26–27 with the sign made consistent.

Per axis: r = K_p (η_ref − η) (limited to a maximum rate), e_c = r − η̇ and
- compensation on:  u = K_d e_c − δ̂      (η̈ = u + δ, so cancelling δ needs −δ̂; the paper prints +δ̂)
- compensation off: u = K_d e_c + K_i ∫e_c dt   (the classic PID baseline, same K_p, K_d)
Switching is bumpless: off→on hands the integrator's value over to a term that decays
while −δ̂ takes over; on→off starts the integrator at −δ̂.

The loop is the numba kernel ``app.control.kernels.loops.attitude_update`` over the firmware's
state vector (its one copy); this module names its limits.
"""
from __future__ import annotations

from app.control.kernels.loops import (BUMPLESS_TAU_S, INTEGRATOR_LIMIT_ROLL_PITCH_RAD_S2,  # noqa: F401
                                       INTEGRATOR_LIMIT_YAW_RAD_S2, RATE_LIMIT_ROLL_PITCH_RAD_S, RATE_LIMIT_YAW_RAD_S,
                                       attitude_update, set_attitude_compensation)

# rate-command limits, as autopilots have them (PX4 MC_ROLLRATE_MAX 220 °/s; yaw kept gentler):
# without them a large yaw step (a survey turn) winds up the yaw integrator
RATE_LIMIT_RAD_S = (RATE_LIMIT_ROLL_PITCH_RAD_S, RATE_LIMIT_ROLL_PITCH_RAD_S, RATE_LIMIT_YAW_RAD_S)
# about the roll/pitch authority of the airframe (one side at full thrust, the other idle): a
# tighter clamp starves the PID baseline at survey airspeeds (17 m/s into wind needs ~67 rad/s²)
INTEGRATOR_LIMIT_RAD_S2 = (INTEGRATOR_LIMIT_ROLL_PITCH_RAD_S2, INTEGRATOR_LIMIT_ROLL_PITCH_RAD_S2,
                           INTEGRATOR_LIMIT_YAW_RAD_S2)  # yaw authority is only ~8 rad/s²
