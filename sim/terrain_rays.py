"""Ray casting onto a gridded terrain (``sim.terrain.Terrain``): the first point where each ray meets
the bilinear ground, vectorised over many rays.

Part of the plant (``sim/``): pure numpy, never imports ``app/``. ``terrain`` is read through its grid
(``north0_m``, ``east0_m``, ``north_max_m``, ``east_max_m``, ``cell_m``, ``h_min_m``, ``h_max_m``) and
``height_m``.
"""
from __future__ import annotations

from typing import Any

import numpy as np

from sim.terrain_config import positive

__all__ = ["intersect_rays"]


def intersect_rays(terrain, origins_ned: Any, directions_ned: Any,
                   step_m: float | None = None, tol_m: float = 1e-9
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Where rays ``origin + t*direction`` (t >= 0) first meet ``terrain``'s ground: origins and
    directions (N, 3) (broadcast).

    Returns ``(points (N, 3), hit (N,))``; points are NaN where ``hit`` is
    False.  Method: clip each ray to the grid box and to the height slab
    [h_min, h_max]; march in steps of ``step_m`` (default cell/2, along the
    ray) to the first sample at or below the ground; bisect the bracket to
    ``tol_m``.  Flat terrain is intersected analytically.
    """
    O, D = np.broadcast_arrays(np.asarray(origins_ned, dtype=float),
                               np.asarray(directions_ned, dtype=float))
    O = np.atleast_2d(O).reshape(-1, 3)
    D = np.atleast_2d(D).reshape(-1, 3).copy()
    if not (np.all(np.isfinite(O)) and np.all(np.isfinite(D))):
        raise ValueError("ray origins and directions must be finite")
    norm = np.linalg.norm(D, axis=1)
    if np.any(norm <= 0.0):
        raise ValueError("ray direction must be non-zero")
    D /= norm[:, None]
    N = O.shape[0]
    out = np.full((N, 3), np.nan)
    hit = np.zeros(N, dtype=bool)
    if N == 0:
        return out, hit
    step = 0.5 * terrain.cell_m if step_m is None else positive("step_m", step_m)

    # clip to the box [n0, n1] x [e0, e1] x [-h_max, -h_min] (NED d)
    lo = np.array([terrain.north0_m, terrain.east0_m, -terrain.h_max_m])
    hi = np.array([terrain.north_max_m, terrain.east_max_m, -terrain.h_min_m])
    t0 = np.zeros(N)
    t1 = np.full(N, np.inf)
    ok = np.ones(N, dtype=bool)
    for k in range(3):
        dk = D[:, k]
        ok_k = np.abs(dk) > 1e-15
        with np.errstate(divide="ignore", invalid="ignore"):
            ta = (lo[k] - O[:, k]) / dk
            tb = (hi[k] - O[:, k]) / dk
        tmin = np.where(ok_k, np.minimum(ta, tb), -np.inf)
        tmax = np.where(ok_k, np.maximum(ta, tb), np.inf)
        inside_k = (O[:, k] >= lo[k]) & (O[:, k] <= hi[k])
        ok &= ok_k | inside_k
        t0 = np.maximum(t0, tmin)
        t1 = np.minimum(t1, tmax)
    # a ray starting below the ground misses by definition
    ok &= ~(O[:, 2] > -terrain.height_m(O[:, 0], O[:, 1]))
    ok &= t0 <= t1

    if terrain.h_max_m == terrain.h_min_m:  # flat: the slab is the plane itself
        sel = ok & (D[:, 2] != 0.0)
        t = (-terrain.h_max_m - O[sel, 2]) / D[sel, 2]
        P = O[sel] + t[:, None] * D[sel]
        P[:, 2] = -terrain.h_max_m
        good = (t >= 0) & (P[:, 0] >= terrain.north0_m) & (P[:, 0] <= terrain.north_max_m) & (
            P[:, 1] >= terrain.east0_m) & (P[:, 1] <= terrain.east_max_m)
        idx = np.flatnonzero(sel)[good]
        out[idx] = P[good]
        hit[idx] = True
        return out, hit

    def f(idx: np.ndarray, t: np.ndarray) -> np.ndarray:
        # > 0: below ground; < 0: above
        P = O[idx] + t[..., None] * D[idx]
        return P[..., 2] + terrain.height_m(P[..., 0], P[..., 1])

    idx = np.flatnonzero(ok)
    ta, tb = t0[idx], t1[idx]
    fa = f(idx, ta)
    # already at/below ground where the ray enters the box: hit only if it
    # entered through the top of the slab exactly on the ground (f == 0)
    at_ground = fa >= 0.0
    enter_top = np.isclose(O[idx, 2] + ta * D[idx, 2], -terrain.h_max_m, atol=1e-9)
    exact = at_ground & enter_top & (fa <= 1e-9)
    if np.any(exact):
        out[idx[exact]] = O[idx[exact]] + ta[exact, None] * D[idx[exact]]
        hit[idx[exact]] = True
    keep = ~at_ground
    idx, ta, tb = idx[keep], ta[keep], tb[keep]

    # march in blocks of B samples per active ray
    B = 32
    lo_t = ta.copy()
    hi_t = np.full(idx.size, np.nan)
    cur = ta.copy()
    active = np.ones(idx.size, dtype=bool)
    while np.any(active):
        a = np.flatnonzero(active)
        ts = cur[a, None] + step * np.arange(1, B + 1)[None, :]
        ts = np.minimum(ts, tb[a, None])
        fs = f(idx[a][:, None], ts)
        below = fs >= 0.0
        anyb = below.any(axis=1)
        first = np.argmax(below, axis=1)
        # found a crossing
        fa_idx = a[anyb]
        k = first[anyb]
        hi_t[fa_idx] = ts[anyb, k]
        prev = np.where(k > 0, ts[anyb, np.maximum(k - 1, 0)], cur[fa_idx])
        lo_t[fa_idx] = prev
        active[fa_idx] = False
        # no crossing: advance, or stop at the end of the clipped segment
        na = a[~anyb]
        last = ts[~anyb, -1]
        done = last >= tb[na]
        active[na[done]] = False
        cur[na[~done]] = last[~done]

    found = np.isfinite(hi_t)
    idx, lo_t, hi_t = idx[found], lo_t[found], hi_t[found]
    if idx.size:
        t = _refine(f, idx, lo_t, hi_t, tol_m)
        out[idx] = O[idx] + t[:, None] * D[idx]
        hit[idx] = True
    return out, hit

def _refine(f, idx: np.ndarray, lo: np.ndarray, hi: np.ndarray, tol_m: float) -> np.ndarray:
    """Bracketed root of f on [lo, hi] (f(lo) < 0 <= f(hi)) per ray: Illinois
    regula falsi, which keeps the bracket (robust like bisection) and
    converges superlinearly on the piecewise-bilinear ground."""
    flo = f(idx, lo)
    fhi = f(idx, hi)
    t = hi.copy()
    done = np.abs(fhi) <= tol_m
    side = np.zeros(idx.size, dtype=np.int8)   # which end was kept last time
    for _ in range(100):
        a = np.flatnonzero(~done)
        if a.size == 0:
            break
        l, h, fl, fh = lo[a], hi[a], flo[a], fhi[a]
        x = (l * fh - h * fl) / (fh - fl)
        # fall back to bisection if the secant step degenerates
        bad = ~((x > l) & (x < h))
        x = np.where(bad, 0.5 * (l + h), x)
        fx = f(idx[a], x)
        t[a] = x
        conv = (np.abs(fx) <= tol_m) | (h - l <= tol_m)
        below = fx >= 0.0
        # below ground: new hi; else new lo.  Illinois: halve the f of the end kept twice.
        hi[a] = np.where(below, x, h)
        fhi[a] = np.where(below, fx, np.where(side[a] == -1, 0.5 * fh, fh))
        lo[a] = np.where(below, l, x)
        flo[a] = np.where(below, np.where(side[a] == 1, 0.5 * fl, fl), fx)
        side[a] = np.where(below, 1, -1)
        done[a] = conv
    return t
