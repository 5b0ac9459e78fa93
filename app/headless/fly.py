"""Headless hover flights as fast as the CPU allows: the contract behind ``gustguard fly``."""
from __future__ import annotations

import math
import os
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict, dataclass, field
from typing import Sequence

import numpy as np
from sim.plant_mismatch import PlantMismatch
from sim.rigid_body import B_PE, B_PN, B_RATE, N_TRUTH, T_EULER
from sim.lanes import LANES
from sim.simulator import SimConfig, Simulator, true_disturbance_series

from app import metrics
from app.control.faults import Fault, alert_text, record_events
from app.control.firmware import Setpoint
from app.control.oscillation import oscillation_alerts
from app.control.params import updated_gains
from app.flight_options import RATE_HZ, FlightOptions
from app.headless import hover_loop, lanes_loop
from app.headless.hover_loop import (L_NAV_E, L_NAV_N, L_PITCH_ERR, L_ROLL_ERR, R_EST, R_NAV_E, R_NAV_N, R_PITCH_REF,
                                     R_RATE, R_ROLL_REF, R_TRUE_E, R_TRUE_N, REC_COLUMNS, WIND_SAMPLE_COLUMNS,
                                     WS_EST_E, WS_EST_N, WS_TRUE_E, WS_TRUE_N, WS_VALID)
from app.limits import Limit
from app.vehicles.sim_vehicle import SimVehicle

SETTLE_S = 5.0
HOVER_ALTITUDE_M = 10.0
# A run keeps every tick's record in memory (21 floats, 168 bytes): one hour at the default
# 1 kHz is 3.6 M ticks, ~0.6 GB. Longer flights, or that long at a higher rate, are refused
# (fly --duration 1e9 used to die of a MemoryError asking for 65 TiB).
DURATION_MAX_S = 3600.0
TICKS_MAX = 3_600_000
FLY_DURATION = Limit("duration_s", "s", SETTLE_S, DURATION_MAX_S, min_exclusive=True,
                     description=f"simulated seconds, more than the {SETTLE_S:g} s settling time")
POSITION_COMPENSATION_MODES = {"on": (True,), "off": (False,), "both": (False, True)}  # "both": PID first
WIND_SAMPLE_HZ = 10.0  # the wind estimate is an operator's reading: sampled, not computed every tick


@dataclass(frozen=True)
class FlyConfig(FlightOptions):
    """A hover at the origin: how long (s) and how fast (Hz), plus the shared flight options."""

    duration_s: float = 60.0
    rate_hz: float = 1000.0
    position_compensation: str = "off"  # on | off | both: the translational switch (comp_pos)
    plant: PlantMismatch = field(default_factory=PlantMismatch)  # the airframe as flown (--plant-*)

    def __post_init__(self) -> None:
        self.check_flight_options()
        if self.position_compensation not in POSITION_COMPENSATION_MODES:
            raise ValueError(f"position compensation must be on, off or both, got {self.position_compensation!r}")
        FLY_DURATION.check(self.duration_s)
        RATE_HZ.check(self.rate_hz)
        ticks = self.duration_s * self.rate_hz
        if ticks > TICKS_MAX:
            raise ValueError(f"duration_s: {self.duration_s:g} s at {self.rate_hz:g} Hz is {ticks:.3g} ticks, more than "
                             f"the {TICKS_MAX:.3g} a run keeps in memory ({TICKS_MAX / self.rate_hz:g} s at this rate)")

    def sim_config(self) -> SimConfig:
        return SimConfig(wind=self.wind(), rate_hz=self.rate_hz,
                         start_position_ned_m=(0.0, 0.0, -HOVER_ALTITUDE_M), seed=self.seed, plant=self.plant)

    def as_dict(self) -> dict:
        return asdict(self)

    def run_flags(self) -> tuple[tuple[bool, bool], ...]:
        """(attitude compensation, position compensation) of each run, PID baseline first."""
        return tuple((comp, pos) for pos in POSITION_COMPENSATION_MODES[self.position_compensation]
                     for comp in self.runs())


