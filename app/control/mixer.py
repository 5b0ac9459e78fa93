"""X-quadrotor mixer (PX4 motor order) with saturation that keeps roll/pitch authority before yaw.

Motors: 0 front-right (CCW), 1 rear-left (CCW), 2 front-left (CW), 3 rear-right (CW).
Thrust along body −z; torques body FRD.

The mixer is the numba kernel ``app.control.kernels.mixing.mix`` (parameters: kernels/layout.py).
"""
from __future__ import annotations

from app.control.kernels.mixing import mix  # noqa: F401  (the mixer's one copy)
