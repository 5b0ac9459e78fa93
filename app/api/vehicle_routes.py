"""Vehicle actions for a MAVLink vehicle: arm/disarm, flight mode, takeoff, land, return to launch,
and the modes the vehicle's autopilot has.

They exist only on a MAVLink link (the built-in simulator is always armed and flying → 409, as
while a replay is shown: the ``vehicle_actions`` / ``airframe`` capabilities, app/api/capabilities.py)
and, like every mutating route, need the operator token (app/auth.py middleware). Each is done
the way the followed autopilot (PX4 or ArduPilot, from its HEARTBEAT) needs it — see
``app.vehicles.mavlink_link.actions``. A bad request (unknown mode name, a NaN / negative /
absurd altitude) is a 422 and nothing is sent; a refusal (by the vehicle, or because it cannot
work now: disarmed, ...) a 409 with the reason; a dead link a 503. An accepted action waits
briefly for the vehicle to show the new state: ``confirmed`` says whether it did, and
``armed`` / ``mode`` are what its heartbeat says after. Every attempt is journalled. Commands follow
MAVLink's command protocol (resent with the confirmation field incremented, QGroundControl's 3 × 3 s);
a COMMAND_ACK that has not come while the telemetry shows the action happening is a 202 with
``acknowledged`` false and the note "sent, not acknowledged yet; climbing" (or armed, in MODE, ...),
not a failure.

ArduPilot takes off only in GUIDED: the takeoff route switches it to GUIDED first (as
QGroundControl does) and says so in ``note``.
"""
from __future__ import annotations

from typing import Annotated, Optional

from fastapi import APIRouter, Depends, HTTPException, Request
from fastapi.responses import JSONResponse
from fastapi.concurrency import run_in_threadpool
from pydantic import BaseModel, ConfigDict, Field, StrictBool

from app.api.capabilities import holder, needs
from app.live.capabilities import AIRFRAME, VEHICLE_ACTIONS
from app.live.source import AirframeProfile, VehicleActions
from app.vehicles import modes
from app.vehicles.mavlink_link.actions import TAKEOFF_DEFAULT_M, TAKEOFF_MAX_M, TAKEOFF_MIN_M, Refused
from app.vehicles.mavlink_link.airframe_profile import profile_model

router = APIRouter(prefix="/api/vehicle", tags=["vehicle"])


class ArmIn(BaseModel):
    model_config = ConfigDict(extra="forbid")
    armed: StrictBool
    force: StrictBool = False  # 21196: disarm in the air / skip pre-arm checks


class ModeIn(BaseModel):
    model_config = ConfigDict(extra="forbid")
    mode: str = Field(min_length=1, max_length=32,
                      description="the autopilot's own mode name (GET /api/vehicle/modes), e.g. POSCTL or GUIDED")


class TakeoffIn(BaseModel):
    model_config = ConfigDict(extra="forbid")
    altitude_m: float = Field(TAKEOFF_DEFAULT_M, ge=TAKEOFF_MIN_M, le=TAKEOFF_MAX_M, allow_inf_nan=False,
                              description="target height above home, m")


class ActionOut(BaseModel):
    accepted: bool
    acknowledged: bool = Field(True, description="the vehicle's COMMAND_ACK came; false (HTTP 202): not yet, "
                                                 "but its telemetry shows the action happening")
    confirmed: bool = Field(description="the vehicle showed the new state (heartbeat / telemetry) within a few s")
    armed: bool
    mode: str
    note: str = ""


class ModesOut(BaseModel):
    autopilot: Optional[str] = Field(description='"px4", "ardupilot", or null (no heartbeat / another autopilot)')
    modes: list[str]
    current: Optional[str]
    takeoff_mode: Optional[str] = Field(description="the mode a takeoff needs (ArduPilot GUIDED); null: any")


Vehicle = Annotated[VehicleActions, Depends(needs(VEHICLE_ACTIONS, "arm, change mode, take off or land"))]
Airframe = Annotated[AirframeProfile, Depends(needs(AIRFRAME, "take an airframe profile"))]


