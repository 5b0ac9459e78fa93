"""HTTP routes: call the FlightSource (through the SourceHolder), return what it confirmed.

A command's answer is read from the source's snapshot after the command returns: every source
returns once the snapshot carrying the change is published (app/live/source.py). Gain changes are
validated by the source alone (the parameter spec: ParamError → 422). What only some sources can
do comes through ``app.api.capabilities.needs`` (409 with the reason otherwise).
"""
from __future__ import annotations

import dataclasses
import json
from typing import Annotated, Any

from fastapi import APIRouter, Depends, HTTPException, Query, Request
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import JSONResponse

from app import wind_spec
from app.api.schemas import (CompensationIn, CompensationOut, GainsPatch, Health, LoopStats, ParamOut, PauseIn,
                             PauseOut, SpeedupIn, SpeedupOut, State, WindIn)
from app.api.capabilities import holder, needs
from app.api.state_json import state_dict
from app.control.gain_change import take_outcome
from app.control.params import PARAM_SPECS, ParamError
from app.live.capabilities import LOOP_TIMING, SIMULATED
from app.live.holder import SourceHolder
from app.live.source import LoopTiming, WindSettings

router = APIRouter(prefix="/api")


def _source(request: Request) -> SourceHolder:
    return holder(request)


@router.get("/health", response_model=Health,
            summary='Liveness, source and measured loop rate; "starting" (with the reason) until the loop runs')
def health(request: Request) -> dict:
    source = _source(request)
    snap = source.snapshot()
    status_snap = source.live.snapshot()  # a replay shown: the live loop's state
    starting = status_snap.status == "starting"
    return {"status": "starting" if starting else "ok",
            "starting_reason": status_snap.starting_reason if starting else None,
            "source": snap.source, "loop_hz": snap.loop_hz, "speedup": status_snap.speedup,
            "viser_port": request.app.state.viser_port,
            "baseline": _baseline(source), "capabilities": sorted(source.live_capabilities.names)}


def _baseline(source: SourceHolder) -> dict | None:
    """What the compensation switch flies when off (app/live/baseline.py); None for a vehicle's own."""
    sim = source.live_capabilities.get(SIMULATED)
    return None if sim is None else sim.baseline.as_dict()


@router.get("/state", response_model=State, summary="The latest flight state (deg, m, rad/s²)")
def state(request: Request) -> dict:
    return state_dict(_source(request).snapshot())


@router.get("/params", response_model=list[ParamOut], summary="The parameter spec (ranges, defaults, units)")
def params() -> list[dict]:
    return [dataclasses.asdict(p) for p in PARAM_SPECS]


@router.get("/gains", response_model=dict[str, float], summary="Current gains")
def get_gains(request: Request) -> dict:
    return dict(_source(request).snapshot().gains)


def _body_error(msg: str, kind: str) -> HTTPException:
    return HTTPException(status_code=422, detail=[{"loc": ["body"], "msg": msg, "type": kind}])


@router.put("/gains", response_model=dict[str, float],
            summary="Change some gains (all-or-nothing; unknown or out-of-range → 422 and nothing changes)",
            description="Answers the gains in force once the change is applied. Changes reach the flight at most "
                        "every 0.1 s (simulated): the header `Gain-Change` says `applied` (at once), `queued` (it "
                        "waited for its turn) or `merged` (it joined a waiting change; the latest value of each "
                        "gain wins), and `Gain-Change-Waited-Ms` how long it waited.",
            openapi_extra={"requestBody": {"required": True, "content": {
                "application/json": {"schema": GainsPatch.model_json_schema()}}}})
async def put_gains(request: Request) -> dict:
    raw = await request.body()
    try:
        changes: Any = json.loads(raw)
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise _body_error(f"malformed JSON: {exc}", "json_invalid")
    if not isinstance(changes, dict):
        raise _body_error(f"expected a JSON object of gain: value, got {type(changes).__name__}", "dict_type")
    bools = [f"{name}: expected a number, got bool {value!r}" for name, value in changes.items()
             if isinstance(value, bool)]
    if bools:  # (ParamSpec.check takes a bool as 0/1 for the 3D panel's switch; JSON true is not a number)
        raise ParamError(bools)
    source = _source(request)

    def apply():
        take_outcome()  # noted per thread: nothing left from an earlier request in this one
        return source.set_gains(changes), take_outcome()
    gains, outcome = await run_in_threadpool(apply)  # the source validates: ParamError → 422 (errors.py)
    headers = {}
    if outcome is not None:  # paced by the loop (app/control/gain_change.py GainChangeGovernor)
        headers = {"Gain-Change": outcome[0], "Gain-Change-Waited-Ms": f"{1e3 * outcome[1]:.0f}"}
    return JSONResponse(dict(gains), headers=headers)


