"""The bumpless hand-over between an observer's estimate and a loop's integrator, shared by the
attitude and the position loop: what the loop cancels stays continuous at the switch.

The numba kernels ``app.control.kernels.loops.hand_over`` (and the two loops' switches) are its one copy.
"""
from __future__ import annotations

from app.control.kernels.loops import hand_over, set_attitude_compensation, set_position_compensation  # noqa: F401
