"""The margins of the whole flight controller as ``gustguard margins``, ``fly --json`` and
``POST /api/margins`` report them, and the plant views they are computed against.

The plant is either the simulator's airframe as flown (``sim_plant_view``: its ``--plant-*``
deviations included) or the controller's own model (``nominal_plant_view``: all an operator of a
real vehicle has).
"""
from __future__ import annotations

from typing import Mapping

from sim.airframe import Airframe
from sim.plant_mismatch import PlantMismatch

from app.control.firmware import POS_OBSERVER_FOR
from app.control.margins import PlantView, margins_summary
from app.control.margins_indi import any_axis_loops, any_controller_margins
from app.control.nominal import NominalModel
from app.control.position_margins import position_report


def sim_plant_view(plant: PlantMismatch, airframe: Airframe | None = None, rate_hz: float = 1000.0) -> PlantView:
    """The simulator's airframe as flown, as the margins see it. The sensor delay is rounded to
    whole physics steps as the simulator does."""
    a = plant.airframe(airframe or Airframe())
    return PlantView(motor_tau_s=a.motor_tau_s,
                     inertia_kg_m2=(a.inertia_xx_kg_m2, a.inertia_yy_kg_m2, a.inertia_zz_kg_m2),
                     thrust_gain=plant.thrust_gain, sensor_delay_s=plant.delay_steps(1.0 / rate_hz) / rate_hz)


def nominal_plant_view(model: NominalModel | None = None) -> PlantView:
    """The controller's own belief about the airframe (all it has on a real vehicle)."""
    m = model or NominalModel()
    return PlantView(motor_tau_s=m.motor_tau_s, inertia_kg_m2=m.inertia_kg_m2)


def margins_report(gains: Mapping[str, float], observer: str, compensation: bool, plant: PlantView,
                   model: NominalModel | None = None, linearisation: str = "describing-function") -> dict:
    """JSON-ready margins of the flight controller with ``gains``/``observer`` on ``plant``: per
    attitude axis, ``worst_roll_pitch``, and the horizontal position loop's around the pitch loop
    (``position``, app/control/position_margins.py; its law from the gains' comp_pos)."""
    m = model or NominalModel()
    per_axis = any_controller_margins(gains, observer, compensation, plant, m.inertia_kg_m2, m.motor_tau_s,
                                  linearisation)
    out = margins_summary(per_axis)
    out["linearisation"] = linearisation
    pitch = any_axis_loops(gains, observer, compensation, plant, m.inertia_kg_m2, m.motor_tau_s,
                           linearisation)["pitch"]
    out["position"] = position_report(gains, pitch, POS_OBSERVER_FOR.get(observer, "dhgo-sat"),
                                      per_axis["pitch"].stable)
    return out
