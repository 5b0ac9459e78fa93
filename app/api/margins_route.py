"""POST /api/margins: the attitude loop's margins for a candidate gain set, before it is applied.

The operator page calls it on load, after each Apply and as gains are edited (the gain card always
shows the margins of the gains in use or being typed) and warns when the candidate leaves less than
``MIN_DELAY_MARGIN_MS`` of airframe delay margin (or an unstable loop). Nothing changes: the
candidate is validated against the parameter spec (422 naming the field) and only evaluated.
Against the built-in simulator the margins use its airframe as flown (``--plant-*``); against a
MAVLink vehicle, the controller's own model (all that is known of a real airframe).
"""
from __future__ import annotations

import threading
from typing import Literal, Optional

from fastapi import APIRouter, Request
from fastapi.concurrency import run_in_threadpool
from pydantic import BaseModel, ConfigDict, Field, StrictBool

from app.api.capabilities import holder
from app.control.margins_indi import MARGIN_OBSERVERS
from app.control.params import DEFAULT_OBSERVER, updated_gains
from app.live.capabilities import SIMULATED

router = APIRouter(prefix="/api")
# the stated margin below which a gain change is warned about: the operator's range holds corners with
# less (the observer's h up to 60), so the card says so before Apply (DESIGN: a real airframe adds 5–15 ms)
MIN_DELAY_MARGIN_MS = 10.0
_compute_lock = threading.Lock()  # one computation at a time (~1 s of numpy): a burst cannot pile up


class MarginsIn(BaseModel):
    model_config = ConfigDict(extra="forbid")
    gains: dict[str, float] = Field(default_factory=dict,
                                    description="candidate changes on top of the current gains (spec names)")
    observer: Optional[Literal[MARGIN_OBSERVERS]] = Field(  # type: ignore[valid-type]
        None, description="observer to evaluate (default: the one flying)")
    compensation: Optional[StrictBool] = Field(None, description="default: the candidate's comp_en")


def _plant_and_observer(request: Request):
    from app.control.margins_report import nominal_plant_view, sim_plant_view

    sim = holder(request).live_capabilities.get(SIMULATED)
    if sim is not None:  # the built-in simulator: its airframe as flown
        config = sim.config
        return sim_plant_view(config.plant, rate_hz=config.rate_hz), "simulator airframe", config.observer
    return nominal_plant_view(), "controller model", DEFAULT_OBSERVER


def _warning(report: dict) -> Optional[str]:
    w = report["worst_roll_pitch"]
    if not w["stable"]:
        return "the linearised roll/pitch loop is UNSTABLE with these gains"
    dm_ms = 1e3 * w["delay_margin_s"]
    if dm_ms < MIN_DELAY_MARGIN_MS:
        return (f"only {dm_ms:.1f} ms of delay margin left (less than {MIN_DELAY_MARGIN_MS:g} ms): "
                f"a little more sensor or motor delay and the loop oscillates")
    return None


@router.post("/margins", summary="Margins (gain, phase, delay, disk; per axis) of a candidate gain set; changes nothing")
async def post_margins(body: MarginsIn, request: Request) -> dict:
    from app.control.margins_report import margins_report

    current = holder(request).snapshot().gains
    gains = updated_gains(current, body.gains)  # ParamError → 422 naming the field (errors.py)
    plant, plant_label, observer = _plant_and_observer(request)
    observer = body.observer or observer
    compensation = bool(gains["comp_en"]) if body.compensation is None else body.compensation

    work = request.app.state.costly  # app/api/costly.py: in its worker process (None: in a thread here)
    if work is not None:
        report = await work.run(margins_report, dict(gains), observer, compensation, plant, operator=True)
    else:
        def compute() -> dict:
            with _compute_lock:
                return margins_report(gains, observer, compensation, plant)

        report = await run_in_threadpool(compute)
    return {"gains": dict(gains), "observer": observer, "compensation": compensation, "plant": plant_label,
            "min_delay_margin_ms": MIN_DELAY_MARGIN_MS, "warning": _warning(report), "margins": report}
