"""Commands: COMMAND_LONG and COMMAND_INT (and the SET_MODE message), each answered with a
COMMAND_ACK; a refusal also says why in a STATUSTEXT. What a command sends (MESSAGE_INTERVAL,
a requested message, STATUSTEXTs of the mode change) goes out after its COMMAND_ACK.

``HANDLERS`` lists the supported commands: arm/disarm, takeoff, land, RTL, loiter, set mode,
reposition, set/get message interval, request message, autopilot capabilities, mission start and
set-current (``mission``). Each handler
returns (MAV_RESULT, reason or None).
"""
from __future__ import annotations

import time
from typing import Optional

from app.control.params import PARAM_SPECS
from app.vehicles import px4_modes as px4
from app.vehicles.coordinates import ne_from_latlon
from app.vehicles.mavlink_common import mavlink
from app.vehicles.mavlink_vehicle import flavour
from app.vehicles.mavlink_vehicle.config import ALTITUDE_LIMIT_M, POSITION_SETPOINT_LIMIT_M, finite
from app.vehicles.mavlink_vehicle.failsafe import OFFBOARD_LOSS_S
from app.vehicles.mavlink_vehicle.host import VehicleHost
from app.vehicles.mavlink_vehicle.params import param_value_message
from app.vehicles.mavlink_vehicle.results import RESULT_ACCEPTED, RESULT_DENIED, RESULT_TEMP_REJECTED, RESULT_UNSUPPORTED
from app.vehicles.mavlink_vehicle.statustext import SEV_INFO, SEV_WARNING
from app.vehicles.mavlink_vehicle.streams import (AUTOPILOT_VERSION, HEARTBEAT, HOME_POSITION, MESSAGE_INTERVAL, PARAM_VALUE,
                                                  STREAMS)
from app.vehicles.mavlink_vehicle.telemetry import autopilot_version, heartbeat, stream_messages

FORCE_MAGIC = 21196.0  # MAV_CMD_COMPONENT_ARM_DISARM param2: force (PX4/ArduPilot convention)


def ack(v: VehicleHost, command: int, result: int, reason: Optional[str], src_sys: int, src_comp: int,
         severity: int = SEV_WARNING) -> None:
    msg = mavlink.MAVLink_command_ack_message(command, result, 0, 0, src_sys, src_comp)
    if v.config.ack_delay_s > 0:
        v.queue_late([msg], v.config.ack_delay_s)  # a loaded machine / link: the ACK comes late
    else:
        v.queue_out([msg])
    if reason:
        v.statustext(reason, severity if result != RESULT_ACCEPTED else SEV_INFO, key=f"ack:{command}:{reason[:30]}")


def handle_command(v: VehicleHost, msg, src_sys: int, src_comp: int) -> None:
    cmd = msg.command
    if msg.get_type() == "COMMAND_INT":
        p = (msg.param1, msg.param2, msg.param3, msg.param4, msg.x, msg.y, msg.z)
        frame = msg.frame
    else:
        p = (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7)
        frame = None
    handler = HANDLERS.get(cmd)
    if handler is None:
        entry = mavlink.enums["MAV_CMD"].get(cmd)
        name = entry.name if entry is not None else "unknown"
        ack(v, cmd, RESULT_UNSUPPORTED, f"command {name} ({cmd}) not supported", src_sys, src_comp)
        return
    v.hold_output()  # what the handler sends goes out after the COMMAND_ACK
    try:
        result, reason = handler(v, p, frame)
    finally:
        held = v.release_output()
    ack(v, cmd, result, reason, src_sys, src_comp)
    v.queue_out(held)


def _cmd_arm(v: VehicleHost, p, frame):
    if p[0] == 1.0:
        return v.arm()
    if p[0] == 0.0:
        return v.disarm("disarmed by command" if not v.flying else "forced disarm in flight",
                        force=p[1] == FORCE_MAGIC)
    return RESULT_DENIED, f"arm/disarm: param1 must be 1 or 0, got {p[0]!r}"


def _cmd_takeoff(v: VehicleHost, p, frame):
    if flavour.is_ardupilot(v):
        reason, rel = flavour.takeoff_refusal(v, p[6])
        if reason is not None:
            return RESULT_DENIED, reason
        v.target_alt_m = rel
        v.set_mode(px4.MODE_TAKEOFF, announce=False)
        v.statustext(f"Takeoff to {rel:g} m", SEV_INFO)
        return RESULT_ACCEPTED, None
    if not v.armed:
        return RESULT_DENIED, "takeoff denied: disarmed (arm first)"
    alt = p[6]
    home = v.config.home_alt_amsl_m
    if not finite(alt):
        rel = v.config.takeoff_altitude_m
    elif frame in (mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT):
        rel = alt
    else:  # COMMAND_LONG / MAV_FRAME_GLOBAL: altitude AMSL, as PX4 reads param7
        rel = alt - home
    if not 1.0 <= rel <= ALTITUDE_LIMIT_M:
        return RESULT_DENIED, (f"takeoff denied: {alt:g} m AMSL is {rel:.1f} m above home ({home:g} m AMSL); "
                               f"need 1..{ALTITUDE_LIMIT_M:g} m (NaN = default {v.config.takeoff_altitude_m:g} m)")
    v.target_alt_m = rel
    v.set_mode(px4.MODE_TAKEOFF, announce=False)
    v.statustext(f"takeoff to {rel:g} m", SEV_INFO)
    return RESULT_ACCEPTED, None


