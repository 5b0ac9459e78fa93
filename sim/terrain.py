"""The world's ground: a synthetic, seedable river-basin height field.

Part of the plant (``sim/``): pure numpy, never imports ``app/``.

Frame: world NED, metres.  A terrain height ``h`` (up positive) is the point
``d = -h``.  The NED origin is at ground level at home, so by default the field
is shifted so that ``height_m(*home_ne) == 0`` (``TerrainConfig.home_ne``).

The basin (``TerrainConfig``):

* a valley whose axis runs north-south at ``river_east_m``, with a flat-ish
  floor of width ``valley_floor_width_m`` and sides rising at ``valley_side_slope``
  (rise/run), smoothly rounded;
* a gentle down-valley fall of ``down_valley_slope`` per metre towards +north;
* a meandering river channel (sinusoidal centreline with a seeded phase) of
  width ``channel_width_m`` and depth ``channel_depth_m``, with low natural
  levees (``bank_height_m``) along both banks;
* seeded smooth relief: a sum of random plane waves (wavelengths 60-400 m) with
  RMS ``relief_amplitude_m``.

The field is sampled on a regular grid (``cell_m``) and interpolated bilinearly.
Outside the grid ``height_m`` clamps to the nearest edge value; rays only hit
the ground inside the grid (``ray_intersect`` returns None otherwise).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["TerrainConfig", "Terrain"]


def _finite(name: str, v: float) -> float:
    v = float(v)
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {v!r}")
    return v


def _positive(name: str, v: float) -> float:
    v = _finite(name, v)
    if v <= 0.0:
        raise ValueError(f"{name} must be positive, got {v!r}")
    return v


def _nonneg(name: str, v: float) -> float:
    v = _finite(name, v)
    if v < 0.0:
        raise ValueError(f"{name} must be >= 0, got {v!r}")
    return v


@dataclass(frozen=True)
class TerrainConfig:
    """Synthetic river basin.  All lengths in metres; slopes are rise/run."""

    north_min_m: float = -500.0
    north_max_m: float = 500.0
    east_min_m: float = -500.0
    east_max_m: float = 500.0
    cell_m: float = 2.0
    relief_amplitude_m: float = 2.0        # RMS of the seeded smooth relief
    relief_waves: int = 12
    valley_side_slope: float = 0.06
    valley_floor_width_m: float = 120.0
    down_valley_slope: float = 0.002       # fall per metre towards +north
    river_east_m: float = 60.0             # mean east position of the river
    meander_amplitude_m: float = 35.0
    meander_wavelength_m: float = 320.0
    channel_width_m: float = 24.0
    channel_depth_m: float = 2.5
    bank_height_m: float = 0.6             # natural levee height above the floodplain
    home_ne: tuple[float, float] = (0.0, 0.0)
    zero_at_home: bool = True
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("north_min_m", "north_max_m", "east_min_m", "east_max_m",
                     "valley_side_slope", "down_valley_slope", "river_east_m"):
            _finite(name, getattr(self, name))
        if not self.north_max_m > self.north_min_m:
            raise ValueError("north_max_m must be greater than north_min_m")
        if not self.east_max_m > self.east_min_m:
            raise ValueError("east_max_m must be greater than east_min_m")
        for name in ("cell_m", "meander_wavelength_m", "channel_width_m"):
            _positive(name, getattr(self, name))
        for name in ("relief_amplitude_m", "valley_floor_width_m", "meander_amplitude_m",
                     "channel_depth_m", "bank_height_m"):
            _nonneg(name, getattr(self, name))
        if self.cell_m > min(self.north_max_m - self.north_min_m,
                             self.east_max_m - self.east_min_m):
            raise ValueError("cell_m must be smaller than the terrain extent")
        if int(self.relief_waves) != self.relief_waves or self.relief_waves < 0:
            raise ValueError(f"relief_waves must be a non-negative integer, got {self.relief_waves!r}")
        if len(tuple(self.home_ne)) != 2:
            raise ValueError("home_ne must be a (north, east) pair")
        object.__setattr__(self, "home_ne", (_finite("home_n", self.home_ne[0]),
                                             _finite("home_e", self.home_ne[1])))
        object.__setattr__(self, "seed", int(self.seed))


def _smooth_abs(x: np.ndarray, eps: float) -> np.ndarray:
    return np.sqrt(x * x + eps * eps)


def _smooth_ramp(z: np.ndarray, r: float) -> np.ndarray:
    """max(z, 0), rounded over a width ~r."""
    return 0.5 * (z + np.sqrt(z * z + r * r))


class Terrain:
    """Height field on a regular grid with bilinear interpolation.

    Build with ``Terrain(TerrainConfig(...))`` (river basin), ``Terrain.flat()``
    or ``Terrain.from_grid(...)``.  Attributes: ``north0_m``, ``east0_m``,
    ``cell_m``, ``heights`` (rows = north, cols = east, read-only),
    ``h_min_m``, ``h_max_m``, ``config`` (None unless built from a config).
    """

    def __init__(self, config: TerrainConfig | None = None) -> None:
        cfg = TerrainConfig() if config is None else config
        if not isinstance(cfg, TerrainConfig):
            raise ValueError("config must be a TerrainConfig")
        self.config = cfg
        rng = np.random.default_rng(cfg.seed)
        self._meander_phase = float(rng.uniform(0.0, 2.0 * math.pi))
        # second, weaker harmonic makes the meanders less regular
        self._meander2 = (float(rng.uniform(0.15, 0.35)), float(rng.uniform(0.0, 2.0 * math.pi)))
        m = int(cfg.relief_waves)
        lam = rng.uniform(60.0, 400.0, m)
        ang = rng.uniform(0.0, 2.0 * math.pi, m)
        self._waves_k = np.stack([np.cos(ang), np.sin(ang)], axis=1) * (2.0 * math.pi / lam)[:, None]
        self._waves_a = rng.uniform(0.5, 1.0, m) * lam / 400.0  # longer waves stronger
        self._waves_phi = rng.uniform(0.0, 2.0 * math.pi, m)
        self._offset = 0.0
        n = np.arange(cfg.north_min_m, cfg.north_max_m + 0.5 * cfg.cell_m, cfg.cell_m)
        e = np.arange(cfg.east_min_m, cfg.east_max_m + 0.5 * cfg.cell_m, cfg.cell_m)
        N, E = np.meshgrid(n, e, indexing="ij")
        grid = self._analytic(N, E)
        if cfg.zero_at_home:
            self._set_grid(n[0], e[0], cfg.cell_m, grid)
            self._offset = float(self.height_m(*cfg.home_ne))
            grid = grid - self._offset
        self._set_grid(n[0], e[0], cfg.cell_m, grid)

    # --- construction helpers ---------------------------------------------
    def _set_grid(self, north0: float, east0: float, cell: float, heights: np.ndarray) -> None:
        h = np.array(heights, dtype=float)
        h.setflags(write=False)
        self.heights = h
        self.north0_m = float(north0)
        self.east0_m = float(east0)
        self.cell_m = float(cell)
        self.rows, self.cols = h.shape
        self.north_max_m = self.north0_m + (self.rows - 1) * self.cell_m
        self.east_max_m = self.east0_m + (self.cols - 1) * self.cell_m
        self.h_min_m = float(h.min())
        self.h_max_m = float(h.max())

    @classmethod
    def from_grid(cls, heights: Any, north0_m: float, east0_m: float, cell_m: float) -> "Terrain":
        """A terrain from an explicit height grid (rows = north, cols = east)."""
        h = np.asarray(heights, dtype=float)
        if h.ndim != 2 or h.shape[0] < 2 or h.shape[1] < 2:
            raise ValueError(f"heights must be a 2-D grid of at least 2x2, got shape {h.shape}")
        if not np.all(np.isfinite(h)):
            raise ValueError("heights must be finite")
        _positive("cell_m", cell_m)
        obj = cls.__new__(cls)
        obj.config = None
        obj._meander_phase = 0.0
        obj._meander2 = (0.0, 0.0)
        obj._offset = 0.0
        obj._set_grid(_finite("north0_m", north0_m), _finite("east0_m", east0_m), cell_m, h)
        return obj

    @classmethod
    def flat(cls, height_m: float = 0.0, north_min_m: float = -1000.0, north_max_m: float = 1000.0,
             east_min_m: float = -1000.0, east_max_m: float = 1000.0, cell_m: float = 50.0) -> "Terrain":
        """Flat ground at ``height_m`` (up positive) over the given extent.

        Ray intersection is analytic (exact to rounding)."""
        _finite("height_m", height_m)
        if not (north_max_m > north_min_m and east_max_m > east_min_m):
            raise ValueError("flat terrain extent must have max > min on both axes")
        _positive("cell_m", cell_m)
        rows = int(math.ceil((north_max_m - north_min_m) / cell_m)) + 1
        cols = int(math.ceil((east_max_m - east_min_m) / cell_m)) + 1
        return cls.from_grid(np.full((rows, cols), float(height_m)), north_min_m, east_min_m, cell_m)

    # --- the analytic basin (used to fill the grid) -------------------------
    def river_centre_east_m(self, n: Any) -> np.ndarray | float:
        """East coordinate of the river centreline at north ``n`` (metres)."""
        cfg = self.config
        if cfg is None:
            raise ValueError("this terrain has no river (not built from a TerrainConfig)")
        n = np.asarray(n, dtype=float)
        k = 2.0 * math.pi / cfg.meander_wavelength_m
        a2, p2 = self._meander2
        c = cfg.river_east_m + cfg.meander_amplitude_m * (
            np.sin(k * n + self._meander_phase) + a2 * np.sin(2.3 * k * n + p2)) / (1.0 + a2)
        return float(c) if c.ndim == 0 else c

    def _river_slope(self, n: np.ndarray) -> np.ndarray:
        cfg = self.config
        k = 2.0 * math.pi / cfg.meander_wavelength_m
        a2, p2 = self._meander2
        return cfg.meander_amplitude_m * k * (
            np.cos(k * n + self._meander_phase) + 2.3 * a2 * np.cos(2.3 * k * n + p2)) / (1.0 + a2)

    def distance_to_river_m(self, n: Any, e: Any) -> np.ndarray:
        """Approximate horizontal distance from the river centreline."""
        n = np.asarray(n, dtype=float)
        e = np.asarray(e, dtype=float)
        c = self.river_centre_east_m(n)
        return np.abs(e - c) / np.sqrt(1.0 + self._river_slope(n) ** 2)

    def _analytic(self, n: np.ndarray, e: np.ndarray) -> np.ndarray:
        cfg = self.config
        # valley cross-section around a straight axis at river_east_m
        x = _smooth_abs(e - cfg.river_east_m, 1.0)
        h = cfg.valley_side_slope * _smooth_ramp(x - 0.5 * cfg.valley_floor_width_m, 40.0)
        # down-valley fall towards +north
        h = h - cfg.down_valley_slope * n
        # meandering channel with levees
        hw = 0.5 * cfg.channel_width_m
        s = self.distance_to_river_m(n, e) / hw
        h = h - cfg.channel_depth_m * np.exp(-s ** 4)
        h = h + cfg.bank_height_m * np.exp(-((s - 1.5) / 0.6) ** 2)
        # seeded smooth relief, RMS relief_amplitude_m, faded inside the channel
        if cfg.relief_waves > 0 and cfg.relief_amplitude_m > 0:
            ph = (n[..., None] * self._waves_k[:, 0] + e[..., None] * self._waves_k[:, 1]
                  + self._waves_phi)
            rel = np.cos(ph) @ self._waves_a
            rel *= cfg.relief_amplitude_m / math.sqrt(0.5 * float(np.sum(self._waves_a ** 2)))
            h = h + rel * (1.0 - 0.7 * np.exp(-(s / 2.0) ** 2))
        return h

    # --- queries --------------------------------------------------------------
    @property
    def bounds_ne(self) -> tuple[float, float, float, float]:
        """(north_min, north_max, east_min, east_max) of the grid, metres."""
        return (self.north0_m, self.north_max_m, self.east0_m, self.east_max_m)

    def contains(self, n: Any, e: Any) -> np.ndarray | bool:
        n = np.asarray(n, dtype=float)
        e = np.asarray(e, dtype=float)
        r = (n >= self.north0_m) & (n <= self.north_max_m) & (e >= self.east0_m) & (e <= self.east_max_m)
        return bool(r) if r.ndim == 0 else r

    def height_m(self, n: Any, e: Any) -> np.ndarray | float:
        """Bilinear terrain height (up positive) at north ``n``, east ``e``.

        Scalars give a float, arrays (broadcast) give an array.  Outside the
        grid the nearest edge value is used."""
        n = np.asarray(n, dtype=float)
        e = np.asarray(e, dtype=float)
        fi = np.clip((n - self.north0_m) / self.cell_m, 0.0, self.rows - 1.0)
        fj = np.clip((e - self.east0_m) / self.cell_m, 0.0, self.cols - 1.0)
        i0 = np.minimum(fi.astype(np.intp), self.rows - 2)
        j0 = np.minimum(fj.astype(np.intp), self.cols - 2)
        a = fi - i0
        b = fj - j0
        H = self.heights
        h00 = H[i0, j0]
        h01 = H[i0, j0 + 1]
        h10 = H[i0 + 1, j0]
        h11 = H[i0 + 1, j0 + 1]
        h = (h00 + b * (h01 - h00)) + a * ((h10 + b * (h11 - h10)) - (h00 + b * (h01 - h00)))
        return float(h) if h.ndim == 0 else h

    def ray_intersect(self, origin_ned: Any, direction_ned: Any) -> np.ndarray | None:
        """First point where the ray ``origin + t*direction`` (t >= 0) meets the
        ground, as a NED (3,) array, or None if it misses (points away, leaves
        the grid first, or starts below ground)."""
        o = np.asarray(origin_ned, dtype=float).reshape(1, 3)
        d = np.asarray(direction_ned, dtype=float).reshape(1, 3)
        pts, hit = self.ray_intersect_many(o, d)
        return pts[0] if hit[0] else None

    def ray_intersect_many(self, origins_ned: Any, directions_ned: Any,
                           step_m: float | None = None, tol_m: float = 1e-9
                           ) -> tuple[np.ndarray, np.ndarray]:
        """Vectorised ``ray_intersect``: origins and directions (N, 3) (broadcast).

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
        step = 0.5 * self.cell_m if step_m is None else _positive("step_m", step_m)

        # clip to the box [n0, n1] x [e0, e1] x [-h_max, -h_min] (NED d)
        lo = np.array([self.north0_m, self.east0_m, -self.h_max_m])
        hi = np.array([self.north_max_m, self.east_max_m, -self.h_min_m])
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
        ok &= ~(O[:, 2] > -self.height_m(O[:, 0], O[:, 1]))
        ok &= t0 <= t1

        if self.h_max_m == self.h_min_m:  # flat: the slab is the plane itself
            sel = ok & (D[:, 2] != 0.0)
            t = (-self.h_max_m - O[sel, 2]) / D[sel, 2]
            P = O[sel] + t[:, None] * D[sel]
            P[:, 2] = -self.h_max_m
            good = (t >= 0) & (P[:, 0] >= self.north0_m) & (P[:, 0] <= self.north_max_m) & (
                P[:, 1] >= self.east0_m) & (P[:, 1] <= self.east_max_m)
            idx = np.flatnonzero(sel)[good]
            out[idx] = P[good]
            hit[idx] = True
            return out, hit

        def f(idx: np.ndarray, t: np.ndarray) -> np.ndarray:
            # > 0: below ground; < 0: above
            P = O[idx] + t[..., None] * D[idx]
            return P[..., 2] + self.height_m(P[..., 0], P[..., 1])

        idx = np.flatnonzero(ok)
        ta, tb = t0[idx], t1[idx]
        fa = f(idx, ta)
        # already at/below ground where the ray enters the box: hit only if it
        # entered through the top of the slab exactly on the ground (f == 0)
        at_ground = fa >= 0.0
        enter_top = np.isclose(O[idx, 2] + ta * D[idx, 2], -self.h_max_m, atol=1e-9)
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
            t = self._refine(f, idx, lo_t, hi_t, tol_m)
            out[idx] = O[idx] + t[:, None] * D[idx]
            hit[idx] = True
        return out, hit

    @staticmethod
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

    def mesh(self, stride: int = 1) -> tuple[np.ndarray, np.ndarray]:
        """Triangle mesh for display: ``(vertices (V, 3) NED, faces (F, 3) int)``.

        Every ``stride``-th grid node (the last row/column always included);
        two triangles per quad, wound counter-clockwise seen from above
        (normals up, i.e. towards -d)."""
        if int(stride) != stride or stride < 1:
            raise ValueError(f"stride must be a positive integer, got {stride!r}")
        ri = np.unique(np.r_[np.arange(0, self.rows, int(stride)), self.rows - 1])
        ci = np.unique(np.r_[np.arange(0, self.cols, int(stride)), self.cols - 1])
        n = self.north0_m + ri * self.cell_m
        e = self.east0_m + ci * self.cell_m
        N, E = np.meshgrid(n, e, indexing="ij")
        V = np.stack([N.ravel(), E.ravel(), -self.heights[np.ix_(ri, ci)].ravel()], axis=1)
        r, c = len(ri), len(ci)
        I, J = np.meshgrid(np.arange(r - 1), np.arange(c - 1), indexing="ij")
        v00 = (I * c + J).ravel()
        v01 = v00 + 1
        v10 = v00 + c
        v11 = v10 + 1
        # (v00, v01, v11) and (v00, v11, v10): counter-clockwise seen from above
        # (east right, north up); the NED normal (b - a) x (c - a) has d < 0.
        F = np.concatenate([np.stack([v00, v01, v11], axis=1),
                            np.stack([v00, v11, v10], axis=1)])
        return V, F.astype(np.int64)
