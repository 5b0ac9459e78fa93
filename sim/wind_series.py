"""The wind of a whole flight, for the compiled headless loops.

* ``series(model, dt_s, steps, position)``: what ``model.reset()`` then ``model.step(0, 0, p)``
  and ``steps`` calls ``model.step(t_k, dt_s, p)`` return (t_k accumulated as the Simulator does,
  ``t += dt``), at a fixed position ``p``: for the winds that depend on time alone. The seed's sines
  model is evaluated by a compiled loop (the same sums in the same order as ``SinesWind.step``: equal
  to the bit, and checked against the model's own ``step`` over its first CHECK_STEPS steps); the
  other models call their ``step``.
* ``dryden_hand_over(model, dt_s, steps, position)``: the Dryden wind depends on the altitude the
  vehicle flies at, so a compiled loop steps the filter itself (``sim.dryden.advance``, the very
  kernel ``DrydenWind.step`` calls, retuning as it does); this gives it the first sample, the
  filter's state and the normals.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from sim.wind import DrydenWind, SinesWind

CHECK_STEPS = 64  # a compiled series is checked against the model's own step over this many steps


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


def _stepped(model, dt_s: float, steps: int, p) -> np.ndarray:
    out = np.empty((steps + 1, 3))
    model.reset()
    out[0] = model.step(0.0, 0.0, p)
    t, step = 0.0, model.step
    for k in range(1, steps + 1):
        t += dt_s
        out[k] = step(t, dt_s, p)
    return out


def _components(c) -> np.ndarray:
    return np.array(c, dtype=np.float64).reshape(-1, 3)


def series(model, dt_s: float, steps: int, position_ned_m) -> np.ndarray:
    """(steps + 1, 3) wind vectors (NED, m/s): row 0 at t = 0, row k after the k-th step."""
    p = tuple(position_ned_m)
    out = None
    if type(model) is SinesWind:
        out = np.empty((steps + 1, 3))
        model.reset()
        axes = np.array([model._an, model._ae, model._cn, model._ce])
        _sines_series(_components(model.components_along), _components(model.components_cross),
                      _components(model.components_down), np.array(model.mean_ned_m_s), axes, dt_s, steps, out)
    if out is not None:
        check = _stepped(type(model)(model.config), dt_s, min(steps, CHECK_STEPS), p)
        if np.array_equal(out[:len(check)], check):
            return out
    return _stepped(model, dt_s, steps, p)


def dryden_hand_over(model: DrydenWind, dt_s: float, steps: int,
                     position_ned_m) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(first, filter, normals) for a flight of ``steps`` steps that starts at ``position_ned_m``:
    ``first`` (1, 3) the wind at t = 0 as ``Simulator.reset`` samples it (``step(0, 0, p)``), then
    ``model.hand_over(dt_s, steps)``. Step k's wind after it is ``advance(filter, normals, 5 k, h)``
    at the altitude h the step ended at."""
    model.reset()
    first = np.array([model.step(0.0, 0.0, tuple(position_ned_m))])
    dw, noise = model.hand_over(dt_s, steps)
    return first, dw, noise
