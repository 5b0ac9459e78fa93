"""Headless hover flights as fast as the CPU allows: the contract behind ``gustguard fly``."""
from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass

import numpy as np
from sim.rigid_body import N_TRUTH
from sim.simulator import SimConfig, true_disturbance_series
from sim.wind import WIND_MODELS, WindConfig

from app import metrics
from app.control.firmware import FlightController, Setpoint
from app.control.observers import OBSERVERS
from app.control.params import SPEC_BY_NAME, default_gains, updated_gains
from app.vehicles.sim_vehicle import SimVehicle

SETTLE_S = 5.0
HOVER_ALTITUDE_M = 10.0


@dataclass(frozen=True)
class FlyConfig:
    duration_s: float = 60.0
    rate_hz: float = 1000.0
    wind_speed_m_s: float = 6.1
    gust_m_s: float = 5.6
    wind_from_deg: float = 0.0
    turbulence: str = "sines"
    observer: str = "dhgo"
    h: float = 30.0
    c: float = 1.0
    compensation: str = "both"  # on | off | both
    seed: int = 0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.duration_s) and self.duration_s > SETTLE_S):
            raise ValueError(f"duration must be more than the {SETTLE_S:g} s settling time, got {self.duration_s:g}")
        if not (math.isfinite(self.rate_hz) and 500 <= self.rate_hz <= 10000):
            raise ValueError(f"rate must be within 500..10000 Hz, got {self.rate_hz:g}")
        if self.turbulence not in WIND_MODELS:
            raise ValueError(f"unknown turbulence model {self.turbulence!r} (choose from {', '.join(WIND_MODELS)})")
        if self.observer not in OBSERVERS:
            raise ValueError(f"unknown observer {self.observer!r} (choose from {', '.join(OBSERVERS)})")
        if self.compensation not in ("on", "off", "both"):
            raise ValueError(f"compensation must be on, off or both, got {self.compensation!r}")
        if not self.h > 0:
            raise ValueError(f"h must be > 0, got {self.h:g}")
        for name, value in (("obs_h", self.h), ("obs_c", self.c)):
            SPEC_BY_NAME[name].check(value)  # raises ValueError with the allowed range
        WindConfig(model=self.turbulence, speed_m_s=self.wind_speed_m_s, gust_m_s=self.gust_m_s,
                   from_deg=self.wind_from_deg, seed=self.seed)  # validates the wind options

    def wind(self) -> WindConfig:
        return WindConfig(model=self.turbulence, speed_m_s=self.wind_speed_m_s, gust_m_s=self.gust_m_s,
                          from_deg=self.wind_from_deg, seed=self.seed)

    def sim_config(self) -> SimConfig:
        return SimConfig(wind=self.wind(), rate_hz=self.rate_hz,
                         start_position_ned_m=(0.0, 0.0, -HOVER_ALTITUDE_M), seed=self.seed)

    def as_dict(self) -> dict:
        return asdict(self)


def build_vehicle(config: FlyConfig, compensation: bool) -> SimVehicle:
    gains = updated_gains(default_gains(), {"obs_h": config.h, "obs_c": config.c, "comp_en": float(compensation)})
    fc = FlightController(gains=gains, observer=config.observer)
    fc.setpoint = Setpoint(position_ned_m=(0.0, 0.0, -HOVER_ALTITUDE_M))
    return SimVehicle(config.sim_config(), fc)


def fly_hover(config: FlyConfig, compensation: bool) -> dict:
    """One hover flight; the metrics dict of ``gustguard fly --json`` for one run."""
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
        "sim_seconds": config.duration_s,
        "wall_seconds": wall,
    }


def fly(config: FlyConfig) -> dict:
    """All runs the config asks for, same seed and wind for each."""
    modes = {"on": [True], "off": [False], "both": [False, True]}[config.compensation]
    return {"config": config.as_dict(), "runs": [fly_hover(config, comp) for comp in modes]}