def build_vehicle(config: FlyConfig, compensation: bool, position_compensation: bool = False,
                  shared_sims: dict[SimConfig, Simulator] | None = None) -> SimVehicle:
    """The vehicle of one hover flight. ``shared_sims``: take its simulator from there, or put a new one
    there, for vehicles of an equal SimConfig that only read the simulator's start (never tick it)."""
    fc = config.flight_controller(compensation)
    fc.set_gains(updated_gains(fc.gains, {"comp_pos": float(position_compensation)}))
    fc.setpoint = Setpoint(position_ned_m=(0.0, 0.0, -HOVER_ALTITUDE_M))
    sim_config = config.sim_config()
    if shared_sims is None:
        return SimVehicle(sim_config, fc)
    sim = shared_sims.get(sim_config)
    if sim is None:
        sim = shared_sims[sim_config] = Simulator(sim_config)
    return SimVehicle(sim_config, fc, sim)


def wind_estimate_error(samples: np.ndarray) -> dict:
    """Estimate against the true wind at the vehicle, over the samples flagged valid.

    ``samples`` rows: hover_loop.WIND_SAMPLE (estimated north, east, true north, east, valid). Bearing errors are
    wrapped to ±180°. The "final" figures are the mean over the last 5 s of samples."""
    ok = samples[samples[:, WS_VALID] > 0.5]
    if len(ok) == 0:
        return {"valid_fraction": 0.0, "speed_error_rms_m_s": None, "bearing_error_rms_deg": None,
                "final_speed_error_m_s": None, "final_bearing_error_deg": None}
    est_speed, true_speed = np.hypot(ok[:, WS_EST_N], ok[:, WS_EST_E]), np.hypot(ok[:, WS_TRUE_N], ok[:, WS_TRUE_E])
    d_bearing = np.degrees(np.arctan2(ok[:, WS_EST_E], ok[:, WS_EST_N])
                           - np.arctan2(ok[:, WS_TRUE_E], ok[:, WS_TRUE_N]))
    d_bearing = (d_bearing + 180.0) % 360.0 - 180.0
    last = max(1, int(5.0 * WIND_SAMPLE_HZ))
    return {"valid_fraction": len(ok) / len(samples),
            "speed_error_rms_m_s": metrics.rms(est_speed - true_speed),
            "bearing_error_rms_deg": metrics.rms(d_bearing),
            "final_speed_error_m_s": float(np.mean(est_speed[-last:] - true_speed[-last:])),
            "final_bearing_error_deg": float(np.mean(d_bearing[-last:]))}


@dataclass
class _Flight:
    """One hover flight's recording (the rows fly_hover's metrics are computed from)."""

    vehicle: SimVehicle
    rec: np.ndarray  # (n, REC_COLUMNS), hover_loop.RECORD: η_ref roll/pitch, nav and true north/east, δ̂, body rates
    truth: np.ndarray  # (n, N_TRUTH)
    wind: np.ndarray  # (samples, WIND_SAMPLE_COLUMNS), hover_loop.WIND_SAMPLE: estimate and true wind, valid
    wall_s: float = 0.0
    lean: bool = False  # rec holds hover_loop.LEAN_COLUMNS only (no truth, no wind): the sweep's flight


