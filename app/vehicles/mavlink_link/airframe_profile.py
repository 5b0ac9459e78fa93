"""An airframe profile: the mass and drag of the vehicle actually flown, for the ground-side wind estimate
of a stock autopilot (``serve --airframe FILE``, ``PUT /api/vehicle/airframe``). With one, the estimate's
speed holds from the start; without, the drag is identified in flight (``drag_calibration``).

A profile is a JSON object of ``NominalModel`` fields (SI units, as named there), e.g.
``{"mass_kg": 2.1, "drag_lin_xy_n_per_m_s": 0.17, "drag_quad_xy_n_per_m2_s2": 0.025}``; a field left
out keeps gustguard's nominal value; ``"drag_scale": k`` multiplies every drag coefficient given (or
nominal) by k. Anything else — an unknown field, a non-finite, negative or absurd value — is refused
with a ValueError naming it.
"""
from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path
from typing import Mapping

from app.control.nominal import NominalModel

DRAG_FIELDS = ("drag_lin_xy_n_per_m_s", "drag_quad_xy_n_per_m2_s2", "drag_lin_z_n_per_m_s", "drag_quad_z_n_per_m2_s2")
LIMITS = {"mass_kg": (0.05, 100.0), **{f: (0.0, 50.0) for f in DRAG_FIELDS}, "drag_scale": (0.05, 20.0)}


def profile_model(values: Mapping[str, object], base: NominalModel | None = None) -> NominalModel:
    """The model of this airframe: ``base`` (the nominal one) with the profile's values."""
    base = base or NominalModel()
    if not isinstance(values, Mapping):
        raise ValueError("an airframe profile is a JSON object of mass_kg, drag_* fields and drag_scale")
    unknown = sorted(set(values) - set(LIMITS))
    if unknown:
        raise ValueError(f"airframe profile: unknown field(s) {', '.join(map(str, unknown))}; "
                         f"known: {', '.join(LIMITS)}")
    checked: dict[str, float] = {}
    for name, value in values.items():
        lo, hi = LIMITS[name]
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) \
                or not lo <= value <= hi:
            raise ValueError(f"airframe profile: {name} must be a number within {lo:g}..{hi:g}, got {value!r}")
        checked[name] = float(value)
    scale = checked.pop("drag_scale", 1.0)
    model = dataclasses.replace(base, **checked)
    return dataclasses.replace(model, **{f: getattr(model, f) * scale for f in DRAG_FIELDS})


def load_profile(path: str | Path) -> NominalModel:
    """The profile in a JSON file; ValueError (with the file's name) when it cannot be read or is wrong."""
    try:
        values = json.loads(Path(path).read_text(encoding="utf-8"))
    except OSError as exc:
        raise ValueError(f"airframe profile {path}: {exc.strerror or exc}") from None
    except json.JSONDecodeError as exc:
        raise ValueError(f"airframe profile {path}: not JSON ({exc.msg}, line {exc.lineno})") from None
    try:
        return profile_model(values)
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from None
