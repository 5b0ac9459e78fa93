"""The ``--plant-*`` options of fly, survey, serve and vehicle, declared once.

They change the simulated airframe as flown (``sim.plant_mismatch.PlantMismatch``), never the
controller's nominal model: the controller keeps assuming its 20 ms motors and its inertia, as a
real autopilot keeps its parameter file when the airframe is not what it thinks.

``add_plant_arguments(parser)`` adds them; ``plant_from_args(args)`` reads them back as a
``PlantMismatch`` or raises ValueError with one line naming the option and its range.
"""
from __future__ import annotations

import argparse
import math
from dataclasses import dataclass

from sim import plant_mismatch as pm
from sim.plant_mismatch import PlantMismatch


@dataclass(frozen=True)
class PlantOption:
    flag: str  # command-line option
    field: str  # PlantMismatch field
    unit: str  # as typed on the command line
    to_si: float  # command-line unit → the field's SI unit
    lo: float  # allowed range, command-line unit
    hi: float
    help: str


PLANT_OPTIONS: tuple[PlantOption, ...] = (
    PlantOption("--plant-motor-tau-ms", "motor_tau_s", "ms", 1e-3, pm.MOTOR_TAU_RANGE_S[0] * 1e3,
                pm.MOTOR_TAU_RANGE_S[1] * 1e3, "the plant's motor lag, ms (default: the airframe's 22; "
                                               "the controller always assumes 20)"),
    PlantOption("--plant-inertia-scale", "inertia_scale", "", 1.0, *pm.INERTIA_SCALE_RANGE,
                "the plant's moments of inertia × this (default 1)"),
    PlantOption("--plant-mass-scale", "mass_scale", "", 1.0, *pm.MASS_SCALE_RANGE,
                "the plant's mass × this (default 1)"),
    PlantOption("--plant-thrust-gain", "thrust_gain", "", 1.0, *pm.THRUST_GAIN_RANGE,
                "each motor delivers this × its commanded thrust (default 1)"),
    PlantOption("--plant-sensor-delay-ms", "sensor_delay_s", "ms", 1e-3, pm.SENSOR_DELAY_RANGE_S[0] * 1e3,
                pm.SENSOR_DELAY_RANGE_S[1] * 1e3, "measurements reach the controller this late, ms (default 0)"),
    PlantOption("--plant-attitude-noise-scale", "attitude_noise_scale", "", 1.0, *pm.ATTITUDE_NOISE_SCALE_RANGE,
                "attitude and gyro noise σ × this (default 1)"),
    PlantOption("--plant-drag-scale", "drag_scale", "", 1.0, *pm.DRAG_SCALE_RANGE,
                "the plant's body drag (every coefficient) × this: an airframe whose drag is not the "
                "dashboard's model (default 1)"),
)


def _dest(option: PlantOption) -> str:
    return option.flag.lstrip("-").replace("-", "_")


def add_plant_arguments(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("plant mismatch (the simulated airframe as flown; the controller's model is unchanged)")
    for o in PLANT_OPTIONS:
        unit = f" {o.unit}" if o.unit else ""
        g.add_argument(o.flag, type=float, default=None, metavar=o.unit.upper() or "X",
                       help=f"{o.help}; {o.lo:g}..{o.hi:g}{unit}")


def plant_from_values(values: dict[str, float | None]) -> PlantMismatch:
    """``PlantMismatch`` from {flag: value in the flag's unit or None}; ValueError names the flag."""
    fields: dict[str, float] = {}
    for o in PLANT_OPTIONS:
        v = values.get(o.flag)
        if v is None:
            continue
        unit = f" {o.unit}" if o.unit else ""
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise ValueError(f"{o.flag} must be a finite number, got {v!r}")
        if not o.lo <= v <= o.hi:
            raise ValueError(f"{o.flag} must be within {o.lo:g}..{o.hi:g}{unit}, got {v:g}")
        fields[o.field] = float(v) * o.to_si
    return PlantMismatch(**fields)


def plant_from_args(args: argparse.Namespace) -> PlantMismatch:
    return plant_from_values({o.flag: getattr(args, _dest(o), None) for o in PLANT_OPTIONS})


def plant_summary(plant: PlantMismatch) -> str:
    """One line for a run's banner: the deviations from the nominal plant, or 'nominal plant'."""
    if plant.is_nominal:
        return "nominal plant"
    parts = []
    for o in PLANT_OPTIONS:
        v = getattr(plant, o.field)
        if v is None or v == getattr(PlantMismatch(), o.field):
            continue
        parts.append(f"{o.flag.removeprefix('--plant-')} {v / o.to_si:g}")
    return "plant " + ", ".join(parts)