def _start(config: FlyConfig, compensation: bool, position_compensation: bool, lean: bool = False,
           shared_sims: dict[SimConfig, Simulator] | None = None) -> _Flight:
    """A flight ready to fly (``shared_sims``: build_vehicle's, for flights that fly compiled only)."""
    vehicle = build_vehicle(config, compensation, position_compensation, shared_sims)
    steps = int(round(config.duration_s * config.rate_hz))
    n = steps - int(round(SETTLE_S * config.rate_hz))
    if lean:
        return _Flight(vehicle, np.empty((n, hover_loop.LEAN_COLUMNS)), np.empty((1, N_TRUTH)),
                       np.empty((1, WIND_SAMPLE_COLUMNS)), lean=True)
    every = max(1, int(round(config.rate_hz / WIND_SAMPLE_HZ)))
    return _Flight(vehicle, np.empty((n, REC_COLUMNS)), np.empty((n, N_TRUTH)),
                   np.empty((n // every + 1, WIND_SAMPLE_COLUMNS)))


def _fly_per_tick(config: FlyConfig, f: _Flight) -> None:
    """The flight tick by tick from Python (SimVehicle.tick): any plant, any wind."""
    vehicle, rec, truth, wind = f.vehicle, f.rec, f.truth, f.wind
    settle = int(round(SETTLE_S * config.rate_hz))
    every = max(1, int(round(config.rate_hz / WIND_SAMPLE_HZ)))
    fc, sim = vehicle.fc, vehicle.sim
    tick, tv = vehicle.tick, sim.truth_vector
    wall0 = time.perf_counter()
    for _ in range(settle):
        tick()
    j = 0
    for k in range(len(rec)):
        tick()
        m = vehicle.measurement
        est, ref = fc.estimate, fc.eta_ref
        s, row = sim.state, rec[k]
        row[R_ROLL_REF], row[R_PITCH_REF], row[R_NAV_N], row[R_NAV_E] = ref[0], ref[1], m.pos_n_m, m.pos_e_m
        row[R_TRUE_N], row[R_TRUE_E] = s[B_PN], s[B_PE]
        row[R_EST:R_EST + 3] = est
        row[R_RATE:R_RATE + 3] = s[B_RATE:B_RATE + 3]
        truth[k] = tv
        if k % every == 0:
            w, tw, sample = fc.wind_estimate(), sim.wind_ned_m_s, wind[j]
            sample[WS_EST_N], sample[WS_EST_E], sample[WS_VALID] = w.north_m_s, w.east_m_s, float(w.valid)
            sample[WS_TRUE_N], sample[WS_TRUE_E] = tw[0], tw[1]
            j += 1
    f.wind = wind[:j]
    f.wall_s = time.perf_counter() - wall0


@dataclass
class _CompiledJob:
    """One flight ready for the compiled loop: its inputs, a copy of the controller's state ``x`` (the
    setpoint ``s`` it may write is the controller's own, as per tick). Called, it flies (run)."""

    flight: _Flight
    inputs: hover_loop.HoverInputs
    x: np.ndarray
    p: np.ndarray
    s: np.ndarray
    settle: int
    every: int

    def __call__(self):
        f = self.flight
        wall0 = time.perf_counter()
        j, alerts = hover_loop.fly(self.inputs, self.x, self.p, self.s, self.settle, len(f.rec), self.every, f.rec,
                                   f.truth, f.wind, f.lean)
        return j, alerts, self.x, time.perf_counter() - wall0


def _compiled_job(config: FlyConfig, f: _Flight, cache: hover_loop.InputCache | None = None) -> _CompiledJob | None:
    """The compiled loop's inputs and call for this flight, or None (then fly it per tick).
    ``cache``: the noise and wind already drawn for an earlier flight of the batch (hover_loop.prepare)."""
    settle = int(round(SETTLE_S * config.rate_hz))
    inputs = hover_loop.prepare(f.vehicle.sim, settle + len(f.rec), cache)
    if inputs is None:
        return None
    fc = f.vehicle.fc
    every = max(1, int(round(config.rate_hz / WIND_SAMPLE_HZ)))
    return _CompiledJob(f, inputs, fc.x.copy(), fc.p, fc.s, settle, every)


def _lane_groups(jobs: Sequence[_CompiledJob | None]) -> tuple[list[list[int]], list[int]]:
    """(groups of LANES lean jobs that can fly in lanes together, the other compiled jobs' indices)."""
    groups, open_groups, alone = [], [], []
    for i, job in enumerate(jobs):
        if job is None:
            continue
        if not job.flight.lean:
            alone.append(i)
            continue
        for group in open_groups:
            first = jobs[group[0]]
            if first.settle == job.settle and len(first.flight.rec) == len(job.flight.rec) and \
                    lanes_loop.compatible(first.inputs, job.inputs):
                group.append(i)
                break
        else:
            group = [i]
            open_groups.append(group)
        if len(group) == LANES:
            open_groups.remove(group)
            groups.append(group)
    alone += [i for group in open_groups for i in group]
    return groups, sorted(alone)


def _fly_lane_group(jobs: Sequence[_CompiledJob]) -> list[tuple]:
    """LANES lean jobs flown together (app/headless/lanes_loop.py): each one's job() result."""
    wall0 = time.perf_counter()
    alerts = lanes_loop.fly_lanes([j.inputs for j in jobs], [j.x for j in jobs], [j.p for j in jobs],
                                  [j.s for j in jobs], jobs[0].settle, len(jobs[0].flight.rec),
                                  [j.flight.rec for j in jobs])
    wall = (time.perf_counter() - wall0) / len(jobs)
    return [(0, a, j.x, wall) for j, a in zip(jobs, alerts)]


def _finish_compiled(f: _Flight, result) -> None:
    """Take the compiled loop's result into ``f``."""
    j, alerts, x, wall = result
    f.vehicle.fc.x[:] = x  # its gains read the compensation switches from there
    record_events(f.vehicle.alerts, alerts, f.vehicle.dt_s)
    f.wind = f.wind[:j]
    f.wall_s = wall


def _summary(f: _Flight) -> dict:
    """What the sweep keeps of a flight, from its lean record: the same numbers as ``_metrics``."""
    rec = f.rec
    return {"attitude_rms_deg": metrics.attitude_rms_deg(rec[:, L_ROLL_ERR], rec[:, L_PITCH_ERR]),
            "position_rms_m": metrics.horizontal_rms(rec[:, L_NAV_N], rec[:, L_NAV_E], 0.0, 0.0),
            "alerts": f.vehicle.alert_texts(), "wall_seconds": f.wall_s}


def _metrics(config: FlyConfig, f: _Flight, compensation: bool, position_compensation: bool,
             with_margins: bool) -> dict:
    rec, truth, fc = f.rec, f.truth, f.vehicle.fc
    # true position after the step is one step later than the nav sample: negligible at 1 kHz
    d = true_disturbance_series(truth, fc.model.inertia_kg_m2)
    nav = metrics.horizontal_error(rec[:, R_NAV_N], rec[:, R_NAV_E], 0.0, 0.0)
    true_pos = metrics.horizontal_error(rec[:, R_TRUE_N], rec[:, R_TRUE_E], 0.0, 0.0)
    roll, pitch = truth[:, T_EULER], truth[:, T_EULER + 1]
    roll_err, pitch_err = rec[:, R_ROLL_REF] - roll, rec[:, R_PITCH_REF] - pitch
    tilt = np.hypot(roll - np.mean(roll), pitch - np.mean(pitch))
    return {
        "compensation": compensation,
        "position_compensation": position_compensation,
        "attitude_rms_deg": metrics.attitude_rms_deg(roll_err, pitch_err),
        "position_rms_m": metrics.horizontal_rms(rec[:, R_NAV_N], rec[:, R_NAV_E], 0.0, 0.0),
        "position_max_m": float(np.max(nav)),
        "true_position_rms_m": metrics.horizontal_rms(rec[:, R_TRUE_N], rec[:, R_TRUE_E], 0.0, 0.0),
        "true_position_max_m": float(np.max(true_pos)),
        "estimate_nrmse": {axis: metrics.nrmse(rec[:, R_EST + i], d[:, i]) for i, axis in enumerate(metrics.AXES)},
        "tilt_rms_deg": math.degrees(metrics.rms(tilt)),
        "body_rate_rms_deg_s": math.degrees(metrics.rms(np.linalg.norm(rec[:, R_RATE:R_RATE + 3], axis=1))),
        "wind_estimate_error": wind_estimate_error(f.wind),
        # the oscillation from the record (a compiled flight has no monitor; a per-tick one's is the same)
        "alerts": [alert_text(e) for e in f.vehicle.alerts.episodes if not e.flags & Fault.OSCILLATION]
        + oscillation_alerts(roll_err, pitch_err, 1.0 / config.rate_hz, SETTLE_S),
        "margins": run_margins(config, config.flight_controller(compensation).gains, compensation)
        if with_margins else None,
        "sim_seconds": config.duration_s,
        "wall_seconds": f.wall_s,
    }


def fly_hover(config: FlyConfig, compensation: bool, position_compensation: bool = False,
              with_margins: bool = True, per_tick: bool = False) -> dict:
    """One hover flight; the metrics dict of ``gustguard fly --json`` for one run (``with_margins``:
    the linearised loop's margins too, ~1 s of numpy). The flight runs in one compiled loop
    (app/headless/hover_loop.py) unless the plant or wind needs the per-tick path; ``per_tick`` forces that
    path (the same numbers, slower: for the benchmark and the equality test)."""
    f = _start(config, compensation, position_compensation)
    job = None if per_tick else _compiled_job(config, f)
    if job is None:
        _fly_per_tick(config, f)
    else:
        _finish_compiled(f, job())
    return _metrics(config, f, compensation, position_compensation, with_margins)


def input_keys(config: FlyConfig) -> tuple[tuple, tuple]:
    """(noise key, wind key) of a hover flight of ``config`` (hover_loop.input_keys): runs with equal
    keys share their drawn inputs inside one ``fly_hover_batch``."""
    return hover_loop.input_keys(config.sim_config(), int(round(config.duration_s * config.rate_hz)))


def fly_hover_batch(runs: Sequence[tuple[FlyConfig, bool, bool]], workers: int | None = None,
                    with_margins: bool = True, summary_only: bool = False,
                    cache: hover_loop.InputCache | None = None) -> list[dict]:
    """``[fly_hover(c, comp, poscomp) for c, comp, poscomp in runs]`` (the same dicts, the same
    numbers), the compiled flights run side by side on ``workers`` threads (default: the CPUs;
    the loop releases the GIL). ``summary_only``: each dict only the sweep's keys (attitude and
    position RMS, alerts, wall seconds; the same numbers), from flights that record only those.
    Runs with the same seed, or the same wind, share the noise or the wind series drawn for the first
    of them (``cache``: default a new hover_loop.InputCache for this batch alone); lean runs of one
    airframe fly four at a time in lanes (app/headless/lanes_loop.py), each still its own flight."""
    if cache is None:  # room for every run's: the flights hold their inputs till the batch ends anyway
        cache = hover_loop.InputCache(max_entries=max(1, len(runs)))
    # a lean flight reads its simulator's start only (the compiled loop's inputs), and one that cannot fly
    # compiled is started again below: lean flights of one SimConfig share a simulator built once
    shared_sims: dict[SimConfig, Simulator] | None = {} if summary_only else None
    flights = [_start(c, comp, pos, lean=summary_only, shared_sims=shared_sims) for c, comp, pos in runs]
    jobs = [_compiled_job(c, f, cache) for (c, _, _), f in zip(runs, flights)]
    workers = workers or os.cpu_count() or 1
    groups, alone = _lane_groups(jobs)
    tasks = [(group, lambda g=group: _fly_lane_group([jobs[i] for i in g])) for group in groups]
    tasks += [([i], lambda i=i: [jobs[i]()]) for i in alone]
    results: dict[int, object] = {}
    if tasks:
        with ThreadPoolExecutor(max_workers=min(workers, len(tasks))) as pool:
            for (members, _), got in zip(tasks, pool.map(lambda task: task[1](), tasks)):
                results.update(zip(members, got))
    out = []
    for i, ((c, comp, pos), f) in enumerate(zip(runs, flights)):
        if i in results:
            _finish_compiled(f, results[i])
            if f.lean:
                out.append(_summary(f))
                continue
        else:
            f = _start(c, comp, pos)
            _fly_per_tick(c, f)
        m = _metrics(c, f, comp, pos, with_margins)
        out.append({k: m[k] for k in ("attitude_rms_deg", "position_rms_m", "alerts", "wall_seconds")}
                   if summary_only else m)
    return out


def run_margins(config: FlyConfig, gains, compensation: bool, observer: str | None = None) -> dict:
    """The linearised attitude loop's margins for this run's controller (``observer``: default the run's,
    ``config.observer_for``) on the plant as flown."""
    from app.control.margins_report import margins_report, sim_plant_view

    observer = config.observer_for(compensation) if observer is None else observer
    return margins_report(gains, observer, compensation, sim_plant_view(config.plant, rate_hz=config.rate_hz))


def fly(config: FlyConfig) -> dict:
    """All runs the config asks for, same seed and wind for each."""
    return {"config": config.as_dict(),
            "runs": [fly_hover(config, comp, pos) for comp, pos in config.run_flags()]}
