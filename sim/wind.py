"""Wind models for the plant: ``sines`` (the seed's eq. 32), ``dryden``, ``constant`` and ``gust``.

Conventions
-----------
* A wind vector is the velocity of the air in the world frame, NED, m/s: wind blowing toward the
  north has a positive north component.
* The mean direction is configured as a "from" bearing in degrees (0 = from the north,
  90 = from the east).  Wind from 0 deg blows toward the south: mean velocity ``(-speed, 0, 0)``;
  wind from 90 deg has mean ``(0, -speed, 0)``.
* Wind axes (used by ``sines``, ``dryden`` and ``gust``): *along* = the direction the mean wind blows
  toward, *cross* = along turned 90 deg clockwise seen from above (to the right of the wind, like the
  FRD y axis), *vertical* = NED down.  Along, cross, down is right-handed.

Usage::

    wind = make_wind(WindConfig(model="dryden", speed_m_s=6.1, from_deg=270.0, seed=3))
    v_ned = wind.step(t_s, dt_s, position_ned_m)     # once per physics step, t_s increasing by dt_s
    wind.reset()                                     # replay the identical sequence from t = 0

Every model draws from its own ``numpy.random.Generator`` seeded with ``WindConfig.seed``; it never
touches the global ``random``/``numpy.random`` state, and the caller's streams never touch it.
``step()`` costs about 1-3 us (Dryden: one compiled call, ``sim.dryden.advance``).
"""
from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, fields
from typing import Protocol, runtime_checkable

import numpy as np

from . import dryden as _dr
from .sines import sines_at

__all__ = [
    "WIND_MODELS",
    "WindConfig",
    "WindModel",
    "make_wind",
    "mean_wind_ned",
    "wind_axes",
    "ConstantWind",
    "SinesWind",
    "GustWind",
    "DrydenWind",
]

WIND_MODELS: tuple[str, ...] = ("sines", "dryden", "constant", "gust")

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class WindConfig:
    """What wind the plant flies in.  All speeds m/s, times s, angles degrees.

    Common knobs
      * ``model``      -- one of :data:`WIND_MODELS`.
      * ``speed_m_s``  -- mean wind speed (>= 0).  For ``dryden`` also W20 (the 20 ft wind speed that
        sets the turbulence intensity) unless ``dryden_w20_m_s`` overrides it, and the advection
        speed V (floored at ``dryden_min_airspeed_m_s``).
      * ``gust_m_s``   -- gust amplitude (>= 0).  ``sines``: the along-wind amplitudes sum to it, so it
        is the largest possible along-wind fluctuation (reached when the phases line up).  ``gust``:
        the peak of the 1-cos gust.  ``dryden``: **ignored** -- the intensity comes from W20 per
        MIL-F-8785C (with W20 = 6.1 m/s at 20 m: sigma_u = sigma_v ~ 1.1 m/s, sigma_w = 0.61 m/s).
        ``constant``: ignored.
      * ``from_deg``   -- bearing the mean wind comes FROM (any finite value, taken modulo 360).
      * ``seed``       -- integer >= 0 for the model's own random generator.

    ``sines`` knobs
      * ``sines_components``     -- number of sinusoids per axis (>= 1).
      * ``sines_min_rad_s``, ``sines_max_rad_s`` -- band the frequencies nu_i are drawn from
        (log-uniform), rad/s, ``0 < min <= max``.
      * ``sines_cross_ratio``    -- cross-wind amplitudes sum to ``ratio * gust_m_s`` (>= 0).
      * ``sines_vertical_ratio`` -- vertical amplitudes sum to ``ratio * gust_m_s`` (>= 0).

    ``gust`` knobs
      * ``gust_start_s``    -- time the 1-cos gust starts (>= 0), in the ``t_s`` the caller passes to ``step``.
      * ``gust_duration_s`` -- its length (> 0); the peak is at ``start + duration / 2``.

    ``dryden`` knobs
      * ``dryden_w20_m_s``          -- W20 override (>= 0) to set the turbulence intensity independently
        of the mean wind; ``None`` (default) uses ``speed_m_s``.
      * ``dryden_min_airspeed_m_s`` -- floor (> 0) on the advection speed V = mean wind speed, so a calm
        mean wind does not make the time constants L/V infinite.
    """

    model: str = "sines"
    speed_m_s: float = 6.1
    gust_m_s: float = 5.6
    from_deg: float = 0.0
    seed: int = 0
    # sines
    sines_components: int = 5
    sines_min_rad_s: float = 0.3
    sines_max_rad_s: float = 3.0
    sines_cross_ratio: float = 0.5
    sines_vertical_ratio: float = 0.2
    # gust
    gust_start_s: float = 10.0
    gust_duration_s: float = 3.0
    # dryden
    dryden_w20_m_s: float | None = None
    dryden_min_airspeed_m_s: float = 1.0

    def __post_init__(self) -> None:
        if not isinstance(self.model, str) or self.model not in WIND_MODELS:
            raise ValueError(f"WindConfig.model must be one of {', '.join(WIND_MODELS)}; got {self.model!r}")
        for f in fields(self):
            if f.name in ("model", "seed", "sines_components"):
                continue
            value = getattr(self, f.name)
            if value is None and f.name == "dryden_w20_m_s":
                continue
            if isinstance(value, bool) or not isinstance(value, numbers.Real):
                raise ValueError(f"WindConfig.{f.name} must be a number; got {value!r}")
            if not math.isfinite(value):
                raise ValueError(f"WindConfig.{f.name} must be finite; got {value!r}")
        for name in ("seed", "sines_components"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, numbers.Integral):
                raise ValueError(f"WindConfig.{name} must be an integer; got {value!r}")
        if self.seed < 0:
            raise ValueError(f"WindConfig.seed must be >= 0; got {self.seed!r}")
        if self.sines_components < 1:
            raise ValueError(f"WindConfig.sines_components must be >= 1; got {self.sines_components!r}")
        for name in ("speed_m_s", "gust_m_s", "sines_cross_ratio", "sines_vertical_ratio", "gust_start_s"):
            if getattr(self, name) < 0:
                raise ValueError(f"WindConfig.{name} must be >= 0; got {getattr(self, name)!r}")
        if self.dryden_w20_m_s is not None and self.dryden_w20_m_s < 0:
            raise ValueError(f"WindConfig.dryden_w20_m_s must be >= 0 or None; got {self.dryden_w20_m_s!r}")
        for name in ("sines_min_rad_s", "gust_duration_s", "dryden_min_airspeed_m_s"):
            if getattr(self, name) <= 0:
                raise ValueError(f"WindConfig.{name} must be > 0; got {getattr(self, name)!r}")
        if self.sines_max_rad_s < self.sines_min_rad_s:
            raise ValueError(
                f"WindConfig.sines_max_rad_s ({self.sines_max_rad_s!r}) must be >= sines_min_rad_s "
                f"({self.sines_min_rad_s!r})"
            )


