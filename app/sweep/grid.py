"""The sweep's case grid: every combination of the options, as frozen dataclasses.

A *case* is one point of the grid (wind, gust, turbulence, observer gains, compensation, baseline
gains); each case is flown once per seed (seeds 0..N−1, the same seeds for every case, so cases
are compared on the same wind and noise). Two reductions keep the grid honest and small:

* the PID baseline (compensation off) does not use the observer's output, so h and c do not act
  on its loop: PID cases are not repeated over (h, c) and report h = c = None;
* ``rate_ki`` acts only on the PID baseline (the compensated loop has no rate integrator), so
  compensated cases are not repeated over it and report the default rate_ki.

h and c may go past the operator's range up to ``STUDY_RANGE_FACTOR`` × its maximum
(``app.control.params.study_gains``), so the stability map can show where the observer diverges;
so may att_kp, rate_kd and rate_ki.

``gains`` (``--gain``, ``--gains FILE``: ``app.tune.gains_file.GainSet``) changes the gains every case
starts from: a gains file's PID section for the PID cases, its compensated section (and observer) for the
compensated ones; a swept gain's listed values replace the file's for that gain, and a gain not swept is
the file's value (the default without one).
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass, field

from sim.plant_mismatch import PlantMismatch
from sim.wind import WIND_MODELS

from app import wind_spec
from app.control.firmware import FlightController
from app.control.observer_registry import OBSERVERS
from app.control.params import default_gains, study_gains, updated_gains
from app.flight_options import RATE_HZ, FlightOptions
from app.headless.fly import FLY_DURATION, TICKS_MAX, FlyConfig
from app.limits import Limit
from app.tune.gains_file import GainSet

SWEPT_GAINS = ("att_kp", "rate_kd", "rate_ki")  # the baseline gains the sweep can vary
PID_ONLY_GAINS = ("rate_ki",)
COMPENSATIONS = ("off", "on")
SEEDS = Limit("seeds", "", 1, 10_000, integer=True, description="seeds per case")
CASES_MAX = 100_000


@dataclass(frozen=True)
class StudyFlyConfig(FlyConfig):
    """A ``FlyConfig`` whose h, c and ``gain_changes`` may lie in the study range
    (``study_gains``: up to 10× the operator's maximum), never sent to a vehicle."""

    gain_changes: tuple[tuple[str, float], ...] = ()

    def check_flight_options(self) -> None:
        study_gains(default_gains(), {"obs_h": self.h, "obs_c": self.c, **dict(self.gain_changes)})
        # the rest as every flight checks it; h and c at the defaults (already checked above)
        FlightOptions(**{k: getattr(self, k) for k in FlightOptions.__dataclass_fields__ if k not in ("h", "c")}
                      ).check_flight_options()

    def flight_controller(self, compensation: bool) -> FlightController:
        gains = study_gains(default_gains(), {**self.gains.for_run(compensation), "obs_h": self.h, "obs_c": self.c,
                                              **dict(self.gain_changes)})
        gains = updated_gains(gains, {"comp_en": float(compensation)})
        return FlightController(gains=gains, observer=self.observer_for(compensation))


@dataclass(frozen=True)
class SweepOptions:
    """What ``gustguard sweep`` was asked for (lists are tuples; gains: empty = the default only)."""

    wind_speeds_m_s: tuple[float, ...] = (0.0, 2.0, 4.0, 6.0, 8.0, 10.0)
    gusts_m_s: tuple[float, ...] = (5.6,)
    turbulences: tuple[str, ...] = ("sines", "dryden")
    seeds: int = 16
    hs: tuple[float, ...] = (10.0, 20.0, 30.0, 45.0, 60.0)
    cs: tuple[float, ...] = (0.5, 1.0, 1.5)
    compensations: tuple[str, ...] = COMPENSATIONS
    duration_s: float = 30.0
    rate_hz: float = 1000.0
    observer: str = FlightOptions.observer  # the compensated cases' (default: fly's and the dashboard's)
    wind_from_deg: float = 0.0
    att_kps: tuple[float, ...] = ()
    rate_kds: tuple[float, ...] = ()
    rate_kis: tuple[float, ...] = ()
    plant: PlantMismatch = field(default_factory=PlantMismatch)
    gains: GainSet = GainSet()  # --gain / --gains FILE: what every case starts from (module docstring)

    def __post_init__(self) -> None:
        for name in ("wind_speeds_m_s", "gusts_m_s", "turbulences", "hs", "cs", "compensations"):
            if not getattr(self, name):
                raise ValueError(f"{name}: needs at least one value")
        for v in self.wind_speeds_m_s:
            wind_spec.WIND_SPEED.check(v)
        for v in self.gusts_m_s:
            wind_spec.GUST.check(v)
        wind_spec.FROM_DEG.check(self.wind_from_deg)
        for t in self.turbulences:
            if t not in WIND_MODELS:
                raise ValueError(f"turbulence: unknown model {t!r} (choose from {', '.join(WIND_MODELS)})")
        for m in self.compensations:
            if m not in COMPENSATIONS:
                raise ValueError(f"compensation: must be off or on, got {m!r}")
        if self.observer not in OBSERVERS:
            raise ValueError(f"observer: unknown {self.observer!r} (choose from {', '.join(OBSERVERS)})")
        if not isinstance(self.gains, GainSet):
            raise ValueError(f"gains: expected a GainSet, got {type(self.gains).__name__}")
        for compensation in (False, True):
            updated_gains(default_gains(), self.gains.for_run(compensation))
        SEEDS.check(self.seeds)
        FLY_DURATION.check(self.duration_s)
        RATE_HZ.check(self.rate_hz)
        if self.duration_s * self.rate_hz > TICKS_MAX:
            raise ValueError(f"duration_s: {self.duration_s:g} s at {self.rate_hz:g} Hz is more than {TICKS_MAX:.3g} ticks")
        for h in self.hs:
            study_gains(default_gains(), {"obs_h": h})  # ParamError (a ValueError) naming obs_h
        for c in self.cs:
            study_gains(default_gains(), {"obs_c": c})
        for name, values in zip(SWEPT_GAINS, (self.att_kps, self.rate_kds, self.rate_kis)):
            for v in values:
                study_gains(default_gains(), {name: v})
        n = len(case_grid(self))
        if n > CASES_MAX:
            raise ValueError(f"the grid has {n} cases, more than {CASES_MAX}")

    def gain_values(self, compensation: bool = False) -> dict[str, tuple[float, ...]]:
        """Each swept gain's values (when not swept: the gains file's or --gain's value for these runs, else
        the default)."""
        d = {**default_gains(), **self.gains.for_run(compensation)}
        return {name: values or (d[name],)
                for name, values in zip(SWEPT_GAINS, (self.att_kps, self.rate_kds, self.rate_kis))}


@dataclass(frozen=True)
class Case:
    """One point of the grid. h and c are None for the PID baseline (they do not act on it)."""

    wind_speed_m_s: float
    gust_m_s: float
    turbulence: str
    h: float | None
    c: float | None
    compensation: str  # off | on
    gains: tuple[tuple[str, float], ...]  # the swept baseline gains of this case

    def fly_config(self, options: SweepOptions, seed: int) -> StudyFlyConfig:
        default = default_gains()
        return StudyFlyConfig(
            wind_speed_m_s=self.wind_speed_m_s, gust_m_s=self.gust_m_s, wind_from_deg=options.wind_from_deg,
            turbulence=self.turbulence, observer=options.observer,
            h=default["obs_h"] if self.h is None else self.h, c=default["obs_c"] if self.c is None else self.c,
            compensation=self.compensation, seed=seed, duration_s=options.duration_s, rate_hz=options.rate_hz,
            position_compensation="off", plant=options.plant, gain_changes=self.gains, gains=options.gains)

    def key(self) -> dict:
        return {"wind_speed_m_s": self.wind_speed_m_s, "gust_m_s": self.gust_m_s, "turbulence": self.turbulence,
                "h": self.h, "c": self.c, "compensation": self.compensation, "gains": dict(self.gains)}


def case_grid(options: SweepOptions) -> tuple[Case, ...]:
    """Every case, in a fixed order (wind, gust, turbulence, compensation, gains, h, c)."""
    cases = []
    for wind, gust, turb, comp in itertools.product(options.wind_speeds_m_s, options.gusts_m_s,
                                                    options.turbulences, options.compensations):
        gains = options.gain_values(comp == "on")
        # the compensated loop has no rate integrator: its cases are not repeated over rate_ki
        kis = gains["rate_ki"] if comp == "off" else ({**default_gains(), **options.gains.for_run(True)}["rate_ki"],)
        for kp, kd, ki in itertools.product(gains["att_kp"], gains["rate_kd"], kis):
            g = (("att_kp", kp), ("rate_kd", kd), ("rate_ki", ki))
            hc = [(None, None)] if comp == "off" else list(itertools.product(options.hs, options.cs))
            if comp == "on" and options.observer == "indi":  # h and c do not act on INDI: one case, not |h|·|c|
                hc = hc[:1]
            cases.extend(Case(wind, gust, turb, h, c, comp, g) for h, c in hc)
    return tuple(cases)