async def _act(request: Request, vehicle: VehicleActions, what: str, new, call, *args) -> dict:
    journal = holder(request)
    try:
        result = await run_in_threadpool(call, *args)  # SourceUnavailable → 503
    except ValueError as exc:  # e.g. an unknown mode name: nothing was sent
        journal.note(what, None, {"requested": new, "accepted": False, "reason": str(exc)})
        raise HTTPException(422, str(exc)) from None
    except Refused as exc:
        journal.note(what, None, {"requested": new, "accepted": False, "reason": str(exc)})
        raise HTTPException(409, str(exc)) from None
    journal.note(what, None, {"requested": new, "accepted": True, "confirmed": result.confirmed,
                             "acknowledged": result.acknowledged})
    after = vehicle.snapshot()
    body = {"accepted": True, "acknowledged": result.acknowledged, "confirmed": result.confirmed,
            "armed": after.armed, "mode": after.mode, "note": result.note}
    if not result.acknowledged:  # sent, the vehicle is doing it, its COMMAND_ACK has not come (yet)
        return JSONResponse(status_code=202, content=body)
    return body


@router.post("/arm", response_model=ActionOut, summary="Arm or disarm the MAVLink vehicle")
async def arm(body: ArmIn, request: Request, vehicle: Vehicle) -> dict:
    return await _act(request, vehicle, "armed", body.armed, vehicle.arm if body.armed else vehicle.disarm, body.force)


@router.get("/modes", response_model=ModesOut, summary="The flight modes of the vehicle's autopilot")
def get_modes(vehicle: Vehicle) -> dict:
    kind = vehicle.autopilot_kind
    snap = vehicle.snapshot()
    return {"autopilot": kind, "modes": modes.mode_names(kind), "current": snap.mode if kind else None,
            "takeoff_mode": modes.TAKEOFF_MODE.get(kind) if kind else None}


@router.put("/mode", response_model=ActionOut, summary="Set the flight mode (the autopilot's own names)")
async def mode(body: ModeIn, request: Request, vehicle: Vehicle) -> dict:
    return await _act(request, vehicle, "mode", body.mode, vehicle.set_mode, body.mode)


@router.post("/takeoff", response_model=ActionOut, summary="Take off to altitude_m above home (default 10 m)")
async def takeoff(request: Request, vehicle: Vehicle, body: Optional[TakeoffIn] = None) -> dict:
    alt = (body or TakeoffIn()).altitude_m
    return await _act(request, vehicle, "takeoff", alt, vehicle.takeoff, alt)


@router.post("/land", response_model=ActionOut, summary="Land where the vehicle is")
async def land(request: Request, vehicle: Vehicle) -> dict:
    return await _act(request, vehicle, "land", True, vehicle.land)


@router.post("/rtl", response_model=ActionOut, summary="Return to launch (home) and land there")
async def rtl(request: Request, vehicle: Vehicle) -> dict:
    return await _act(request, vehicle, "rtl", True, vehicle.return_to_launch)


class AirframeIn(BaseModel):
    """The flown airframe's profile (SI units): fields left out keep gustguard's nominal values."""
    model_config = ConfigDict(extra="forbid")
    mass_kg: Optional[float] = Field(None, allow_inf_nan=False)
    drag_lin_xy_n_per_m_s: Optional[float] = Field(None, allow_inf_nan=False)
    drag_quad_xy_n_per_m2_s2: Optional[float] = Field(None, allow_inf_nan=False)
    drag_lin_z_n_per_m_s: Optional[float] = Field(None, allow_inf_nan=False)
    drag_quad_z_n_per_m2_s2: Optional[float] = Field(None, allow_inf_nan=False)
    drag_scale: Optional[float] = Field(None, allow_inf_nan=False, description="every drag coefficient × this")


@router.put("/airframe", summary="The flown airframe's mass and drag, for the ground-side wind estimate")
def put_airframe(body: AirframeIn, vehicle: Airframe) -> dict:
    try:
        model = profile_model({k: v for k, v in body.model_dump().items() if v is not None})
    except ValueError as exc:
        raise HTTPException(422, str(exc)) from None
    vehicle.set_airframe(model)
    return {"calibration": vehicle.ground_wind.calibration.to_api()}


@router.delete("/airframe", summary="Forget the airframe profile: the drag is identified in flight again")
def delete_airframe(vehicle: Airframe) -> dict:
    vehicle.set_airframe(None)
    return {"calibration": vehicle.ground_wind.calibration.to_api()}
