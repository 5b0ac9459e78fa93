"""The options every simulated flight shares — wind, observer, compensation, seed — declared once.

``FlyConfig`` (``gustguard fly``) and ``SurveyConfig`` (``gustguard survey``) inherit them, and
their command lines add them with ``add_flight_arguments``; ``serve`` and ``vehicle`` take the
wind part with ``add_wind_arguments``.
"""
from __future__ import annotations

import argparse
import math
from dataclasses import dataclass
from typing import Any

from sim.wind import WIND_MODELS, WindConfig

from app import wind_spec
from app.control.firmware import FlightController
from app.control.observer_registry import OBSERVERS
from app.control.params import DEFAULT_OBSERVER, SPEC_BY_NAME, default_gains, updated_gains
from app.limits import SEED, Limit, param_arg_type
from app.tune.gains_file import GainSet

RATE_HZ = Limit("rate_hz", "Hz", 500.0, 10000.0, description="physics/control rate")

COMPENSATION_MODES = {"on": (True,), "off": (False,), "both": (False, True)}  # "both": baseline first


def finite_number(name: str, value: Any) -> float:
    """``value`` as a float, or ValueError naming ``name`` (bools and strings are not numbers)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{name} must be a number, got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return value


@dataclass(frozen=True)
class FlightOptions:
    """Wind (m/s, bearing the wind comes from in degrees, model), observer and its gains h (1/s)
    and c, which runs to fly (compensation on, off or both) and the seed of everything random."""

    wind_speed_m_s: float = 6.1
    gust_m_s: float = 5.6
    wind_from_deg: float = 0.0
    turbulence: str = "sines"
    observer: str = DEFAULT_OBSERVER
    h: float = SPEC_BY_NAME["obs_h"].default
    c: float = SPEC_BY_NAME["obs_c"].default
    compensation: str = "both"  # on | off | both
    seed: int = 0
    # gain changes (--gain, --gains FILE): every run's, the PID baseline's, the compensated runs' and their observer
    gains: GainSet = GainSet()

    def check_flight_options(self) -> None:
        """ValueError with the reason for the first bad option (subclasses call it first)."""
        for name in ("wind_speed_m_s", "gust_m_s", "wind_from_deg", "h", "c"):
            finite_number(name, getattr(self, name))
        if self.observer not in OBSERVERS:
            raise ValueError(f"unknown observer {self.observer!r} (choose from {', '.join(OBSERVERS)})")
        if self.compensation not in COMPENSATION_MODES:
            raise ValueError(f"compensation must be on, off or both, got {self.compensation!r}")
        for name, value in (("obs_h", self.h), ("obs_c", self.c)):
            SPEC_BY_NAME[name].check(value)  # raises ValueError with the allowed range
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ValueError(f"seed must be an integer >= 0, got {self.seed!r}")
        if self.turbulence not in WIND_MODELS:
            raise ValueError(f"unknown turbulence model {self.turbulence!r} (choose from {', '.join(WIND_MODELS)})")
        for limit, value in ((wind_spec.WIND_SPEED, self.wind_speed_m_s), (wind_spec.GUST, self.gust_m_s),
                             (wind_spec.FROM_DEG, self.wind_from_deg)):
            limit.check(value)  # the API's limits (app/wind_spec.py)
        self.wind()  # WindConfig validates speeds and bearing
        if not isinstance(self.gains, GainSet):
            raise ValueError(f"gains must be a GainSet, got {type(self.gains).__name__}")
        for compensation in (False, True):
            updated_gains(default_gains(), self.gains.for_run(compensation))  # ParamError: name and range
        if self.gains.observer is not None and self.gains.observer not in OBSERVERS:
            raise ValueError(f"unknown observer {self.gains.observer!r} (choose from {', '.join(OBSERVERS)})")

    def observer_for(self, compensation: bool) -> str:
        """The observer of a run: a gains file's compensated observer for the compensated runs, else ``observer``."""
        return self.gains.observer if compensation and self.gains.observer else self.observer

    def wind(self) -> WindConfig:
        return WindConfig(model=self.turbulence, speed_m_s=self.wind_speed_m_s, gust_m_s=self.gust_m_s,
                          from_deg=self.wind_from_deg, seed=self.seed)

    def runs(self) -> tuple[bool, ...]:
        """The compensation flag of each run to fly, baseline first."""
        return COMPENSATION_MODES[self.compensation]

    def flight_controller(self, compensation: bool) -> FlightController:
        """The on-board controller with this observer, h, c and compensation, the run's gain changes
        (``gains``: its section of a gains file, then --gain) over them; default gains otherwise."""
        gains = updated_gains(default_gains(), {"obs_h": self.h, "obs_c": self.c, **self.gains.for_run(compensation),
                                                "comp_en": float(compensation)})
        return FlightController(gains=gains, observer=self.observer_for(compensation))