def _cmd_land(v: VehicleHost, p, frame):
    v.set_mode(px4.MODE_LAND)
    return RESULT_ACCEPTED, None


def _cmd_rtl(v: VehicleHost, p, frame):
    v.set_mode(px4.MODE_RTL)
    return RESULT_ACCEPTED, None


def _cmd_loiter(v: VehicleHost, p, frame):
    v.set_mode(px4.MODE_LOITER, ap_mode=flavour.AP["LOITER"])
    return RESULT_ACCEPTED, None


def _cmd_set_mode(v: VehicleHost, p, frame):
    if not finite(p[0], p[1], p[2] if finite(p[2]) else 0.0):
        return RESULT_DENIED, "set mode: non-finite mode numbers"
    if flavour.is_ardupilot(v):  # param2 = the ArduCopter mode number
        return do_set_mode(v, p[0], int(p[1]))
    sub = p[2] if finite(p[2]) else 0.0
    custom = (int(p[1]) << 16) | (int(sub) << 24)
    return do_set_mode(v, p[0], custom)


def do_set_mode(v: VehicleHost, base_mode: float, custom_mode: int):
    if not int(base_mode) & px4.FLAG_CUSTOM_MODE_ENABLED:
        return RESULT_DENIED, "set mode denied: only custom modes (base_mode bit 1) are supported"
    if flavour.is_ardupilot(v):
        return flavour.set_mode(v, int(custom_mode))
    mode = px4.decode_custom_mode(int(custom_mode))
    if mode.main == px4.AUTO and mode.sub == 0:
        mode = px4.MODE_LOITER
    if mode not in px4.SUPPORTED:
        names = ", ".join(m.name for m in px4.SUPPORTED)
        return RESULT_DENIED, f"mode {mode.name} not available (no RC); use {names}"
    if mode == px4.MODE_MISSION and not v.mission.has_mission(v):
        return RESULT_DENIED, "AUTO.MISSION denied: no mission loaded"
    if mode == px4.MODE_MISSION and v.mode != px4.MODE_MISSION:
        refusal = v.mission.switch_refusal(v)
        if refusal is not None:
            return refusal  # (ACCEPTED the first time, yet not switched: what a real PX4 does)
    if mode == px4.MODE_OFFBOARD and time.monotonic() - v.offboard_last_s > OFFBOARD_LOSS_S:
        return RESULT_DENIED, "OFFBOARD denied: stream SET_POSITION_TARGET_LOCAL_NED or SET_ATTITUDE_TARGET first"
    if mode == px4.MODE_TAKEOFF:
        v.target_alt_m = v.config.takeoff_altitude_m
    v.set_mode(mode)
    return RESULT_ACCEPTED, None


def _cmd_reposition(v: VehicleHost, p, frame):
    if not v.flying:
        return RESULT_DENIED, "reposition denied: not flying"
    lat, lon, alt = p[4], p[5], p[6]
    if frame is not None:  # COMMAND_INT: degE7
        lat, lon = lat / 1e7, lon / 1e7
    m = v.measurement
    n, e, d = m.pos_n_m, m.pos_e_m, v.hold[0][2]
    if finite(lat, lon) and (lat != 0.0 or lon != 0.0):
        n, e = ne_from_latlon(lat, lon, v.config.home_lat_deg, v.config.home_lon_deg)
    if finite(alt):
        d = -(alt - v.config.home_alt_amsl_m) if frame not in (
            mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT) else -alt
    if not (abs(n) <= POSITION_SETPOINT_LIMIT_M and abs(e) <= POSITION_SETPOINT_LIMIT_M
            and -ALTITUDE_LIMIT_M <= d <= -1.0):
        return RESULT_DENIED, "reposition denied: target out of range (5 km radius, 1..500 m above home)"
    v.set_mode(px4.MODE_LOITER, announce=False)
    v.hold = ((n, e, d), v.hold[1])
    return RESULT_ACCEPTED, None


def _cmd_set_interval(v: VehicleHost, p, frame):
    msg_id, interval = p[0], p[1]
    if not finite(msg_id, interval):
        return RESULT_DENIED, "set message interval: non-finite parameters"
    msg_id = int(msg_id)
    if msg_id not in STREAMS or flavour.stream_unavailable(v, msg_id):
        if flavour.is_ardupilot(v):  # what a real ArduCopter answers (DENIED) and says, at INFO
            v.statustext(f"No ap_message for mavlink id ({msg_id})", SEV_INFO)
            return RESULT_DENIED, None
        return RESULT_DENIED, f"set message interval: message {msg_id} is not streamed by this vehicle"
    if not (interval == -1 or interval >= 0):
        return RESULT_DENIED, f"set message interval: bad interval {interval:g} us (-1 off, 0 default, >0 us)"
    v.streams.set_interval_us(msg_id, interval)
    return RESULT_ACCEPTED, None