@runtime_checkable
class WindModel(Protocol):
    def reset(self) -> None:
        """Back to t = 0 with the same seed: the same sequence again."""
        ...

    def step(self, t_s: float, dt_s: float, position_ned_m: tuple[float, float, float]) -> tuple[float, float, float]:
        """Advance to time t_s (t_s increases by dt_s each call) and return the NED wind velocity in m/s at the vehicle."""
        ...


def _clean(x: float) -> float:
    # cos(90 deg) is 6e-17 in floating point; report exact zeros for the cardinal bearings.
    return 0.0 if abs(x) < 1e-15 else x


def wind_axes(from_deg: float) -> tuple[tuple[float, float], tuple[float, float]]:
    """Horizontal unit vectors (north, east) of the along-wind and cross-wind axes for a FROM bearing."""
    b = math.radians(from_deg % 360.0)
    along = (_clean(-math.cos(b)), _clean(-math.sin(b)))  # blows toward from_deg + 180
    cross = (-along[1] + 0.0, along[0])  # along turned +90 deg about down (to the right of the wind)
    return along, cross


def mean_wind_ned(speed_m_s: float, from_deg: float) -> Vec3:
    """Mean wind velocity (NED, m/s) for a speed and a FROM bearing: from 0 deg -> (-speed, 0, 0)."""
    (an, ae), _ = wind_axes(from_deg)
    return (speed_m_s * an + 0.0, speed_m_s * ae + 0.0, 0.0)


class _Base:
    """Common attributes: ``config``, ``mean_ned_m_s`` and the wind axes."""

    def __init__(self, config: WindConfig) -> None:
        self.config = config
        self.mean_ned_m_s: Vec3 = mean_wind_ned(config.speed_m_s, config.from_deg)
        (self._an, self._ae), (self._cn, self._ce) = wind_axes(config.from_deg)

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.config!r})"


class ConstantWind(_Base):
    """``v_w(t) = v0``: the mean wind, nothing else."""

    def reset(self) -> None:
        pass

    def step(self, t_s: float, dt_s: float, position_ned_m: Vec3) -> Vec3:
        return self.mean_ned_m_s


