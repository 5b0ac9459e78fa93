"""The live survey's HTTP routes: fly the planned survey on the live source.

* ``POST /api/mission``  body: the body of ``POST /api/survey/plan`` (``SurveyConfig`` fields)
  plus ``"end_action": "hold" | "return"`` and ``"without_photos": false`` → 202 and the mission
  status; 409 while one is being flown (or where the source cannot fly one, e.g. a replay); 409 with
  ``detail[0].type == "confirmation_required"`` when the vehicle has no camera configured (ArduPilot
  CAM1_TYPE 0, PX4 TRIG_MODE 0) or did not say: sent again with ``without_photos: true`` it flies
  without photos; 422 naming the field.
* ``GET /api/mission``  → the status (``MissionStatus.to_api``) plus ``lines_summary`` (per
  line: photos, tilt RMS, body-rate RMS, cross-track error), ``report`` (the quality report,
  once done), ``elapsed_s`` / ``planned_time_s`` where the source knows them.
* ``GET /api/mission/photos?since=N``  → ``{"photos": [...], "next": M}`` from photo index N.
* ``POST /api/mission/abort``  → the status; the vehicle holds where it is.

Operator routes like every other POST (``app/auth.py``: any unsafe method is).
"""
from __future__ import annotations

from typing import Literal

from fastapi import APIRouter, Body, Depends, HTTPException, Query, Request
from fastapi.concurrency import run_in_threadpool
from pydantic import StrictBool, create_model

from app.api.capabilities import holder, needs
from app.live.capabilities import MISSIONS, SIMULATED
from app.live.holder import SourceHolder
from app.survey.dashboard import SurveySettings, config_from_mapping
from app.survey.mission_ground import plan_and_ground
from app.survey.live_status import END_ACTIONS, MissionBusy, MissionStatus
from app.survey.config import SurveyConfig
from app.vehicles.mavlink_link.camera import CameraNotConfirmed

router = APIRouter(prefix="/api/mission", tags=["mission"])

MissionSettings = create_model("MissionSettings", __base__=SurveySettings,
                               end_action=(Literal[END_ACTIONS], "hold"),  # type: ignore[valid-type]
                               without_photos=(StrictBool, False))


def _holder(request: Request) -> SourceHolder:
    return holder(request)


def _unprocessable(field: str | None, msg: str) -> HTTPException:
    loc = ["body"] if field is None else ["body", field]
    return HTTPException(status_code=422, detail=[{"loc": loc, "msg": f"{field}: {msg}" if field else msg,
                                                   "type": "value_error"}])


def _culprit(fields: dict) -> str | None:
    """The setting that is bad by itself (SurveyConfig's messages say it in words), or None when
    only the combination is (e.g. a plan with too many photos)."""
    for name, value in fields.items():
        try:
            config_from_mapping({name: value})
        except (ValueError, TypeError):
            return name
    return None


def config_from_body(fields: dict) -> SurveyConfig:
    try:
        return config_from_mapping(fields)
    except (ValueError, TypeError) as exc:
        raise _unprocessable(_culprit(fields), str(exc)) from None


def _status_dict(source: SourceHolder) -> dict:
    return {**source.mission_status().to_api(), **source.mission_detail()}


@router.post("", status_code=202, summary="Fly the planned survey live (409 while one is flying)",
             dependencies=[Depends(needs(MISSIONS, "fly a survey"))])
async def start(request: Request, body: MissionSettings | None = Body(default=None)) -> dict:  # type: ignore[valid-type]
    fields = body.model_dump(exclude_unset=True) if body is not None else {}
    end_action = fields.pop("end_action", "hold")
    without_photos = fields.pop("without_photos", False)
    config = config_from_body(fields)
    holder = _holder(request)
    plan = await _plan_off_the_loop(request, holder, config)
    try:
        await run_in_threadpool(holder.start_mission, plan, end_action, config, without_photos)
    except MissionBusy as exc:
        raise HTTPException(status_code=409, detail=str(exc)) from None
    except CameraNotConfirmed as exc:  # no camera (or it did not say): the operator must confirm
        raise HTTPException(status_code=409, detail=[{
            "loc": ["body", "without_photos"], "type": "confirmation_required", "camera": exc.check.to_api(),
            "msg": f"{exc.check.text}: confirm a survey without photos (without_photos: true) or configure "
                   f"the camera"}]) from None
    return _status_dict(holder)


async def _plan_off_the_loop(request: Request, source: SourceHolder, config: SurveyConfig):
    """The plan (and the simulator's ground for it) built in the costly-work process (app/api/costly.py)."""
    work = request.app.state.costly  # set once in app/server.py
    sim = source.live_capabilities.get(SIMULATED)  # a vehicle flies over the real ground
    if work is None:
        return config.plan()
    plan, ground = await work.run(plan_and_ground, config, sim is not None, operator=True)
    if sim is not None and ground is not None:
        sim.use_mission_ground(config, plan, *ground)
    return plan


@router.get("", summary="The live survey: progress, per-line summary, and the quality report once done")
def status(request: Request) -> dict:
    return _status_dict(_holder(request))


@router.get("/photos", summary="The photos the live survey took, from index `since` on")
def photos(request: Request, since: int = Query(0, ge=0, le=1_000_000)) -> dict:
    got = _holder(request).mission_photos(since)
    return {"photos": [p.to_api() for p in got], "next": since + len(got)}


@router.post("/abort", summary="Abort the live survey: hold where it is",
             dependencies=[Depends(needs(MISSIONS, "abort a survey"))])
async def abort(request: Request) -> dict:
    holder = _holder(request)
    await run_in_threadpool(holder.abort_mission)
    return _status_dict(holder)


__all__ = ["router", "MissionSettings", "MissionStatus", "config_from_body"]
