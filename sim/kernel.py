"""How the per-step maths is compiled: the one numba decorator of the simulator's and the firmware's kernels.

Importing this module first points numba's cache at a folder named by a content hash of every source
file of compiled code (``sim.compile_cache``), so an edited kernel recompiles its callers in other
files too; every module that compiles with ``cache=True`` imports it before its first decorator.
"""
from __future__ import annotations

from sim import compile_cache

CACHE_DIR = compile_cache.ensure()  # before numba decorates anything; None: no writable folder, no cache

from numba import njit  # noqa: E402


def kernel(fn=None, *, nogil: bool = False):
    """``numba.njit(cache=True)`` without numba's reference counting (its ``_nrt=False`` option).

    A kernel runs at least once per vehicle-step on arrays its caller owns. With reference counting,
    numba increments and decrements every array argument of every call atomically: in the compiled
    hover loop that was about a third of a step (NRT_incref/NRT_decref in a ``perf`` profile). So a
    kernel may read and write arrays but never allocate or return one; scratch arrays come from its
    caller (an ordinary ``njit`` function or Python), as in ``app.headless.hover_loop.fly_loop``.
    """
    decorate = njit(cache=CACHE_DIR is not None, nogil=nogil, _nrt=False)
    return decorate if fn is None else decorate(fn)


def compiled(fn=None, *, nogil: bool = False):
    """``numba.njit(cache=True)`` with reference counting, in the same cache as ``kernel``: for a
    compiled loop that allocates its arrays."""
    decorate = njit(cache=CACHE_DIR is not None, nogil=nogil)
    return decorate if fn is None else decorate(fn)