class SinesWind(_Base):
    """The seed's eq. 32 per wind axis: ``v_w(t) = v0 + sum_i a_i sin(nu_i t + phi_i)``.

    For each of the along, cross and vertical axes, ``sines_components`` sinusoids are drawn from the
    seeded generator: ``nu_i`` log-uniform in ``[sines_min_rad_s, sines_max_rad_s]`` rad/s, ``phi_i``
    uniform in ``[0, 2 pi)``, and raw weights uniform in ``[0.5, 1]`` normalised so that the amplitudes
    sum to exactly

      * ``gust_m_s`` along the wind,
      * ``sines_cross_ratio * gust_m_s`` across it,
      * ``sines_vertical_ratio * gust_m_s`` vertically (NED down).

    Hence ``|along fluctuation| <= gust_m_s`` at all times, with the bound approached whenever the
    phases line up (with one component it is reached every period).  The fluctuation is a pure
    function of ``t_s`` (position and ``dt_s`` are unused), so ``reset()`` has nothing to rewind.
    """

    def __init__(self, config: WindConfig) -> None:
        super().__init__(config)
        rng = np.random.default_rng(config.seed)
        n = config.sines_components
        lo, hi = math.log(config.sines_min_rad_s), math.log(config.sines_max_rad_s)
        axes = []
        for total in (config.gust_m_s,
                      config.sines_cross_ratio * config.gust_m_s,
                      config.sines_vertical_ratio * config.gust_m_s):
            nu = np.exp(rng.uniform(lo, hi, n))
            phi = rng.uniform(0.0, 2.0 * math.pi, n)
            w = rng.uniform(0.5, 1.0, n)
            a = total * w / w.sum()
            axes.append(tuple((float(ai), float(ni), float(pi)) for ai, ni, pi in zip(a, nu, phi)))
        self.components_along, self.components_cross, self.components_down = axes
        """Tuples of (a_i [m/s], nu_i [rad/s], phi_i [rad]) per axis."""
        # the same as (n, 3) arrays and the wind axes, for the compiled sum (sim.sines)
        self._rows = tuple(np.array(c, dtype=np.float64).reshape(-1, 3) for c in axes)
        self._axes = np.array([self._an, self._ae, self._cn, self._ce])

    def reset(self) -> None:
        pass

    def step(self, t_s: float, dt_s: float, position_ned_m: Vec3) -> Vec3:
        return sines_at(float(t_s), self._rows[0], self._rows[1], self._rows[2], self.mean_ned_m_s[0],
                        self.mean_ned_m_s[1], self._axes)


class GustWind(_Base):
    """A discrete 1-cos gust along the mean wind direction on top of the mean wind ``v0``::

        v_w(t) = v0 + gust_m_s * (1 - cos(2 pi (t - t0) / T)) / 2 * along,   t0 <= t <= t0 + T
        v_w(t) = v0                                                           otherwise

    ``t0 = gust_start_s``, ``T = gust_duration_s``; the peak, ``v0 + gust_m_s * along``, is at
    ``t0 + T / 2``.  Deterministic (the seed is unused); a pure function of ``t_s``.
    """

    def __init__(self, config: WindConfig) -> None:
        super().__init__(config)
        self._t0 = float(config.gust_start_s)
        self._t1 = float(config.gust_start_s + config.gust_duration_s)
        self._w = 2.0 * math.pi / config.gust_duration_s
        self._half = 0.5 * config.gust_m_s

    def reset(self) -> None:
        pass

    def step(self, t_s: float, dt_s: float, position_ned_m: Vec3) -> Vec3:
        if t_s <= self._t0 or t_s >= self._t1:
            return self.mean_ned_m_s
        g = self._half * (1.0 - math.cos(self._w * (t_s - self._t0)))
        m = self.mean_ned_m_s
        return (m[0] + g * self._an, m[1] + g * self._ae, 0.0)


