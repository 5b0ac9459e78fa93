"""How the per-step maths is compiled: the one numba decorator of the simulator's and the firmware's kernels."""
from __future__ import annotations

from numba import njit


def kernel(fn=None, *, nogil: bool = False):
    """``numba.njit(cache=True)`` without numba's reference counting (its ``_nrt=False`` option).

    A kernel runs at least once per vehicle-step on arrays its caller owns. With reference counting,
    numba increments and decrements every array argument of every call atomically: in the compiled
    hover loop that was about a third of a step (NRT_incref/NRT_decref in a ``perf`` profile). So a
    kernel may read and write arrays but never allocate or return one; scratch arrays come from its
    caller (an ordinary ``njit`` function or Python), as in ``app.headless.hover_loop.fly_loop``.
    """
    decorate = njit(cache=True, nogil=nogil, _nrt=False)
    return decorate if fn is None else decorate(fn)