def _cmd_get_interval(v: VehicleHost, p, frame):
    if not finite(p[0]) or int(p[0]) not in STREAMS and int(p[0]) != HEARTBEAT:
        return RESULT_DENIED, f"get message interval: message {p[0]!r} is not streamed"
    msg_id = int(p[0])
    interval = 1_000_000 if msg_id == HEARTBEAT else v.streams.interval_us(msg_id)
    v.queue_out([mavlink.MAVLink_message_interval_message(msg_id, interval)])
    return RESULT_ACCEPTED, None


def _cmd_request_message(v: VehicleHost, p, frame):
    if not finite(p[0]):
        return RESULT_DENIED, "request message: non-finite message id"
    msg_id = int(p[0])
    if msg_id == AUTOPILOT_VERSION:
        v.queue_out([autopilot_version(v)])
    elif msg_id == HEARTBEAT:
        v.queue_out([heartbeat(v)])
    elif msg_id == MESSAGE_INTERVAL:
        return _cmd_get_interval(v, (p[1],) + tuple(p[1:]), frame)
    elif msg_id == PARAM_VALUE:  # param2 = index
        idx = int(p[1]) if finite(p[1]) else -1
        if not 0 <= idx < len(PARAM_SPECS):
            return RESULT_DENIED, f"request PARAM_VALUE: no parameter index {p[1]!r}"
        v.queue_out([param_value_message(PARAM_SPECS[idx], v.gains)])
    elif msg_id in STREAMS:
        v.queue_out(stream_messages(v, msg_id))
    else:
        entry = mavlink.mavlink_map.get(msg_id)
        name = entry.msgname if entry is not None else str(msg_id)
        return RESULT_UNSUPPORTED, f"request message: {name} not available"
    return RESULT_ACCEPTED, None


def _cmd_mission_start(v: VehicleHost, p, frame):
    """MAV_CMD_MISSION_START: the mission mode, from item param1 (0 or out of range: where it is)."""
    mission = v.mission
    if not mission.has_mission(v):
        return RESULT_DENIED, "mission start denied: no mission loaded"
    if v.mode != px4.MODE_MISSION:
        result, reason = flavour.set_mode(v, flavour.AP["AUTO"]) if flavour.is_ardupilot(v) else \
            do_set_mode(v, float(px4.FLAG_CUSTOM_MODE_ENABLED), px4.MODE_MISSION.custom_mode)
        if result != RESULT_ACCEPTED:
            return result, reason
    if finite(p[0]) and mission.first(v) < int(p[0]) < len(mission.items):
        mission.set_current(v, int(p[0]))
    if v.armed and not v.flying:
        v.start_mission_flight()
    return RESULT_ACCEPTED, None


def _cmd_get_home(v: VehicleHost, p, frame):
    """MAV_CMD_GET_HOME_POSITION (deprecated for REQUEST_MESSAGE HOME_POSITION, still sent by MAVProxy)."""
    msgs = stream_messages(v, HOME_POSITION)
    if not msgs:
        return RESULT_TEMP_REJECTED, "home position not set yet"
    v.queue_out(msgs)
    return RESULT_ACCEPTED, None


def _cmd_set_mission_current(v: VehicleHost, p, frame):
    ok, reason = v.mission.set_current(v, p[0])
    if ok and flavour.is_ardupilot(v):  # ArduPilot volunteers the new current item (GCS_Common.cpp)
        v.queue_out([v.mission.current_message(v)])
    return (RESULT_ACCEPTED, None) if ok else (RESULT_DENIED, reason)


def _cmd_capabilities(v: VehicleHost, p, frame):
    v.queue_out([autopilot_version(v)])
    return RESULT_ACCEPTED, None


HANDLERS = {
    mavlink.MAV_CMD_COMPONENT_ARM_DISARM: _cmd_arm,
    mavlink.MAV_CMD_NAV_TAKEOFF: _cmd_takeoff,
    mavlink.MAV_CMD_NAV_LAND: _cmd_land,
    mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH: _cmd_rtl,
    mavlink.MAV_CMD_NAV_LOITER_UNLIM: _cmd_loiter,
    mavlink.MAV_CMD_DO_SET_MODE: _cmd_set_mode,
    mavlink.MAV_CMD_DO_REPOSITION: _cmd_reposition,
    mavlink.MAV_CMD_SET_MESSAGE_INTERVAL: _cmd_set_interval,
    mavlink.MAV_CMD_GET_MESSAGE_INTERVAL: _cmd_get_interval,
    mavlink.MAV_CMD_REQUEST_MESSAGE: _cmd_request_message,
    mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: _cmd_capabilities,
    mavlink.MAV_CMD_MISSION_START: _cmd_mission_start,
    mavlink.MAV_CMD_DO_SET_MISSION_CURRENT: _cmd_set_mission_current,
    mavlink.MAV_CMD_GET_HOME_POSITION: _cmd_get_home,
}
