"""The tune driver: the stages of ``app.tune.search`` for the PID and for each observer kind, the budget
shared between them, and the result (the gains file's contents and the table's rows).

Budget: the stages run one after another; each gets the remaining time divided by the stages still to
run. A configuration whose default is infeasible at the floor starts from a feasible point near the
default (``_feasible_start``: a small grid over its attitude parameters, then a bisection back towards the
default); one with no feasible point there is reported as such and not searched.
"""
from __future__ import annotations

import itertools
import math
import time
from typing import Callable

from app.control.params import SPEC_BY_NAME, default_gains
from app.flight_options import FlightOptions
from app.tune.gains_file import gains_document
from app.tune.search import (ATTITUDE_COMPENSATED, ATTITUDE_PID, POSITION_COMPENSATED, POSITION_PID, Candidate,
                             Flyer, TuneOptions, candidate_margins, coordinate_search, feasible, kind_parameters,
                             runs_of, score)

GRID_LEVELS = 5
GRID_CHECKS_MAX = 120  # margin computations (~0.2 s each) a start may cost at most
BISECTIONS = 8  # along the line from the default to that grid point


def _observers(options: TuneOptions) -> tuple[str, ...]:
    from app.control.observer_registry import OBSERVERS

    kinds = tuple(OBSERVERS) if options.observers is None else options.observers
    for k in kinds:
        if k not in OBSERVERS:
            raise ValueError(f"unknown observer {k!r} (choose from {', '.join(OBSERVERS)})")
    return kinds


def default_candidate(kind: str | None) -> Candidate:
    """The default configuration: the PID (kind None), or the kind with the flight options' default h and c."""
    if kind is None:
        return Candidate(None, ())
    d = FlightOptions()
    return Candidate(kind, (("obs_c", d.c), ("obs_h", d.h)))


def _feasible_start(kind: str | None, params: tuple[str, ...], options: TuneOptions) -> Candidate | None:
    """The default configuration when it is feasible; else, from the feasible point of a grid over ``params``
    (GRID_LEVELS levels each over the operator's range) nearest to it (range-normalised distance, the
    GRID_CHECKS_MAX nearest tried), the feasible point on the line between the two nearest the default
    (bisection)."""
    start = default_candidate(kind)
    if feasible(start, options):
        return start
    here = {**dict(default_gains()), **dict(start.changes)}
    levels = [[SPEC_BY_NAME[p].min + i * (SPEC_BY_NAME[p].max - SPEC_BY_NAME[p].min) / (GRID_LEVELS - 1)
               for i in range(GRID_LEVELS)] for p in params]
    points = sorted(itertools.product(*levels), key=lambda values: sum(
        ((v - here[p]) / (SPEC_BY_NAME[p].max - SPEC_BY_NAME[p].min)) ** 2 for p, v in zip(params, values)))
    def at(t: float) -> Candidate:  # the point a fraction t of the way from the default to ``values``
        c = start
        for p, v in zip(params, values):
            c = c.moved(p, round(here[p] + t * (v - here[p]), 6))
        return c

    for values in points[:GRID_CHECKS_MAX]:
        if feasible(at(1.0), options):
            lo, hi = 0.0, 1.0  # infeasible at lo, feasible at hi: the feasible point nearest the default
            for _ in range(BISECTIONS):
                mid = 0.5 * (lo + hi)
                lo, hi = (lo, mid) if feasible(at(mid), options) else (mid, hi)
            return at(hi)
    return None


def _final(c: Candidate, options: TuneOptions, flyer: Flyer) -> dict:
    """Both pooled RMS figures and the margins of a configuration, flown on the tuning set."""
    flown = flyer.fly(runs_of(c, options))
    return {"attitude_rms_deg": score(flown, "attitude_rms_deg"), "position_rms_m": score(flown, "position_rms_m"),
            **candidate_margins(c)}


