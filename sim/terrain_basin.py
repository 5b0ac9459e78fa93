"""The river basin's analytic height field: valley, down-valley fall, meandering channel with levees
and seeded smooth relief, as ``sim.terrain.Terrain`` samples it onto its grid.

Part of the plant (``sim/``): pure numpy, never imports ``app/``. Heights up positive, metres, before
the terrain's shift to zero at home. The seed's draws are taken in a fixed order (meander phase, the
second harmonic, then the relief waves' wavelengths, directions, amplitudes and phases), so a seed
gives the same basin to the bit.
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np

from sim.terrain_config import TerrainConfig

__all__ = ["RiverBasin"]


def _smooth_abs(x: np.ndarray, eps: float) -> np.ndarray:
    return np.sqrt(x * x + eps * eps)


def _smooth_ramp(z: np.ndarray, r: float) -> np.ndarray:
    """max(z, 0), rounded over a width ~r."""
    return 0.5 * (z + np.sqrt(z * z + r * r))


class RiverBasin:
    """The seeded basin of a ``TerrainConfig``: ``height_m(n, e)`` anywhere (no grid), the river's
    centreline and the distance to it."""

    def __init__(self, config: TerrainConfig) -> None:
        cfg = config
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

    def river_centre_east_m(self, n: Any) -> np.ndarray | float:
        """East coordinate of the river centreline at north ``n`` (metres)."""
        cfg = self.config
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

    def height_m(self, n: np.ndarray, e: np.ndarray) -> np.ndarray:
        """The basin's height (up positive) at north ``n``, east ``e`` (arrays, broadcast)."""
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
