"""Position hold / waypoint tracking: PID on the navigation solution → desired
acceleration → collective thrust and roll/pitch references (yaw held).

Position compensation (``comp_pos``, DESIGN "Beyond the paper"): the acceleration command
becomes a_cmd = K_p e + K_d ė − δ̂_p, the translational observer's estimate replacing the
integrator. Switching is bumpless as on the attitude loop: off→on hands the integrator's
value to a term that decays while −δ̂_p takes over; on→off starts the integrator at −δ̂_p.
Off, the loop is today's PID, unchanged.

The loop is the numba kernel ``app.control.kernels.loops.position_update`` (its one copy).
"""
from __future__ import annotations

from app.control.kernels.loops import (POS_BUMPLESS_TAU_S, POS_INTEGRATOR_LIMIT_M_S2,  # noqa: F401
                                       position_update, set_position_compensation)
