"""The immutable picture of the flight that the loop publishes and every consumer reads."""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Mapping, Optional

from app.survey.live_status import MissionStatus

Vec3 = tuple[float, float, float]
AXES = ("roll", "pitch", "yaw")


@dataclass(frozen=True)
class WindInfo:
    """Wind settings (simulator) and, where known, the true wind vector at the vehicle."""

    model: Optional[str] = None
    speed_m_s: Optional[float] = None
    gust_m_s: Optional[float] = None
    from_deg: Optional[float] = None
    true_ned_m_s: Optional[Vec3] = None

    def to_api(self) -> dict:
        v = self.true_ned_m_s
        speed_now = None if v is None else math.hypot(v[0], v[1])
        from_now = None if v is None or speed_now < 1e-9 else (math.degrees(math.atan2(-v[1], -v[0])) % 360.0)
        return {"model": self.model, "speed_m_s": self.speed_m_s, "gust_m_s": self.gust_m_s, "from_deg": self.from_deg,
                "true_ned_m_s": None if v is None else {"n": v[0], "e": v[1], "d": v[2]},
                "current_speed_m_s": speed_now, "current_from_deg": from_now}


@dataclass(frozen=True)
class WindEstimateInfo:
    """A wind estimate (not the simulator's truth): horizontal speed, the bearing it comes FROM,
    whether it is valid now, and whose it is: "onboard" (the gustguard firmware's, from δ̂_p and
    its nominal drag model; a gustguard vehicle's WIND_COV), "ground" (the server's, from a stock
    vehicle's telemetry) or "vehicle" (the autopilot's own: ArduPilot WIND, PX4 WIND_COV)."""

    speed_m_s: float
    from_deg: float
    valid: bool
    origin: str = "onboard"
    # a ground-side estimate only: is its speed calibrated to this airframe's drag (its bearing holds
    # either way: ``bearing_valid``), and how ("bearing only; speed not yet calibrated", ...); None elsewhere
    calibrated: Optional[bool] = None
    bearing_valid: Optional[bool] = None
    calibration: str = ""

    def to_api(self) -> dict:
        out = {"speed_m_s": self.speed_m_s, "from_deg": self.from_deg, "valid": self.valid, "origin": self.origin}
        if self.calibrated is not None:
            out.update(calibrated=self.calibrated, bearing_valid=self.bearing_valid, calibration=self.calibration)
        return out


@dataclass(frozen=True)
class Snapshot:
    t_s: float = 0.0
    source: str = "sim"
    loop_hz: float = 0.0
    paused: bool = False
    compensation: bool = True
    gains: Mapping[str, float] = field(default_factory=dict)
    attitude_rad: Vec3 = (0.0, 0.0, 0.0)
    attitude_ref_rad: Vec3 = (0.0, 0.0, 0.0)
    q_wxyz: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    position_ned_m: Vec3 = (0.0, 0.0, 0.0)  # navigation solution
    setpoint_ned_m: Vec3 = (0.0, 0.0, 0.0)
    true_position_ned_m: Optional[Vec3] = None  # simulator only
    velocity_ned_m_s: Vec3 = (0.0, 0.0, 0.0)
    disturbance: Optional[Vec3] = None  # δ_true, rad/s² (simulator, or GG_DTRUE from a gustguard vehicle)
    estimate: Optional[Vec3] = None  # δ̂, rad/s²
    estimate_origin: str = "onboard"  # "onboard" | "ground" (computed from telemetry by the server)
    wind: WindInfo = field(default_factory=WindInfo)
    motor_thrust_n: tuple[float, ...] = ()
    armed: bool = True
    mode: str = "POSITION"
    alerts: tuple[str, ...] = ()
    link: Optional[Mapping[str, object]] = None  # MAVLink link state; None for the built-in simulator
    # a replayed frame's place in its recording (the recorder's session time, which keeps increasing
    # across a reset while t_s goes back to 0); None for a live source
    session_t_s: Optional[float] = None
    # compensation is on but fading back in after an observer-gain change (app/control/gain_change.py)
    compensation_settling: bool = False
    position_compensation: bool = False  # comp_pos: a = PD − δ̂_p (the translational switch)
    wind_estimate: Optional[WindEstimateInfo] = None  # ours (onboard or ground-side)
    vehicle_wind: Optional[WindEstimateInfo] = None  # the autopilot's own, where it sends one
    mission: Optional[MissionStatus] = None  # the live survey (app/survey/live_status.py); None = never started
    # "ok", or "starting" while the source gets ready (the built-in simulator warming its compiled
    # flight code up: nothing flies and every action is refused until then), with the reason
    status: str = "ok"
    starting_reason: Optional[str] = None
    speedup: float = 1.0  # simulated seconds per real second asked for (built-in simulator; 1 elsewhere)
    achieved_speedup: Optional[float] = None  # measured over the last ~2 s (simulator); None where unknown
    real_time_s: Optional[float] = None  # real seconds this flight has flown (not paused); None: not tracked

    def to_api(self) -> dict:
        """The ``GET /api/state`` object (angles in degrees, disturbances in rad/s²)."""
        def axes(v, scale=1.0):
            return None if v is None else {a: v[i] * scale for i, a in enumerate(AXES)}

        def ned(v):
            return None if v is None else {"n": v[0], "e": v[1], "d": v[2]}

        deg = 180.0 / math.pi
        err = (self.position_ned_m[0] - self.setpoint_ned_m[0], self.position_ned_m[1] - self.setpoint_ned_m[1])
        return {
            "t": self.t_s,
            "source": self.source,
            "loop_hz": self.loop_hz,
            "paused": self.paused,
            "attitude_deg": axes(self.attitude_rad, deg),
            "attitude_ref_deg": axes(self.attitude_ref_rad, deg),
            "q_wxyz": list(self.q_wxyz),
            "position_m": ned(self.position_ned_m),
            "setpoint_m": ned(self.setpoint_ned_m),
            "position_error_m": {"n": err[0], "e": err[1], "horizontal": math.hypot(*err)},
            "true_position_m": ned(self.true_position_ned_m),
            "velocity_m_s": ned(self.velocity_ned_m_s),
            "disturbance": axes(self.disturbance),
            "estimate": axes(self.estimate),
            "estimate_origin": self.estimate_origin,
            "compensation": self.compensation,
            "gains": dict(self.gains),
            "wind": self.wind.to_api(),
            "motor_thrust_n": list(self.motor_thrust_n),
            "armed": self.armed,
            "mode": self.mode,
            "alerts": list(self.alerts),
            "link": None if self.link is None else dict(self.link),
            "session_t": self.session_t_s,
            "compensation_settling": self.compensation_settling,
            "position_compensation": self.position_compensation,
            "wind_estimate": None if self.wind_estimate is None else self.wind_estimate.to_api(),
            "vehicle_wind": None if self.vehicle_wind is None else self.vehicle_wind.to_api(),
            "mission": (MissionStatus() if self.mission is None else self.mission).to_api(),
            "status": self.status,
            "starting_reason": self.starting_reason,
            "speedup": self.speedup,
            "achieved_speedup": self.achieved_speedup,
            "sim_time_s": self.t_s,
            "real_time_s": self.real_time_s,
        }
