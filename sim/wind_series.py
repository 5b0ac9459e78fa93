"""A wind model's output for a whole flight at once, for the compiled headless loop.

``series(model, dt_s, steps, position)`` returns what ``model.reset()`` then ``model.step(0, 0, p)``
and ``steps`` calls ``model.step(t_k, dt_s, p)`` return (t_k accumulated as the Simulator does,
``t += dt``), at a fixed position ``p``. The seed's sines model is evaluated by a compiled loop
(the same sums in the same order as ``SinesWind.step``: equal to the bit); the other models call
their own ``step``.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from sim.wind import SinesWind


@njit(cache=True)
def _sines_series(along, cross, down, mean, axes, dt_s, steps, out):
    t = 0.0
    for k in range(steps + 1):
        if k > 0:
            t += dt_s
        u = 0.0
        for i in range(along.shape[0]):
            u += along[i, 0] * math.sin(along[i, 1] * t + along[i, 2])
        v = 0.0
        for i in range(cross.shape[0]):
            v += cross[i, 0] * math.sin(cross[i, 1] * t + cross[i, 2])
        w = 0.0
        for i in range(down.shape[0]):
            w += down[i, 0] * math.sin(down[i, 1] * t + down[i, 2])
        out[k, 0] = mean[0] + u * axes[0] + v * axes[2]
        out[k, 1] = mean[1] + u * axes[1] + v * axes[3]
        out[k, 2] = w


def _components(c) -> np.ndarray:
    return np.array(c, dtype=np.float64).reshape(-1, 3)


def series(model, dt_s: float, steps: int, position_ned_m) -> np.ndarray:
    """(steps + 1, 3) wind vectors (NED, m/s): row 0 at t = 0, row k after the k-th step."""
    out = np.empty((steps + 1, 3))
    model.reset()
    if type(model) is SinesWind:
        axes = np.array([model._an, model._ae, model._cn, model._ce])
        _sines_series(_components(model.components_along), _components(model.components_cross),
                      _components(model.components_down), np.array(model.mean_ned_m_s), axes, dt_s, steps, out)
        return out
    p = tuple(position_ned_m)
    out[0] = model.step(0.0, 0.0, p)
    t, step = 0.0, model.step
    for k in range(1, steps + 1):
        t += dt_s
        out[k] = step(t, dt_s, p)
    return out
