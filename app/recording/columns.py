"""The telemetry CSV's row format, both ways: ``COLUMNS`` and ``snapshot_row`` (a snapshot as a row,
as the recorder writes it) and ``snapshot_from`` (a row read back as a snapshot, as the replay reads
it). An empty cell is unknown (None, or a non-finite value). The columns, in order: ``COLUMN_GETTERS``,
then ``session_t_s`` (format 3 on), the wind estimates and the live survey's mission status; a reader
that picks its columns by name reads an older session (without the later ones) as before.
"""
from __future__ import annotations

import math
from typing import Callable

from app.live.snapshot import Snapshot, WindEstimateInfo, WindInfo
from app.survey.live_status import MissionStatus

__all__ = ["COLUMNS", "COLUMN_GETTERS", "MISSION_GETTERS", "snapshot_row", "snapshot_from"]


def _vec(name: str, n: int, get: Callable[[Snapshot], object]) -> list[tuple[str, Callable[[Snapshot], object]]]:
    def item(i: int):
        return lambda s: None if get(s) is None else get(s)[i]
    return [(f"{name}_{i}", item(i)) for i in range(n)]


COLUMN_GETTERS: list[tuple[str, Callable[[Snapshot], object]]] = [
    ("t_s", lambda s: s.t_s),
    ("compensation", lambda s: int(s.compensation)),
    ("armed", lambda s: int(s.armed)),
    ("mode", lambda s: s.mode),
    ("loop_hz", lambda s: s.loop_hz),
    *_vec("attitude_rad", 3, lambda s: s.attitude_rad),
    *_vec("attitude_ref_rad", 3, lambda s: s.attitude_ref_rad),
    *_vec("q_wxyz", 4, lambda s: s.q_wxyz),
    *_vec("position_ned_m", 3, lambda s: s.position_ned_m),
    *_vec("setpoint_ned_m", 3, lambda s: s.setpoint_ned_m),
    *_vec("true_position_ned_m", 3, lambda s: s.true_position_ned_m),
    *_vec("velocity_ned_m_s", 3, lambda s: s.velocity_ned_m_s),
    *_vec("disturbance_rad_s2", 3, lambda s: s.disturbance),
    *_vec("estimate_rad_s2", 3, lambda s: s.estimate),
    ("estimate_origin", lambda s: s.estimate_origin),
    *_vec("wind_true_ned_m_s", 3, lambda s: s.wind.true_ned_m_s),
    ("wind_model", lambda s: s.wind.model),
    ("wind_speed_m_s", lambda s: s.wind.speed_m_s),
    ("wind_gust_m_s", lambda s: s.wind.gust_m_s),
    ("wind_from_deg", lambda s: s.wind.from_deg),
    *_vec("motor_thrust_n", 4, lambda s: s.motor_thrust_n if len(s.motor_thrust_n) == 4 else None),
]


def _wind_estimate_columns(name: str, get: Callable[[Snapshot], object]) -> list[tuple[str, Callable[[Snapshot], object]]]:
    """A WindEstimateInfo as four cells (speed m/s, bearing FROM °, valid 0/1, origin); all empty when None."""
    def field(attr: str, conv=lambda v: v):
        return lambda s: None if get(s) is None else conv(getattr(get(s), attr))
    return [(f"{name}_speed_m_s", field("speed_m_s")), (f"{name}_from_deg", field("from_deg")),
            (f"{name}_valid", field("valid", int)), (f"{name}_origin", field("origin"))]


# after session_t_s (so a reader taking the first columns reads the file as before); absent in older
# sessions, whose replay has no wind estimate
WIND_ESTIMATE_COLUMN_GETTERS: list[tuple[str, Callable[[Snapshot], object]]] = [
    *_wind_estimate_columns("wind_estimate", lambda s: s.wind_estimate),
    *_wind_estimate_columns("vehicle_wind", lambda s: s.vehicle_wind),
]
# the live survey: appended after session_t_s; a recording without them replays with no mission
MISSION_GETTERS: list[tuple[str, Callable[[Snapshot], object]]] = [
    ("mission_state", lambda s: None if s.mission is None else s.mission.state),
    ("mission_line", lambda s: None if s.mission is None else s.mission.line),
    ("mission_lines", lambda s: None if s.mission is None else s.mission.lines),
    ("mission_photos_taken", lambda s: None if s.mission is None else s.mission.photos_taken),
    ("mission_photos_planned", lambda s: None if s.mission is None else s.mission.photos_planned),
    ("mission_eta_s", lambda s: None if s.mission is None else s.mission.eta_s),
    ("mission_progress", lambda s: None if s.mission is None else s.mission.progress),
    ("mission_distance_flown_m", lambda s: None if s.mission is None else s.mission.distance_flown_m),
    ("mission_end_action", lambda s: None if s.mission is None else s.mission.end_action),
]
COLUMNS = ([name for name, _ in COLUMN_GETTERS] + ["session_t_s"]  # format 3 appended session_t_s
           + [name for name, _ in WIND_ESTIMATE_COLUMN_GETTERS] + [name for name, _ in MISSION_GETTERS])


