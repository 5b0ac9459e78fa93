"""A wind model's output for a whole flight at once, for the compiled headless loop.

``series(model, dt_s, steps, position)`` returns what ``model.reset()`` then ``model.step(0, 0, p)``
and ``steps`` calls ``model.step(t_k, dt_s, p)`` return (t_k accumulated as the Simulator does,
``t += dt``), at a fixed position ``p``. The seed's sines model is evaluated by a compiled loop
(the same sums in the same order as ``SinesWind.step``: equal to the bit), and so is the Dryden
filter once tuned (same recursion, same noise stream); each compiled series is checked against the
model's own ``step`` over its first CHECK_STEPS steps, and the other models call their ``step``.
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


@njit(cache=True)
def _dryden_series(coef, xs, noise, mean, axes, out, first):
    """Rows first.. of the tuned Dryden filter (DrydenWind.step after its tuning), 5 normals a step."""
    au, bu, av, dv, v11, v21, v22, aw, dw, w11, w21, w22, su, sv1, sv2, sw1, sw2 = (
        coef[0], coef[1], coef[2], coef[3], coef[4], coef[5], coef[6], coef[7], coef[8], coef[9], coef[10],
        coef[11], coef[12], coef[13], coef[14], coef[15], coef[16])
    xu, v1, v2, w1, w2 = xs[0], xs[1], xs[2], xs[3], xs[4]
    i = 0
    for k in range(first, out.shape[0]):
        n1 = noise[i + 1]
        n3 = noise[i + 3]
        xu = au * xu + bu * noise[i]
        v2 = av * (dv * v1 + v2) + v21 * n1 + v22 * noise[i + 2]
        v1 = av * v1 + v11 * n1
        w2 = aw * (dw * w1 + w2) + w21 * n3 + w22 * noise[i + 4]
        w1 = aw * w1 + w11 * n3
        i += 5
        u = su * xu
        v = sv1 * v1 + sv2 * v2
        out[k, 0] = mean[0] + u * axes[0] + v * axes[2]
        out[k, 1] = mean[1] + u * axes[1] + v * axes[3]
        out[k, 2] = sw1 * w1 + sw2 * w2


def _stepped(model, dt_s: float, steps: int, p) -> np.ndarray:
    out = np.empty((steps + 1, 3))
    model.reset()
    out[0] = model.step(0.0, 0.0, p)
    t, step = 0.0, model.step
    for k in range(1, steps + 1):
        t += dt_s
        out[k] = step(t, dt_s, p)
    return out


def _dryden(model, dt_s: float, steps: int, p) -> np.ndarray | None:
    """The Dryden series compiled after two steps of the model itself (None: it has changed shape)."""
    try:
        out = np.empty((steps + 1, 3))
        model.reset()
        out[0] = model.step(0.0, 0.0, p)
        out[1] = model.step(dt_s, dt_s, p)
        need = 5 * (steps - 1)
        blocks = [np.asarray(model._noise[model._i:], dtype=np.float64)]
        have = len(blocks[0])
        while have < need:
            b = model._rng.standard_normal(model._BLOCK_STEPS * model._NOISE_PER_STEP)
            blocks.append(b)
            have += len(b)
        axes = np.array([model._an, model._ae, model._cn, model._ce])
        _dryden_series(np.array(model._coef, dtype=np.float64), np.array(model._state, dtype=np.float64),
                       np.concatenate(blocks)[:need], np.array(model.mean_ned_m_s), axes, out, 2)
        return out
    except (AttributeError, TypeError, ValueError, IndexError):
        return None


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
    elif type(model) is DrydenWind and steps >= 2:
        out = _dryden(model, dt_s, steps, p)
    if out is not None:
        check = _stepped(type(model)(model.config), dt_s, min(steps, CHECK_STEPS), p)
        if np.array_equal(out[:len(check)], check):
            return out
    return _stepped(model, dt_s, steps, p)
