"""``gustguard tune``: the gains with the lowest RMS over a set of winds and seeds at a given minimum margin.

Two configurations are tuned, each within the operator's ranges (``app/control/params.py``):

* **pid** — the baseline (compensation off): the attitude loop's att_kp, rate_kd, rate_ki, then the
  position loop's pos_kp, pos_kd, pos_ki (position PID, comp_pos 0);
* **compensated** — for every registered observer kind (``observer_registry.OBSERVERS``): the kind's own
  parameters (those of the spec named ``<kind>_…``, e.g. indi_fc_hz; a kind without any: obs_h and obs_c),
  att_kp and rate_kd, then pos_kp and pos_kd with position compensation on (comp_pos 1; pos_ki does not
  act); the kind with the lowest RMS is kept.

A candidate is **feasible** when its linearised loop (``margins_report`` on the simulator's airframe) is
stable with a worst roll/pitch airframe delay margin of at least ``margin_floor_ms``, and — when the margins
report the position loop's margin (``position_margin_s``) and ``position_margin_floor_ms`` is given — that
margin at least the floor. Infeasible candidates are never flown. A feasible one is flown in every wind of
``winds`` (the seed's wind speed and gust, each turbulence model) with seeds 0..seeds−1, 20 s by default,
through the sweep's machinery (compiled flights four at a time in lanes, on a process pool kept for the
whole search); its objective is the pooled RMS √(mean(x²)) over those flights of the attitude RMS (the
attitude stage) or the navigation position RMS (the position stage); a flight that diverges
(``sweep.aggregate.diverged``) makes it infinite.

The search is a coordinate search from the defaults: every parameter is moved up and down by its step
(a quarter of its range at first); the best feasible move that lowers the objective is taken; when none
does, the steps are halved, until they are below 1/64 of the range or the time budget (``budget_s``,
shared by the stages) runs out. The start is the default configuration when it is feasible, so the result
is never worse than the default on the set it was tuned on.
"""
from __future__ import annotations

import math
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from typing import Callable, Mapping, Sequence

from app.control.params import SPEC_BY_NAME, default_gains, updated_gains
from app.flight_options import FlightOptions
from app.headless.fly import FlyConfig
from app.tune.gains_file import GainSet

ATTITUDE_PID = ("att_kp", "rate_kd", "rate_ki")
POSITION_PID = ("pos_kp", "pos_kd", "pos_ki")
ATTITUDE_COMPENSATED = ("att_kp", "rate_kd")
POSITION_COMPENSATED = ("pos_kp", "pos_kd")
MIN_STEP_FRACTION = 1.0 / 64.0


@dataclass(frozen=True)
class TuneOptions:
    margin_floor_ms: float = 25.0  # worst roll/pitch airframe delay margin, ms
    position_margin_floor_ms: float | None = None  # the position loop's margin, when the margins report it
    winds: tuple[str, ...] = ("sines", "dryden")
    seeds: int = 4
    duration_s: float = 20.0
    wind_speed_m_s: float = 6.1
    gust_m_s: float = 5.6
    budget_s: float = 300.0
    tune: tuple[str, ...] = ("pid", "compensated")
    observers: tuple[str, ...] | None = None  # None: every registered kind
    workers: int | None = None

    def __post_init__(self) -> None:
        if not (math.isfinite(self.margin_floor_ms) and 0 <= self.margin_floor_ms <= 300):
            raise ValueError(f"margin floor must be within 0..300 ms, got {self.margin_floor_ms!r}")
        if self.position_margin_floor_ms is not None and not (math.isfinite(self.position_margin_floor_ms)
                                                              and self.position_margin_floor_ms >= 0):
            raise ValueError(f"position margin floor must be >= 0 ms, got {self.position_margin_floor_ms!r}")
        if not self.winds:
            raise ValueError("tune needs at least one wind")
        if not (isinstance(self.seeds, int) and 1 <= self.seeds <= 64):
            raise ValueError(f"seeds must be a whole number 1..64, got {self.seeds!r}")
        if not (math.isfinite(self.budget_s) and self.budget_s > 0):
            raise ValueError(f"budget must be a positive number of seconds, got {self.budget_s!r}")
        for t in self.tune:
            if t not in ("pid", "compensated"):
                raise ValueError(f"tune: unknown configuration {t!r} (pid, compensated)")
        FlyConfig(duration_s=self.duration_s, wind_speed_m_s=self.wind_speed_m_s, gust_m_s=self.gust_m_s)


