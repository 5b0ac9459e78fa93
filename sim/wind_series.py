"""The wind of a whole flight, for the compiled headless loops.

* ``series(model, dt_s, steps, position)``: what ``model.reset()`` then ``model.step(0, 0, p)``
  and ``steps`` calls ``model.step(t_k, dt_s, p)`` return (t_k accumulated as the Simulator does,
  ``t += dt``), at a fixed position ``p``: for the winds that depend on time alone. The seed's sines
  model is evaluated by a compiled loop, four steps at a time in lanes (``sim.sines.sines_at``, the
  kernel ``SinesWind.step`` calls: equal to the bit, and checked against the model's own ``step`` over
  its first CHECK_STEPS steps); the other models call their ``step``.
* ``dryden_hand_over(model, dt_s, steps, position)``: the Dryden wind depends on the altitude the
  vehicle flies at, so a compiled loop steps the filter itself (``sim.dryden.advance``, the very
  kernel ``DrydenWind.step`` calls, retuning as it does); this gives it the first sample, the
  filter's state and the normals.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from sim.lanes import LANES, lane, lanes
from sim.sines import sines_at
from sim.slots import Layout
from sim.wind import DrydenWind, SinesWind

CHECK_STEPS = 64  # a compiled series is checked against the model's own step over this many steps
# a row of a series (and of the mean wind): north, east, down (m/s)
WIND = Layout("wind row")
WIND_N, WIND_E, WIND_D = WIND.slots("WIND_N", "WIND_E", "WIND_D")


@njit(cache=True)
def _sines_series(along, cross, down, mean, axes, dt_s, steps, out):
    times = np.empty(steps + 1)  # t accumulated as the Simulator does (t += dt), not k·dt
    t = 0.0
    for k in range(steps + 1):
        if k > 0:
            t += dt_s
        times[k] = t
    k = 0
    while k + LANES <= steps + 1:  # four steps at a time in lanes, each the scalar sum to the bit
        n, e, d = sines_at(lanes(times[k], times[k + 1], times[k + 2], times[k + 3]), along, cross, down,
                           mean[WIND_N], mean[WIND_E], axes)
        for j in range(LANES):
            out[k + j, WIND_N], out[k + j, WIND_E], out[k + j, WIND_D] = lane(n, j), lane(e, j), lane(d, j)
        k += LANES
    for i in range(k, steps + 1):
        out[i, WIND_N], out[i, WIND_E], out[i, WIND_D] = sines_at(times[i], along, cross, down, mean[WIND_N],
                                                                  mean[WIND_E], axes)


def _stepped(model, dt_s: float, steps: int, p) -> np.ndarray:
    out = np.empty((steps + 1, WIND.size))
    model.reset()
    out[0] = model.step(0.0, 0.0, p)
    t, step = 0.0, model.step
    for k in range(1, steps + 1):
        t += dt_s
        out[k] = step(t, dt_s, p)
    return out


def series(model, dt_s: float, steps: int, position_ned_m) -> np.ndarray:
    """(steps + 1, 3) wind vectors (NED, m/s): row 0 at t = 0, row k after the k-th step."""
    p = tuple(position_ned_m)
    out = None
    if type(model) is SinesWind:
        out = np.empty((steps + 1, WIND.size))
        model.reset()
        along, cross, down = model._rows
        _sines_series(along, cross, down, np.array(model.mean_ned_m_s), model._axes, dt_s, steps, out)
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
