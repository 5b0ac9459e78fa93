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

The basin is ``sim.terrain_basin``, its configuration ``sim.terrain_config`` and the ray
casting ``sim.terrain_rays``.  The field is sampled on a regular grid (``cell_m``) and interpolated bilinearly.
Outside the grid ``height_m`` clamps to the nearest edge value; rays only hit
the ground inside the grid (``ray_intersect`` returns None otherwise).
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np

from sim.terrain_basin import RiverBasin
from sim.terrain_config import TerrainConfig, finite, positive
from sim.terrain_rays import intersect_rays

__all__ = ["Terrain"]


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
        self.basin = RiverBasin(cfg)
        n = np.arange(cfg.north_min_m, cfg.north_max_m + 0.5 * cfg.cell_m, cfg.cell_m)
        e = np.arange(cfg.east_min_m, cfg.east_max_m + 0.5 * cfg.cell_m, cfg.cell_m)
        N, E = np.meshgrid(n, e, indexing="ij")
        grid = self.basin.height_m(N, E)
        if cfg.zero_at_home:
            self._set_grid(n[0], e[0], cfg.cell_m, grid)
            grid = grid - float(self.height_m(*cfg.home_ne))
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
        positive("cell_m", cell_m)
        obj = cls.__new__(cls)
        obj.config = None
        obj.basin = None
        obj._set_grid(finite("north0_m", north0_m), finite("east0_m", east0_m), cell_m, h)
        return obj

    @classmethod
    def flat(cls, height_m: float = 0.0, north_min_m: float = -1000.0, north_max_m: float = 1000.0,
             east_min_m: float = -1000.0, east_max_m: float = 1000.0, cell_m: float = 50.0) -> "Terrain":
        """Flat ground at ``height_m`` (up positive) over the given extent.

        Ray intersection is analytic (exact to rounding)."""
        finite("height_m", height_m)
        if not (north_max_m > north_min_m and east_max_m > east_min_m):
            raise ValueError("flat terrain extent must have max > min on both axes")
        positive("cell_m", cell_m)
        rows = int(math.ceil((north_max_m - north_min_m) / cell_m)) + 1
        cols = int(math.ceil((east_max_m - east_min_m) / cell_m)) + 1
        return cls.from_grid(np.full((rows, cols), float(height_m)), north_min_m, east_min_m, cell_m)

    # --- the river (terrains built from a TerrainConfig) -------------------------
    def river_centre_east_m(self, n: Any) -> np.ndarray | float:
        """East coordinate of the river centreline at north ``n`` (metres)."""
        return self._river().river_centre_east_m(n)

    def distance_to_river_m(self, n: Any, e: Any) -> np.ndarray:
        """Approximate horizontal distance from the river centreline."""
        return self._river().distance_to_river_m(n, e)

    def _river(self) -> RiverBasin:
        if self.basin is None:
            raise ValueError("this terrain has no river (not built from a TerrainConfig)")
        return self.basin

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
        """Vectorised ``ray_intersect``: origins and directions (N, 3) (broadcast); ``(points (N, 3),
        hit (N,))``, NaN points where ``hit`` is False (``sim.terrain_rays.intersect_rays``: clipped to
        the grid and the height slab, marched in ``step_m`` steps, default cell/2, refined to ``tol_m``;
        flat terrain analytically)."""
        return intersect_rays(self, origins_ned, directions_ned, step_m, tol_m)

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