@dataclass(frozen=True)
class Candidate:
    """A configuration: the observer (None: the PID baseline), its gain changes, position compensation."""

    observer: str | None
    changes: tuple[tuple[str, float], ...]
    position_compensation: bool = False

    @property
    def compensation(self) -> bool:
        return self.observer is not None

    def gains(self) -> Mapping[str, float]:
        return updated_gains(default_gains(), {**dict(self.changes), "comp_en": float(self.compensation),
                                               "comp_pos": float(self.position_compensation)})

    def moved(self, name: str, value: float) -> "Candidate":
        return Candidate(self.observer, tuple(sorted({**dict(self.changes), name: value}.items())),
                         self.position_compensation)


def position_margin_s(report: dict) -> float | None:
    """The position loop's margin (s) in a ``margins_report``, or None when it does not report one."""
    pos = report.get("position")
    if isinstance(pos, dict):
        for key in ("delay_margin_s", "worst_delay_margin_s"):
            if isinstance(pos.get(key), (int, float)):
                return float(pos[key])
    return None


_MARGINS: dict[Candidate, dict] = {}


def candidate_margins(c: Candidate) -> dict:
    """{"stable", "delay_margin_ms", "position_margin_ms"} of a candidate on the simulator's airframe."""
    if c not in _MARGINS:
        from sim.plant_mismatch import PlantMismatch

        from app.control.margins_report import margins_report, sim_plant_view

        try:
            report = margins_report(c.gains(), c.observer or FlightOptions().observer, c.compensation,
                                    sim_plant_view(PlantMismatch()))
        except ValueError as exc:  # a kind the margins cannot linearise: never feasible
            _MARGINS[c] = {"stable": False, "delay_margin_ms": 0.0, "position_margin_ms": None, "error": str(exc)}
            return _MARGINS[c]
        w = report["worst_roll_pitch"]
        pm = position_margin_s(report)
        _MARGINS[c] = {"stable": bool(w["stable"]), "delay_margin_ms": 1e3 * w["delay_margin_s"],
                       "position_margin_ms": None if pm is None else 1e3 * pm}
    return _MARGINS[c]


def feasible(c: Candidate, options: TuneOptions) -> bool:
    m = candidate_margins(c)
    if not m["stable"] or m["delay_margin_ms"] < options.margin_floor_ms:
        return False
    floor = options.position_margin_floor_ms
    return floor is None or m["position_margin_ms"] is None or m["position_margin_ms"] >= floor


def runs_of(c: Candidate, options: TuneOptions) -> list[tuple[FlyConfig, bool, bool]]:
    """The flights that score a candidate: every wind × seed."""
    gains = GainSet(every_run=tuple(c.changes), observer=c.observer)
    return [(FlyConfig(duration_s=options.duration_s, wind_speed_m_s=options.wind_speed_m_s,
                       gust_m_s=options.gust_m_s, turbulence=turb, seed=seed, gains=gains,
                       observer=c.observer or FlightOptions().observer, compensation="on" if c.compensation else "off"),
             c.compensation, c.position_compensation)
            for turb in options.winds for seed in range(options.seeds)]


