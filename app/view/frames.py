"""NED/FRD (the flight code's frames) → viser's Z-up world: the one conversion used by the 3D view.

viser's world is right-handed with +Z up; gustguard draws it as ENU: x = east, y = north, z = up.
The quadrotor model is built in its own body frame FRD (x front, y right, z down), so a body
attitude ``q_wxyz`` (FRD → NED) becomes a viser orientation by composing with the same
NED → ENU rotation. Nothing else in the view converts frames.
"""
from __future__ import annotations

import math

import numpy as np

# Rows: viser (east, north, up) from NED (north, east, down). A proper rotation (det = +1):
# 180° about the axis (1, 1, 0)/√2.
NED_TO_VISER = np.array([[0.0, 1.0, 0.0],
                         [1.0, 0.0, 0.0],
                         [0.0, 0.0, -1.0]])
_Q_NED_TO_VISER = (0.0, math.sqrt(0.5), math.sqrt(0.5), 0.0)  # the same rotation as a w-first quaternion


def ned_to_viser(points_ned: np.ndarray | tuple) -> np.ndarray:
    """Vectors or points in NED (shape (3,) or (..., 3)) expressed in viser's Z-up world."""
    return np.asarray(points_ned, dtype=float) @ NED_TO_VISER.T


def attitude_to_viser(q_wxyz_frd_to_ned) -> tuple[float, float, float, float]:
    """The viser orientation (w-first) of a body drawn in FRD whose attitude is ``q_wxyz`` (FRD → NED)."""
    q = _normalised(q_wxyz_frd_to_ned)
    return _quat_mul(_Q_NED_TO_VISER, q)


def body_to_ned(q_wxyz_frd_to_ned, vector_frd) -> np.ndarray:
    """Rotate a body-frame (FRD) vector into NED with the attitude quaternion."""
    w, x, y, z = _normalised(q_wxyz_frd_to_ned)
    r = np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])
    return r @ np.asarray(vector_frd, dtype=float)


def _normalised(q) -> tuple[float, float, float, float]:
    w, x, y, z = (float(v) for v in q)
    n = math.sqrt(w * w + x * x + y * y + z * z)
    if not math.isfinite(n) or n < 1e-12:
        return (1.0, 0.0, 0.0, 0.0)
    return (w / n, x / n, y / n, z / n)


def _quat_mul(a, b) -> tuple[float, float, float, float]:
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw)
