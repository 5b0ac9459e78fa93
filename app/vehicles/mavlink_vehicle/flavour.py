"""The autopilot the simulated vehicle speaks as: ``px4`` (default) or ``ardupilot`` (an ArduCopter).

Inside, the vehicle always flies one of its behaviours (the ``px4_modes`` constants: hold,
offboard, takeoff, loiter, RTL, land; ``guidance``). This module is what an ArduCopter shows
and accepts on top of them (as seen on ArduCopter 4.7-dev SITL, /work/shared/notes/mavlink.md):

- HEARTBEAT autopilot ARDUPILOTMEGA (3), custom_mode = the ArduCopter mode number (``v.ap_mode``),
  base_mode 81 / 89 (GUIDED-like) disarmed, +128 armed;
- the modes it flies and the behaviour behind each (``AP_BEHAVIOUR``); STABILIZE (its boot mode)
  only on the ground (no RC here); AUTO flies the uploaded mission (refused without one; arming in
  AUTO allowed and the mission starts at once, as with AUTO_OPTIONS bits 0 and 1 set: no RC to raise
  the throttle); others refused with the reason;
- GUIDED holds position until position/attitude setpoints arrive, then flies them (OFFBOARD behaviour);
- MAV_CMD_NAV_TAKEOFF only in GUIDED, armed, on the ground, with param7 = a finite altitude above
  home (NaN / 0 / out of range is refused, never obeyed);
- arming refused ("PreArm: Need Position Estimate") and no LOCAL_POSITION_NED / HOME_POSITION until
  the pre-arm delay (``VehicleConfig.prearm_delay_s``, its EKF settling) has passed;
- no telemetry streams until asked (SET_MESSAGE_INTERVAL); the ground auto-disarm is the vehicle's own;
- as a real ArduCopter 4.7 (stock parameters) did: no WIND_COV (asked for it: DENIED and the STATUSTEXT "No
  ap_message for mavlink id (231)"), its own WIND instead (all zero: it does not estimate the wind without
  an airspeed sensor or drag fusion); SETUP_SIGNING refused while armed (``inbound``).
"""
from __future__ import annotations

from typing import Optional

from app.vehicles import modes
from app.vehicles import px4_modes as px4
from app.vehicles.mavlink_vehicle.config import ALTITUDE_LIMIT_M, finite
from app.vehicles.mavlink_vehicle.host import VehicleHost
from app.vehicles.mavlink_vehicle.results import RESULT_ACCEPTED, RESULT_DENIED, RESULT_UNSUPPORTED
from app.vehicles.mavlink_vehicle.streams import WIND, WIND_COV

AP = modes.ARDUCOPTER_MODES
# ArduCopter mode number -> the behaviour the simulated vehicle flies in it
AP_BEHAVIOUR: dict[int, px4.Px4Mode] = {
    AP["STABILIZE"]: px4.MODE_POSCTL, AP["ALT_HOLD"]: px4.MODE_LOITER, AP["LOITER"]: px4.MODE_LOITER,
    AP["POSHOLD"]: px4.MODE_LOITER, AP["BRAKE"]: px4.MODE_LOITER, AP["GUIDED"]: px4.MODE_LOITER,
    AP["RTL"]: px4.MODE_RTL, AP["SMART_RTL"]: px4.MODE_RTL, AP["LAND"]: px4.MODE_LAND,
    AP["AUTO"]: px4.MODE_MISSION,  # with a mission loaded (mavlink_vehicle/mission.py)
}
GROUND_ONLY = (AP["STABILIZE"],)  # needs RC sticks in the air; this vehicle has none
HOLD_LIKE = (AP["STABILIZE"], AP["ALT_HOLD"], AP["LOITER"], AP["POSHOLD"], AP["BRAKE"], AP["GUIDED"])
GUIDED_FLAG_MODES = (AP["GUIDED"], AP["AUTO"], AP["RTL"], AP["SMART_RTL"], AP["LAND"])
ARMING_REFUSED = (AP["LAND"], AP["RTL"], AP["SMART_RTL"])
BASE_DISARMED = px4.FLAG_CUSTOM_MODE_ENABLED | px4.FLAG_STABILIZE_ENABLED | px4.FLAG_MANUAL_INPUT_ENABLED  # 81


def is_ardupilot(v: VehicleHost) -> bool:
    return v.config.autopilot == modes.ARDUPILOT


def boot_mode(hover: bool) -> int:
    return AP["LOITER"] if hover else AP["STABILIZE"]