class Flyer:
    """Flies candidates' runs on a process pool kept for the whole search (the sweep's chunks)."""

    def __init__(self, workers: int | None) -> None:
        from app.sweep.runner import default_workers

        self.workers = workers or default_workers()
        self.pool = ProcessPoolExecutor(max_workers=self.workers) if self.workers > 1 else None
        self.flights = 0

    def fly(self, runs: Sequence) -> list[dict]:
        from app.sweep.runner import _fly_chunk, _place, _planned

        out: list = [None] * len(runs)
        planned = _planned(runs, self.workers)
        if self.pool is None:
            for where, chunk in planned:
                _place(out, where, _fly_chunk(chunk))
        else:
            futures = [(where, self.pool.submit(_fly_chunk, chunk)) for where, chunk in planned]
            for where, f in futures:
                _place(out, where, f.result())
        self.flights += len(runs)
        return out

    def close(self) -> None:
        if self.pool is not None:
            self.pool.shutdown(cancel_futures=True)


def score(results: Sequence[dict], metric: str) -> float:
    """Pooled RMS of ``metric`` over the runs; inf when one diverged."""
    from app.sweep.aggregate import diverged

    if any(diverged(r) for r in results):
        return math.inf
    return math.sqrt(sum(r[metric] ** 2 for r in results) / len(results))


@dataclass
class StageResult:
    best: Candidate
    objective: float
    start_objective: float
    evaluated: int = 0
    trace: list = field(default_factory=list)


def coordinate_search(start: Candidate, params: Sequence[str], metric: str, options: TuneOptions, flyer: Flyer,
                      deadline: float, log: Callable[[str], None] | None = None) -> StageResult:
    """The module docstring's coordinate search over ``params`` from ``start`` (feasible or not)."""
    cache: dict[Candidate, float] = {}

    def evaluate(cands: list[Candidate]) -> list[float]:
        todo = [c for c in dict.fromkeys(cands) if c not in cache]
        runs, spans = [], []
        for c in todo:
            r = runs_of(c, options)
            spans.append((c, len(runs), len(runs) + len(r)))
            runs += r
        if runs:
            flown = flyer.fly(runs)
            for c, a, b in spans:
                cache[c] = score(flown[a:b], metric)
        return [cache[c] for c in cands]

    base = dict(default_gains())
    values = {p: dict(start.changes).get(p, base[p]) for p in params}
    best = start
    for p, v in values.items():
        best = best.moved(p, v)
    best_obj = evaluate([best])[0] if feasible(best, options) else math.inf
    result = StageResult(best, best_obj, best_obj)
    steps = {p: 0.25 * (SPEC_BY_NAME[p].max - SPEC_BY_NAME[p].min) for p in params}
    while time.monotonic() < deadline and any(steps[p] >= MIN_STEP_FRACTION * (SPEC_BY_NAME[p].max -
                                                                            SPEC_BY_NAME[p].min) for p in params):
        moves = []
        for p in params:
            spec, cur = SPEC_BY_NAME[p], dict(best.changes)[p]
            for v in (cur - steps[p], cur + steps[p]):
                v = round(min(spec.max, max(spec.min, v)), 6)
                if v != cur:
                    cand = best.moved(p, v)
                    if feasible(cand, options):
                        moves.append(cand)
        objs = evaluate(moves) if moves else []
        result.evaluated = len(cache)
        i = min(range(len(moves)), key=objs.__getitem__) if moves else -1
        if i >= 0 and objs[i] < best_obj:
            best, best_obj = moves[i], objs[i]
            result.trace.append((dict(best.changes), best_obj))
            if log:
                log(f"  {metric} {best_obj:.4f}: {', '.join(f'{k} {v:g}' for k, v in best.changes)}")
        else:
            steps = {p: s / 2.0 for p, s in steps.items()}
    result.best, result.objective = best, best_obj
    return result


def kind_parameters(kind: str) -> tuple[str, ...]:
    """The spec's parameters of an observer kind: those named ``<kind>_…``, else obs_h and obs_c."""
    prefix = kind.split("-")[0] + "_"
    own = tuple(n for n in SPEC_BY_NAME if n.startswith(prefix))
    return own or ("obs_h", "obs_c")
