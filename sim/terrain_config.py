"""The terrain's configuration: a synthetic river basin's extent, shape and seed (``sim.terrain``).

Part of the plant (``sim/``): never imports ``app/``. Lengths in metres, slopes rise/run; every field
is checked when the config is made (``ValueError`` naming the field).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["TerrainConfig", "finite", "positive"]


def finite(name: str, v: float) -> float:
    v = float(v)
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {v!r}")
    return v


def positive(name: str, v: float) -> float:
    v = finite(name, v)
    if v <= 0.0:
        raise ValueError(f"{name} must be positive, got {v!r}")
    return v


def nonneg(name: str, v: float) -> float:
    v = finite(name, v)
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
            finite(name, getattr(self, name))
        if not self.north_max_m > self.north_min_m:
            raise ValueError("north_max_m must be greater than north_min_m")
        if not self.east_max_m > self.east_min_m:
            raise ValueError("east_max_m must be greater than east_min_m")
        for name in ("cell_m", "meander_wavelength_m", "channel_width_m"):
            positive(name, getattr(self, name))
        for name in ("relief_amplitude_m", "valley_floor_width_m", "meander_amplitude_m",
                     "channel_depth_m", "bank_height_m"):
            nonneg(name, getattr(self, name))
        if self.cell_m > min(self.north_max_m - self.north_min_m,
                             self.east_max_m - self.east_min_m):
            raise ValueError("cell_m must be smaller than the terrain extent")
        if int(self.relief_waves) != self.relief_waves or self.relief_waves < 0:
            raise ValueError(f"relief_waves must be a non-negative integer, got {self.relief_waves!r}")
        if len(tuple(self.home_ne)) != 2:
            raise ValueError("home_ne must be a (north, east) pair")
        object.__setattr__(self, "home_ne", (finite("home_n", self.home_ne[0]),
                                             finite("home_e", self.home_ne[1])))
        object.__setattr__(self, "seed", int(self.seed))