class DrydenWind(_Base):
    """MIL-F-8785C low-altitude Dryden turbulence on top of the mean wind ``v0``.

    * Turbulence components u (along-wind, H_u first order), v (cross-wind, H_v second order) and
      w (vertical, NED down, H_w second order), rotated into NED with the wind axes.
    * Intensities and scale lengths (:func:`sim.dryden.dryden_parameters`) from the altitude
      ``h = -position_ned_m[2]`` (metres above the NED origin, taken as ground level) clamped to
      10..1000 ft, and W20 = ``speed_m_s`` (or ``dryden_w20_m_s``).  They are recomputed lazily when the
      altitude moves by more than ``min(1 m, 5 % of h)``.
    * Frozen turbulence advected past a hovering vehicle: V = max(``speed_m_s``,
      ``dryden_min_airspeed_m_s``); the time constants are ``T = L / V``.  The vehicle's own motion is
      not added to V.
    * Exact discretisation (:mod:`sim.dryden`): the samples are the continuous process sampled at
      ``dt_s``, so sigma and spectrum do not depend on the step size.  The state starts in the
      stationary distribution (no warm-up transient).  The filters advance by ``dt_s`` per call
      (``dt_s = 0`` samples without advancing); ``t_s`` itself is not used.  A change of ``dt_s``
      between calls recomputes the coefficients (~10 us), so keep the step fixed.
    * ``gust_m_s`` is ignored: the intensity is the spec's, from W20.
    * White noise is drawn from the model's own generator in blocks of 4096 steps (5 normals a step).
    """

    _BLOCK_STEPS = 4096
    _NOISE_PER_STEP = 5

    def __init__(self, config: WindConfig) -> None:
        super().__init__(config)
        self._w20 = float(config.speed_m_s if config.dryden_w20_m_s is None else config.dryden_w20_m_s)
        self.airspeed_m_s = float(max(config.speed_m_s, config.dryden_min_airspeed_m_s))
        """Advection speed V used for the time constants L/V."""
        # the filter's state and tuning (sim.dryden's DW_* layout): the same numbers a compiled
        # flight steps (sim.dryden.advance), so both give the same wind to the bit
        self._dw = np.zeros(_dr.N_DW)
        self._dw[_dr.DW_W20], self._dw[_dr.DW_V] = self._w20, self.airspeed_m_s
        self._dw[_dr.DW_MEAN:_dr.DW_MEAN + 2] = self.mean_ned_m_s[:2]
        self._dw[_dr.DW_AXES:_dr.DW_AXES + 4] = (self._an, self._ae, self._cn, self._ce)
        self._dt: float | None = None
        self.reset()

    @property
    def parameters(self) -> _dr.DrydenParameters:
        """Intensities and lengths in use (at the last retuned altitude)."""
        return _dr.dryden_parameters(float(self._dw[_dr.DW_H]), self._w20)

    def hand_over(self, dt_s: float, steps: int) -> tuple[np.ndarray, np.ndarray]:
        """The filter's state and tuning for steps of ``dt_s`` (sim.dryden's DW_* layout) and the
        ``5 * steps`` normals its next ``steps`` steps draw: stepping them with ``sim.dryden.advance``
        (normals ``5 k`` on at step k) gives what this model's ``step`` would, to the bit. The model
        gives its generator away with them: ``reset`` it before stepping it again."""
        if dt_s != self._dt:
            self._set_dt(dt_s)
        need = self._NOISE_PER_STEP * steps
        blocks = [self._noise[self._i:]]
        have = len(blocks[0])
        while have < need:
            blocks.append(self._rng.standard_normal(self._BLOCK_STEPS * self._NOISE_PER_STEP))
            have += len(blocks[-1])
        self._noise, self._i = np.empty(0), 0
        return self._dw.copy(), np.concatenate(blocks)[:need]

    def _set_dt(self, dt_s: float) -> None:
        if isinstance(dt_s, bool) or not isinstance(dt_s, numbers.Real) or not math.isfinite(dt_s) or dt_s < 0:
            raise ValueError(f"dt_s must be a finite number >= 0; got {dt_s!r}")
        self._dt = float(dt_s)
        self._dw[_dr.DW_DT] = self._dt
        _dr.retune(self._dw, self._dw[_dr.DW_H])

    # -- random stream --------------------------------------------------------------------------
    def _refill(self) -> np.ndarray:
        self._noise = self._rng.standard_normal(self._BLOCK_STEPS * self._NOISE_PER_STEP)
        self._i = 0
        return self._noise

    def reset(self) -> None:
        self._rng = np.random.default_rng(self.config.seed)
        z = self._rng.standard_normal(5).tolist()
        l11, l21, l22 = _dr.P2_CHOL
        # Stationary start: x_u ~ N(0, 1), (x1, x2) ~ N(0, P2_STATIONARY) for v and w.
        self._dw[_dr.DW_X:_dr.DW_X + 5] = (z[0], l11 * z[1], l21 * z[1] + l22 * z[2], l11 * z[3], l21 * z[3] + l22 * z[4])
        self._noise = np.empty(0)
        self._i = 0
        # Forget the tuning too, so a replay retunes at exactly the altitudes the first run did.
        self._dt = None
        self._dw[_dr.DW_H] = _dr.ALT_MIN_M

    # -- the per-step call ----------------------------------------------------------------------
    def step(self, t_s: float, dt_s: float, position_ned_m: Vec3) -> Vec3:
        if dt_s != self._dt:
            self._set_dt(dt_s)
        i = self._i
        if i >= len(self._noise):
            self._refill()
            i = 0
        self._i = i + self._NOISE_PER_STEP
        return _dr.advance(self._dw, self._noise, i, -float(position_ned_m[2]))


_MODELS = {"sines": SinesWind, "dryden": DrydenWind, "constant": ConstantWind, "gust": GustWind}


def make_wind(config: WindConfig) -> WindModel:
    """Build the wind model ``config.model`` describes."""
    if not isinstance(config, WindConfig):
        raise TypeError(f"make_wind needs a WindConfig, got {type(config).__name__}")
    return _MODELS[config.model](config)