def add_wind_arguments(p: argparse.ArgumentParser) -> None:
    """--wind-speed, --gust (m/s), --wind-from (deg), --turbulence: the API's limits (app/wind_spec.py)."""
    p.add_argument("--wind-speed", type=wind_spec.WIND_SPEED.arg_type(), default=6.1, metavar="M_S",
                   help=f"mean wind speed, m/s, 0..{wind_spec.WIND_SPEED_MAX_M_S:g} (default 6.1 = 22 km/h)")
    p.add_argument("--gust", type=wind_spec.GUST.arg_type(), default=5.6, metavar="M_S",
                   help=f"gust amplitude, m/s, 0..{wind_spec.GUST_MAX_M_S:g} (default 5.6 = 20 km/h)")
    p.add_argument("--wind-from", type=wind_spec.FROM_DEG.arg_type(), default=0.0, metavar="DEG",
                   help="bearing the wind comes from, degrees 0..360 (0 = north)")
    p.add_argument("--turbulence", default="sines", choices=WIND_MODELS, help="wind model")


def add_seed_argument(p: argparse.ArgumentParser, help: str = "seed of wind and sensor noise (default 0)") -> None:
    p.add_argument("--seed", type=SEED.arg_type(), default=0, help=help)


def add_flight_arguments(p: argparse.ArgumentParser, seed_help: str = "seed of wind and sensor noise (default 0)") -> None:
    """The command-line side of ``FlightOptions``; ``flight_options_from(args)`` reads them back.
    Every number is checked as it is parsed (``app/limits.py``): a bad one is one line, exit 2."""
    add_wind_arguments(p)
    h, c = SPEC_BY_NAME["obs_h"], SPEC_BY_NAME["obs_c"]
    p.add_argument("--observer", default=DEFAULT_OBSERVER, choices=tuple(OBSERVERS),
                   help=f"disturbance observer (default {DEFAULT_OBSERVER})")
    p.add_argument("--h", type=param_arg_type(h), default=h.default,
                   help=f"observer high gain h, 1/s, {h.min:g}..{h.max:g} (default {h.default:g})")
    p.add_argument("--c", type=param_arg_type(c), default=1.0,
                   help=f"DHGO gain c in f(h) = c·h², {c.min:g}..{c.max:g} (default 1.0)")
    p.add_argument("--compensation", default="both", choices=tuple(COMPENSATION_MODES),
                   help="fly with compensation on, off (PID baseline) or both, same wind and seed (default both)")
    add_seed_argument(p, seed_help)


def flight_options_from(args: argparse.Namespace) -> dict:
    """The ``FlightOptions`` keyword arguments from parsed ``add_flight_arguments`` options (``gains`` from
    ``--gain``/``--gains`` where the command has them: ``app.tune.gain_options``)."""
    from app.tune.gain_options import gain_set_from_args

    return {"wind_speed_m_s": args.wind_speed, "gust_m_s": args.gust, "wind_from_deg": args.wind_from,
            "turbulence": args.turbulence, "observer": args.observer, "h": args.h, "c": args.c,
            "compensation": args.compensation, "seed": args.seed, "gains": gain_set_from_args(args)}