def heartbeat_mode(v: VehicleHost) -> tuple[int, int, int]:
    """(autopilot, base_mode, custom_mode) for the HEARTBEAT."""
    if not is_ardupilot(v):
        return modes.MAV_AUTOPILOT_PX4, px4.base_mode_flags(v.mode, v.armed), v.mode.custom_mode
    base = BASE_DISARMED | (px4.FLAG_GUIDED_ENABLED if v.ap_mode in GUIDED_FLAG_MODES else 0)
    if v.armed:
        base |= px4.FLAG_SAFETY_ARMED
    return modes.MAV_AUTOPILOT_ARDUPILOTMEGA, base, v.ap_mode


def mode_label(v: VehicleHost) -> str:
    """The mode name the vehicle reports (its STATUSTEXTs use it)."""
    return modes.ARDUCOPTER_NAMES.get(v.ap_mode, str(v.ap_mode)) if is_ardupilot(v) else v.mode.name


def reported_mode_after(v: VehicleHost, behaviour: px4.Px4Mode) -> int:
    """The ArduCopter mode shown when the vehicle itself changes behaviour (takeoff done, failsafe,
    landing): a hold keeps a hold-like mode (GUIDED stays GUIDED), land / return show LAND / RTL."""
    if behaviour == px4.MODE_LAND:
        return AP["LAND"]
    if behaviour == px4.MODE_RTL:
        return v.ap_mode if v.ap_mode in (AP["RTL"], AP["SMART_RTL"]) else AP["RTL"]
    if behaviour in (px4.MODE_TAKEOFF, px4.MODE_OFFBOARD):
        return AP["GUIDED"]
    if behaviour == px4.MODE_MISSION:
        return AP["AUTO"]
    return v.ap_mode if v.ap_mode in HOLD_LIKE else AP["LOITER"]


def set_mode(v: VehicleHost, number: int) -> tuple[int, Optional[str]]:
    """DO_SET_MODE / SET_MODE with an ArduCopter mode number: (MAV_RESULT, reason)."""
    name = modes.ARDUCOPTER_NAMES.get(number)
    if name is None:
        return RESULT_DENIED, f"set mode denied: {number} is no ArduCopter mode"
    if number == AP["AUTO"] and not v.mission.has_mission(v):
        return RESULT_DENIED, "mode AUTO denied: no mission loaded"
    behaviour = AP_BEHAVIOUR.get(number)
    if behaviour is None:
        flyable = ", ".join(modes.ARDUCOPTER_NAMES[n] for n in AP_BEHAVIOUR)
        return RESULT_UNSUPPORTED, f"mode {name} not available on this vehicle; use {flyable}"
    if number in GROUND_ONLY and v.flying:
        return RESULT_DENIED, f"mode {name} denied in the air: it needs RC sticks and this vehicle has no RC"
    v.set_mode(behaviour, ap_mode=number)
    return RESULT_ACCEPTED, None


def takeoff_refusal(v: VehicleHost, altitude_param: float) -> tuple[Optional[str], float]:
    """(reason to refuse, altitude above home) for MAV_CMD_NAV_TAKEOFF as ArduCopter reads it."""
    if v.ap_mode != AP["GUIDED"]:
        return f"takeoff denied in {mode_label(v)}: ArduCopter takes off only in GUIDED", 0.0
    if not v.armed:
        return "takeoff denied: disarmed (arm first)", 0.0
    if v.flying:
        return "takeoff denied: already flying", 0.0
    if not finite(altitude_param):
        return "takeoff denied: altitude (param7) is NaN; give metres above home", 0.0
    if not 1.0 <= altitude_param <= ALTITUDE_LIMIT_M:
        return f"takeoff denied: altitude {altitude_param:g} m; need 1..{ALTITUDE_LIMIT_M:g} m above home", 0.0
    return None, float(altitude_param)


def prearm_refusal(v: VehicleHost) -> Optional[str]:
    """Why arming is refused now (ArduCopter's pre-arm checks as the simulated vehicle has them)."""
    if not v.ekf_ready:
        return "PreArm: Need Position Estimate"
    if is_ardupilot(v) and v.ap_mode in ARMING_REFUSED:
        return f"Arm: mode {mode_label(v)} not armable"
    return None


def stream_unavailable(v: VehicleHost, msg_id: int) -> bool:
    """Streams this autopilot does not have: ArduPilot's WIND on PX4, WIND_COV on a stock ArduPilot."""
    if is_ardupilot(v):
        return msg_id == WIND_COV and v.config.stock
    return msg_id == WIND