@router.put("/compensation", response_model=CompensationOut, summary="Disturbance compensation on/off")
def put_compensation(body: CompensationIn, request: Request) -> dict:
    source = _source(request)
    enabled = bool(source.set_compensation(body.enabled))  # returns once the snapshot shows it
    return {"enabled": enabled}


@router.get("/wind", summary="Wind settings and, in the simulator, the true wind now; accepted models and limits")
def get_wind(request: Request) -> dict:
    return {**_source(request).snapshot().wind.to_api(), "models": list(wind_spec.MODELS),
            "speed_max_m_s": wind_spec.WIND_SPEED_MAX_M_S, "gust_max_m_s": wind_spec.GUST_MAX_M_S}


@router.put("/wind", summary="Simulator wind (409 for a real vehicle or a replay)",
            dependencies=[Depends(needs(SIMULATED, "set the wind"))])
def put_wind(body: WindIn, request: Request) -> dict:
    source = _source(request)
    try:
        source.set_wind(WindSettings(speed_m_s=body.speed_m_s, gust_m_s=body.gust_m_s, from_deg=body.from_deg,
                                     model=body.model))
    except ValueError as exc:
        raise _body_error(str(exc), "value_error")
    return source.snapshot().wind.to_api()


@router.post("/reset", summary="Restart the flight (simulator: back to the hold point)")
def reset(request: Request) -> dict:
    source = _source(request)
    source.reset()
    return {"status": "reset", "t": source.snapshot().t_s}


@router.post("/pause", response_model=PauseOut, summary="Pause or resume the simulation")
def pause(body: PauseIn, request: Request) -> dict:
    source = _source(request)
    source.set_paused(body.paused)
    return {"paused": source.snapshot().paused}


@router.put("/sim/speedup", response_model=SpeedupOut,
            summary="The built-in simulator's pace: simulated seconds per real second, 1-10 (409 for a real vehicle)",
            dependencies=[Depends(needs(SIMULATED, "fly faster than real time", live_only=False))])
def put_speedup(body: SpeedupIn, request: Request) -> dict:
    source = _source(request)
    speedup = source.set_speedup(body.speedup)
    snap = source.live.snapshot()
    return {"speedup": speedup, "sim_time_s": snap.t_s, "real_time_s": snap.real_time_s}


@router.get("/debug/loop", response_model=LoopStats, summary="Loop timing: rate, ticks, overruns, lateness percentiles")
def debug_loop(timing: Annotated[LoopTiming, Depends(needs(LOOP_TIMING, "report its loop timing", live_only=False))],
               request: Request, last: int = Query(5000, ge=10, le=1_000_000, description="ticks to use")) -> dict:
    live = _source(request).live  # the live loop's timing, a replay shown or not
    samples = _copy_tail(timing.lateness_s, last)
    snap = live.snapshot()
    return {"source": live.source, "loop_hz": snap.loop_hz, "ticks": int(timing.ticks),
            "overruns": int(timing.overruns), "samples": len(samples),
            "lateness_ms": percentiles_ms(samples), "speedup": snap.speedup,
            "scheduling": [*request.app.state.loop_scheduling, *timing.scheduling],
            "process_id": timing.process_id}


def _copy_tail(values, n: int) -> list[float]:
    for _ in range(5):  # the loop thread appends meanwhile; a copy can race with it
        try:
            data = list(values)
            return data[-n:]
        except RuntimeError:
            continue
    return []


def percentiles_ms(samples_s: list[float]) -> dict[str, float]:
    """p50/p90/p99/p99.9/max (ms). numpy's sort lets go of the GIL (a sorted() of the loop's
    20 000 samples held it ~2.5 ms: a late tick for every anonymous GET /api/debug/loop)."""
    if not samples_s:
        return {}
    import numpy as np

    s = np.sort(np.asarray(samples_s, dtype=float))

    def q(p: float) -> float:
        return float(s[min(len(s) - 1, int(p * len(s)))]) * 1000.0
    return {"p50": q(0.50), "p90": q(0.90), "p99": q(0.99), "p999": q(0.999), "max": float(s[-1]) * 1000.0}