def _cell(v: object) -> object:
    return "" if v is None or (isinstance(v, float) and not math.isfinite(v)) else v


def snapshot_row(s: Snapshot, session_t_s: float | None = None) -> list[object]:
    """The CSV row of a snapshot (``COLUMNS``); ``session_t_s`` from the recorder's SessionClock."""
    return ([_cell(get(s)) for _, get in COLUMN_GETTERS] + [_cell(session_t_s)]
            + [_cell(get(s)) for _, get in WIND_ESTIMATE_COLUMN_GETTERS]
            + [_cell(get(s)) for _, get in MISSION_GETTERS])


def _num(text: str) -> float | None:
    return None if text == "" else float(text)


def snapshot_from(r: dict[str, str]) -> Snapshot:
    def vec(name: str, n: int, optional: bool = True):
        # an empty cell is a non-finite value (a NaN sensor reading, as live): NaN in its place;
        # an optional vector with every cell empty was not reported (None, as live)
        vals = [_num(r[f"{name}_{i}"]) for i in range(n)]
        if optional and all(v is None for v in vals):
            return None
        return tuple(math.nan if v is None else v for v in vals)
    return Snapshot(
        t_s=float(r["t_s"]), source="replay", loop_hz=_num(r["loop_hz"]) or 0.0, compensation=r["compensation"] == "1",
        armed=r["armed"] == "1", mode=r["mode"], attitude_rad=vec("attitude_rad", 3, False),
        attitude_ref_rad=vec("attitude_ref_rad", 3, False), q_wxyz=vec("q_wxyz", 4, False),
        position_ned_m=vec("position_ned_m", 3, False), setpoint_ned_m=vec("setpoint_ned_m", 3, False),
        true_position_ned_m=vec("true_position_ned_m", 3), velocity_ned_m_s=vec("velocity_ned_m_s", 3, False),
        disturbance=vec("disturbance_rad_s2", 3), estimate=vec("estimate_rad_s2", 3), estimate_origin=r["estimate_origin"],
        wind=WindInfo(model=r["wind_model"] or None, speed_m_s=_num(r["wind_speed_m_s"]), gust_m_s=_num(r["wind_gust_m_s"]),
                      from_deg=_num(r["wind_from_deg"]), true_ned_m_s=vec("wind_true_ned_m_s", 3)),
        motor_thrust_n=vec("motor_thrust_n", 4) or (),
        session_t_s=_num(r.get("session_t_s") or ""),  # None before format 3 (no such column)
        wind_estimate=_wind_estimate_from(r, "wind_estimate"),
        vehicle_wind=_wind_estimate_from(r, "vehicle_wind"),
        mission=_mission_from(r),
    )


def _wind_estimate_from(r: dict[str, str], name: str) -> WindEstimateInfo | None:
    """The WindEstimateInfo of a row's four cells; None when not recorded (empty, or an older session)."""
    speed, from_deg = r.get(f"{name}_speed_m_s") or "", r.get(f"{name}_from_deg") or ""
    if speed == "" or from_deg == "":
        return None
    return WindEstimateInfo(float(speed), float(from_deg), r.get(f"{name}_valid") == "1",
                            origin=r.get(f"{name}_origin") or "onboard")


def _mission_from(r: dict[str, str]) -> "MissionStatus | None":
    """The recorded mission status; None where there was none (or the recording predates it)."""
    state = r.get("mission_state") or ""
    if not state:
        return None
    try:
        return MissionStatus(state=state, line=int(float(r["mission_line"])), lines=int(float(r["mission_lines"])),
                             photos_taken=int(float(r["mission_photos_taken"])),
                             photos_planned=int(float(r["mission_photos_planned"])),
                             eta_s=_num(r["mission_eta_s"]), progress=_num(r["mission_progress"]) or 0.0,
                             distance_flown_m=_num(r["mission_distance_flown_m"]) or 0.0,
                             end_action=r["mission_end_action"] or "hold")
    except (KeyError, ValueError):
        return None
