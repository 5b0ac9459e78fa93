"""Headless hover flights as fast as the CPU allows: the contract behind ``gustguard fly``."""
from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field

import numpy as np
from sim.plant_mismatch import PlantMismatch
from sim.rigid_body import N_TRUTH
from sim.simulator import SimConfig, true_disturbance_series

from app import metrics
from app.control.firmware import Setpoint
from app.flight_options import FlightOptions
from app.vehicles.sim_vehicle import SimVehicle

SETTLE_S = 5.0
HOVER_ALTITUDE_M = 10.0


@dataclass(frozen=True)
class FlyConfig(FlightOptions):
    """A hover at the origin: how long (s) and how fast (Hz), plus the shared flight options."""

    duration_s: float = 60.0
    rate_hz: float = 1000.0
    plant: PlantMismatch = field(default_factory=PlantMismatch)  # the airframe as flown (--plant-*)

    def __post_init__(self) -> None:
        self.check_flight_options()
        if not (math.isfinite(self.duration_s) and self.duration_s > SETTLE_S):
            raise ValueError(f"duration must be more than the {SETTLE_S:g} s settling time, got {self.duration_s:g}")
        if not (math.isfinite(self.rate_hz) and 500 <= self.rate_hz <= 10000):
            raise ValueError(f"rate must be within 500..10000 Hz, got {self.rate_hz:g}")

    def sim_config(self) -> SimConfig:
        return SimConfig(wind=self.wind(), rate_hz=self.rate_hz,
                         start_position_ned_m=(0.0, 0.0, -HOVER_ALTITUDE_M), seed=self.seed, plant=self.plant)

    def as_dict(self) -> dict:
        return asdict(self)


def build_vehicle(config: FlyConfig, compensation: bool) -> SimVehicle:
    fc = config.flight_controller(compensation)
    fc.setpoint = Setpoint(position_ned_m=(0.0, 0.0, -HOVER_ALTITUDE_M))
    return SimVehicle(config.sim_config(), fc)


def fly_hover(config: FlyConfig, compensation: bool, with_margins: bool = True) -> dict:
    """One hover flight; the metrics dict of ``gustguard fly --json`` for one run (``with_margins``:
    the linearised loop's margins too, ~1 s of numpy)."""
    vehicle = build_vehicle(config, compensation)
    steps = int(round(config.duration_s * config.rate_hz))
    settle = int(round(SETTLE_S * config.rate_hz))
    n = steps - settle
    rec = np.empty((n, 9))
    truth = np.empty((n, N_TRUTH))
    fc, sim = vehicle.fc, vehicle.sim
    tick, tv = vehicle.tick, sim.truth_vector
    wall0 = time.perf_counter()
    for _ in range(settle):
        tick()
    for k in range(n):
        tick()
        m = vehicle.measurement
        est, ref = fc.estimate, fc.eta_ref
        s = sim.state
        rec[k] = (ref[0], ref[1], m.pos_n_m, m.pos_e_m, s[0], s[1], est[0], est[1], est[2])
        truth[k] = tv
    wall = time.perf_counter() - wall0
    # true position after the step is one step later than the nav sample: negligible at 1 kHz
    d = true_disturbance_series(truth, fc.model.inertia_kg_m2)
    nav = metrics.horizontal_error(rec[:, 2], rec[:, 3], 0.0, 0.0)
    true_pos = metrics.horizontal_error(rec[:, 4], rec[:, 5], 0.0, 0.0)
    return {
        "compensation": compensation,
        "attitude_rms_deg": metrics.attitude_rms_deg(rec[:, 0] - truth[:, 0], rec[:, 1] - truth[:, 1]),
        "position_rms_m": metrics.rms(nav),
        "position_max_m": float(np.max(nav)),
        "true_position_rms_m": metrics.rms(true_pos),
        "true_position_max_m": float(np.max(true_pos)),
        "estimate_nrmse": {axis: metrics.nrmse(rec[:, 6 + i], d[:, i]) for i, axis in enumerate(metrics.AXES)},
        "alerts": list(fc.alerts),
        "margins": run_margins(config, config.flight_controller(compensation).gains, compensation)
        if with_margins else None,
        "sim_seconds": config.duration_s,
        "wall_seconds": wall,
    }


def run_margins(config: FlyConfig, gains, compensation: bool) -> dict:
    """The linearised attitude loop's margins for this run's controller on the plant as flown."""
    from app.margins_cli import margins_report, sim_plant_view

    return margins_report(gains, config.observer, compensation, sim_plant_view(config.plant, rate_hz=config.rate_hz))


def fly(config: FlyConfig) -> dict:
    """All runs the config asks for, same seed and wind for each."""
    return {"config": config.as_dict(), "runs": [fly_hover(config, comp) for comp in config.runs()]}
