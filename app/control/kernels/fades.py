"""The compensation blend and the gain slew as numba kernels over the controller state ``x``
(app/control/gain_change.py documents them): a fade of what is cancelled from its value at a switch
to the live δ̂, and a linear slew of the controller gains in use (x[X_GAINS]) to new ones.
"""
from __future__ import annotations

from sim.kernel import kernel

from app.control.kernels.layout import (N_GAINS, X_APPLIED, X_BLEND_DURATION, X_BLEND_FROM, X_BLEND_WEIGHT, X_GAINS,
                                        X_SLEW_DURATION, X_SLEW_FRACTION, X_SLEW_FROM, X_SLEW_TO)


@kernel
def lerp(start, end, fraction):
    """start + fraction·(end − start): where a fade or slew is at ``fraction`` of the way."""
    return start + fraction * (end - start)


@kernel
def advance_fraction(fraction, dt_s, duration_s):
    """A fade's or slew's fraction after dt_s more of duration_s (at most 1)."""
    return min(1.0, fraction + dt_s / duration_s)


@kernel
def blend_start(x, duration_s):
    """Fade what is cancelled from its value now (x[X_APPLIED]) to the live δ̂ over duration_s."""
    for i in range(3):
        x[X_BLEND_FROM + i] = x[X_APPLIED + i]
    x[X_BLEND_DURATION] = duration_s
    x[X_BLEND_WEIGHT] = 0.0


@kernel
def blend_cancel(x):
    x[X_BLEND_WEIGHT] = 1.0
    x[X_BLEND_DURATION] = 0.0


@kernel
def blend_apply(x, e0, e1, e2, dt_s):
    """Advance the fade by dt_s; the estimate to cancel this tick, into x[X_APPLIED:+3]."""
    if x[X_BLEND_WEIGHT] < 1.0:
        w = advance_fraction(x[X_BLEND_WEIGHT], dt_s, x[X_BLEND_DURATION])
        x[X_BLEND_WEIGHT] = w
        f = X_BLEND_FROM
        e0 = lerp(x[f], e0, w)
        e1 = lerp(x[f + 1], e1, w)
        e2 = lerp(x[f + 2], e2, w)
    x[X_APPLIED], x[X_APPLIED + 1], x[X_APPLIED + 2] = e0, e1, e2
    return e0, e1, e2


@kernel
def slew_start(x, target, duration_s):
    """Controller gains go linearly from their value now to ``target`` over duration_s."""
    same = True
    f = x[X_SLEW_FRACTION]
    for i in range(N_GAINS):
        cur = lerp(x[X_SLEW_FROM + i], x[X_SLEW_TO + i], f)
        x[X_SLEW_FROM + i] = cur
        x[X_SLEW_TO + i] = target[i]
        if cur != target[i]:
            same = False
    x[X_SLEW_DURATION] = duration_s
    x[X_SLEW_FRACTION] = 1.0 if same else 0.0


@kernel
def slew_step(x, dt_s):
    """Advance a running slew by dt_s and put the gains of this tick in use (x[X_GAINS])."""
    f = advance_fraction(x[X_SLEW_FRACTION], dt_s, x[X_SLEW_DURATION])
    x[X_SLEW_FRACTION] = f
    for i in range(N_GAINS):
        x[X_GAINS + i] = lerp(x[X_SLEW_FROM + i], x[X_SLEW_TO + i], f)
