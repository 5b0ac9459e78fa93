"""Request and response bodies of the API (pydantic). Gain limits come from app.control.params."""
from __future__ import annotations

from typing import Any, Literal, Optional

from pydantic import BaseModel, ConfigDict, Field, StrictBool, create_model

from app import wind_spec
from app.control.params import PARAM_SPECS
from app.live.speedup import SPEEDUP

WindModel = Literal[wind_spec.MODELS]  # type: ignore[valid-type]


class Health(BaseModel):
    status: Literal["ok", "starting"] = Field(
        description='"starting" until the flight loop runs (nothing flies, every action is refused), then "ok"')
    starting_reason: Optional[str] = Field(None, description="what it is doing while starting, for the operator")
    source: str = Field(description='"sim" or "mavlink"')
    loop_hz: float = Field(description="measured loop rate, Hz")
    viser_port: Optional[int] = Field(None, description="port of the 3D view (viser), on the same host")
    speedup: float = Field(1.0, description="simulated seconds per real second (built-in simulator)")
    baseline: Optional[dict] = Field(None, description='the built-in simulator\'s PID baseline (compensation off): '
                                     '{"label", "file", "margin_floor_ms", "gains"}; null for a vehicle')
    capabilities: list[str] = Field(default_factory=list, description=(
        "what the live source can do beyond gains, compensation, reset and pause (a route needing one it lacks "
        "answers 409 with the reason): simulated (wind, speed-up, fault drills), vehicle_actions (arm, mode, "
        "takeoff, land, RTL), airframe, missions, loop_timing"))


class SpeedupIn(BaseModel):
    model_config = ConfigDict(extra="forbid")
    speedup: SPEEDUP.field() = Field(description=SPEEDUP.description)


class SpeedupOut(BaseModel):
    speedup: float = Field(description="the pace the simulator flies at now")
    sim_time_s: float = Field(description="simulated time of this flight, s")
    real_time_s: Optional[float] = Field(None, description="real time this flight has flown, s")


class CompensationIn(BaseModel):
    model_config = ConfigDict(extra="forbid")
    enabled: StrictBool


class CompensationOut(BaseModel):
    enabled: bool = Field(description="the state the source confirmed")


class PauseIn(BaseModel):
    model_config = ConfigDict(extra="forbid")
    paused: StrictBool


class PauseOut(BaseModel):
    paused: bool


class WindIn(BaseModel):
    """Limits and messages from app/wind_spec.py (the CLIs' --wind-* options use the same)."""
    model_config = ConfigDict(extra="forbid")
    speed_m_s: wind_spec.WIND_SPEED.field() = Field(description=wind_spec.WIND_SPEED.description)
    gust_m_s: wind_spec.GUST.field() = Field(description=wind_spec.GUST.description)
    from_deg: wind_spec.FROM_DEG.field() = Field(description=wind_spec.FROM_DEG.description)
    model: WindModel = Field(description="wind model")


class ParamOut(BaseModel):
    name: str
    mavlink_id: str
    default: float
    min: float
    max: float
    unit: str
    description: str
    integer: bool
    step: float


class LoopStats(BaseModel):
    source: str
    loop_hz: float = Field(description="measured rate over the last ~2 s, Hz")
    ticks: int
    overruns: int = Field(description="ticks dropped because the loop fell more than 0.1 s behind")
    samples: int = Field(description="ticks the lateness figures are computed from")
    lateness_ms: dict[str, float] = Field(description="tick lateness behind schedule: p50, p90, p99, p999, max (ms)")
    speedup: float = Field(1.0, description="the pace asked (the schedule lateness is measured against)")
    scheduling: list[str] = Field(default_factory=list,
                                  description="how the server keeps the loop on time, as set at start-up: the "
                                              "threads' nice values and policy, the CPU wake-up latency asked")
    process_id: Optional[int] = Field(None, description="the process the loop flies in: the server's, or its flight "
                                                        "process (serve's default)")


class State(BaseModel):
    """The flight state (see Snapshot.to_api): angles in degrees, disturbances in rad/s², SI otherwise."""
    model_config = ConfigDict(extra="allow")
    t: float
    source: str
    attitude_deg: dict[str, Optional[float]]
    position_m: dict[str, Optional[float]]
    disturbance: Optional[dict[str, Optional[float]]]
    estimate: Optional[dict[str, Optional[float]]]
    compensation: bool
    gains: dict[str, Optional[float]]
    wind: dict[str, Any]
    position_compensation: bool = Field(False, description="position compensation (comp_pos) on")
    wind_estimate: Optional[dict[str, Any]] = Field(
        None, description="the wind estimate from the translational observer: speed_m_s, from_deg (the bearing it "
                          "comes FROM), valid, origin (onboard | ground); null where there is none")
    vehicle_wind: Optional[dict[str, Any]] = Field(
        None, description="the autopilot's own wind estimate (ArduPilot WIND, PX4 WIND_COV), same fields")
    session_t: Optional[float] = Field(
        None, description="a replay: the frame's place in its recording (session time: t until the first reset, "
                          "then on from there while t goes back to 0); null live")


def _gains_patch_model() -> type[BaseModel]:
    """A schema for the OpenAPI page only: every gain optional, with its range from the spec."""
    fields: dict[str, Any] = {}
    for p in PARAM_SPECS:
        kind = int if p.integer else float
        fields[p.name] = (Optional[kind], Field(None, ge=p.min, le=p.max,
                                                 description=f"{p.description} [{p.unit or '-'}], default {p.default:g}"))
    return create_model("GainsPatch", __config__=ConfigDict(extra="forbid"), **fields)


GainsPatch = _gains_patch_model()