def tune(options: TuneOptions, log: Callable[[str], None] | None = None) -> dict:
    """Run the search; the JSON-ready result (``document``: the gains file to write)."""
    log = log or (lambda _line: None)
    kinds = _observers(options) if "compensated" in options.tune else ()
    stages_left = 2 * (("pid" in options.tune) + len(kinds))
    t0 = time.monotonic()
    end = t0 + options.budget_s
    flyer = Flyer(options.workers)
    out: dict = {"configs": {}}

    def deadline() -> float:
        nonlocal stages_left
        d = time.monotonic() + max(0.0, end - time.monotonic()) / max(1, stages_left)
        stages_left -= 1
        return d

    try:
        plans = ([("pid", None, ATTITUDE_PID, POSITION_PID, False)] if "pid" in options.tune else []) + \
                [("compensated", k, kind_parameters(k) + ATTITUDE_COMPENSATED, POSITION_COMPENSATED, True)
                 for k in kinds]
        for label, kind, att_params, pos_params, pos_comp in plans:
            name = "pid" if kind is None else kind
            log(f"tuning {name} (attitude: {', '.join(att_params)}; position: {', '.join(pos_params)})")
            start = _feasible_start(kind, att_params, options)
            if start is None or not feasible(start, options):
                stages_left -= 2
                out["configs"][name] = {"observer": kind, "feasible": False,
                                        "default": _final(default_candidate(kind), options, flyer)}
                log(f"  {name}: no configuration meets the margin floor")
                continue
            att = coordinate_search(start, att_params, "attitude_rms_deg", options, flyer, deadline(), log)
            with_pos = Candidate(att.best.observer, att.best.changes, pos_comp)
            pos = coordinate_search(with_pos, pos_params, "position_rms_m", options, flyer, deadline(), log)
            out["configs"][name] = {"observer": kind, "feasible": True, "kind": label,
                                    "gains": dict(pos.best.changes), "position_compensation": pos_comp,
                                    # the attitude stage's result (default position gains): for attitude comparisons
                                    "attitude_gains": dict(att.best.changes),
                                    "attitude_stage": {"attitude_rms_deg": att.objective,
                                                       "start_attitude_rms_deg": att.start_objective,
                                                       **candidate_margins(att.best)},
                                    "tuned": _final(pos.best, options, flyer),
                                    "default": _final(Candidate(kind, default_candidate(kind).changes, pos_comp),
                                                      options, flyer),
                                    "evaluated": att.evaluated + pos.evaluated}
    finally:
        flyer.close()
    comp = {k: v for k, v in out["configs"].items() if k != "pid" and v["feasible"]}
    best = min(comp, key=lambda k: comp[k]["attitude_stage"]["attitude_rms_deg"]) if comp else None
    out["best_compensated"] = best
    out["flights"] = flyer.flights
    out["wall_seconds"] = time.monotonic() - t0
    out["tuned_for"] = {"margin_floor_ms": options.margin_floor_ms,
                        "position_margin_floor_ms": options.position_margin_floor_ms,
                        "winds": list(options.winds), "seeds": list(range(options.seeds)),
                        "duration_s": options.duration_s, "wind_speed_m_s": options.wind_speed_m_s,
                        "gust_m_s": options.gust_m_s, "objective": "pooled RMS: attitude (attitude gains), "
                                                                    "nav position (position gains)"}
    pid = out["configs"].get("pid")
    achieved = {}
    if pid and pid["feasible"]:
        achieved["pid"] = pid["tuned"]
    if best:
        achieved["compensated"] = comp[best]["tuned"]
    out["document"] = gains_document(
        pid=pid["gains"] if pid and pid["feasible"] else None,
        compensated=comp[best]["gains"] if best else None, observer=best,
        tuned_for=out["tuned_for"], achieved=_finite(achieved),
        note="written by gustguard tune; fly/sweep/survey --gains FILE read it")
    return out


def _finite(x):
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, dict):
        return {k: _finite(v) for k, v in x.items()}
    return x
