"""Vehicle actions for a MAVLink vehicle: arm/disarm, flight mode, takeoff, land.

They exist only on a MAVLink link (the built-in simulator is always armed and flying → 409)
and, like every mutating route, need the operator token (app/auth.py middleware). The answer
says whether the vehicle ACCEPTED the command (its COMMAND_ACK); a refusal is a 409 with the
reason, a dead link a 503. Every attempt is journalled.
"""
from __future__ import annotations

from fastapi import APIRouter, HTTPException, Request
from fastapi.concurrency import run_in_threadpool
from pydantic import BaseModel, ConfigDict, Field, StrictBool

from app.source import NotSupported

router = APIRouter(prefix="/api/vehicle", tags=["vehicle"])


class ArmIn(BaseModel):
    model_config = ConfigDict(extra="forbid")
    armed: StrictBool
    force: StrictBool = False  # PX4's 21196: disarm in the air / skip pre-arm checks


class ModeIn(BaseModel):
    model_config = ConfigDict(extra="forbid")
    mode: str = Field(min_length=1, max_length=32, description="PX4 mode name, e.g. POSCTL, AUTO.LOITER, OFFBOARD")


class ActionOut(BaseModel):
    accepted: bool
    armed: bool
    mode: str


def _vehicle(request: Request):
    holder = request.app.state.source
    if getattr(holder, "replay", None) is not None:
        raise NotSupported("a replay is read-only: go back to live to command the vehicle")
    vehicle = holder.live
    if not hasattr(vehicle, "arm"):
        raise NotSupported("the built-in simulator is always armed and flying; arm, mode, takeoff and land "
                           "are actions of a MAVLink vehicle (serve --source mavlink)")
    return holder, vehicle


async def _act(request: Request, what: str, new, call, *args) -> dict:
    holder, vehicle = _vehicle(request)
    before = vehicle.snapshot()
    try:
        accepted = await run_in_threadpool(call, *args)  # SourceUnavailable → 503
    except ValueError as exc:  # e.g. an unknown mode name
        raise HTTPException(422, str(exc)) from None
    holder.note(what, None, {"requested": new, "accepted": accepted})
    if not accepted:
        raise HTTPException(409, f"the vehicle refused {what} {new!r} (see its STATUSTEXT in the alerts)")
    after = vehicle.snapshot()
    return {"accepted": True, "armed": after.armed if after.t_s >= before.t_s else before.armed, "mode": after.mode}


@router.post("/arm", response_model=ActionOut, summary="Arm or disarm the MAVLink vehicle")
async def arm(body: ArmIn, request: Request) -> dict:
    _, vehicle = _vehicle(request)
    return await _act(request, "armed", body.armed, vehicle.arm if body.armed else vehicle.disarm, body.force)


@router.put("/mode", response_model=ActionOut, summary="Set the flight mode (PX4 names)")
async def mode(body: ModeIn, request: Request) -> dict:
    _, vehicle = _vehicle(request)
    return await _act(request, "mode", body.mode, vehicle.set_mode_px4, body.mode)


@router.post("/takeoff", response_model=ActionOut, summary="Take off to the vehicle's default altitude")
async def takeoff(request: Request) -> dict:
    _, vehicle = _vehicle(request)
    return await _act(request, "takeoff", True, vehicle.takeoff)


@router.post("/land", response_model=ActionOut, summary="Land where the vehicle is")
async def land(request: Request) -> dict:
    _, vehicle = _vehicle(request)
    return await _act(request, "land", True, vehicle.land)
