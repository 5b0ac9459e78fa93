"""Incoming messages, on the flight thread: which handler each goes to (``handle_message``),
and the small services answered right here: MAVFTP (none: a NAK), TIMESYNC and PING. The mission
protocol is ``mission``'s.
"""
from __future__ import annotations

import time
from typing import Optional

from app.vehicles import px4_modes as px4
from app.vehicles.mavlink_common import mavlink
from app.vehicles.mavlink_vehicle.camera import camera_param_message
from app.vehicles.mavlink_vehicle.commands import ack, do_set_mode, handle_command
from app.vehicles.mavlink_vehicle.failsafe import gcs_heartbeat
from app.vehicles.mavlink_vehicle.host import VehicleHost
from app.vehicles.mavlink_vehicle.offboard import SetpointRefused, attitude_setpoint, position_setpoint
from app.vehicles.mavlink_vehicle import flavour
from app.vehicles.mavlink_vehicle.params import handle_param_read, handle_param_set, param_id
from app.vehicles.mavlink_vehicle.statustext import SEV_WARNING

MISSION_MESSAGES = ("MISSION_REQUEST_LIST", "MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_COUNT",
                    "MISSION_ITEM_INT", "MISSION_ITEM", "MISSION_CLEAR_ALL", "MISSION_SET_CURRENT", "MISSION_ACK")


def _for_me(v: VehicleHost, target_system: int, target_component: Optional[int] = None) -> bool:
    if target_system not in (0, v.sysid):
        return False
    return target_component is None or target_component in (0, v.compid)


def handle_message(v: VehicleHost, msg) -> None:
    """One incoming message, on the flight thread."""
    t = msg.get_type()
    src_sys, src_comp = msg.get_srcSystem(), msg.get_srcComponent()
    if src_sys == v.sysid and src_comp == v.compid:
        return  # our own echo (broadcast links)
    if t == "HEARTBEAT":
        if msg.type == mavlink.MAV_TYPE_GCS:
            gcs_heartbeat(v, src_sys, src_comp)
    elif t in ("COMMAND_LONG", "COMMAND_INT"):
        if _for_me(v, msg.target_system, msg.target_component):
            handle_command(v, msg, src_sys, src_comp)
    elif t == "PARAM_REQUEST_READ" and _frame_param(v, msg):
        return  # a frame or camera parameter (FRAME_*, CA_ROTOR*, CAM1_TYPE, TRIG_*): the autopilot's own
    elif t in ("PARAM_REQUEST_LIST", "PARAM_REQUEST_READ", "PARAM_SET") and v.config.stock:
        return  # a stock autopilot has none of our parameters (and says nothing about unknown ones)
    elif t == "PARAM_REQUEST_LIST":
        if _for_me(v, msg.target_system, msg.target_component):
            v.param_list.restart()
    elif t == "PARAM_REQUEST_READ":
        if _for_me(v, msg.target_system, msg.target_component):
            handle_param_read(v, msg)
    elif t == "PARAM_SET":
        if _for_me(v, msg.target_system, msg.target_component):
            handle_param_set(v, msg)
    elif t in ("SET_POSITION_TARGET_LOCAL_NED", "SET_ATTITUDE_TARGET"):
        if _for_me(v, msg.target_system, msg.target_component):
            _offboard_setpoint(v, msg)
    elif t == "SET_MODE":
        if _for_me(v, msg.target_system):
            result, reason = do_set_mode(v, float(msg.base_mode), msg.custom_mode)
            ack(v, mavlink.MAV_CMD_DO_SET_MODE, result, reason, src_sys, src_comp)
    elif t == "FILE_TRANSFER_PROTOCOL":
        if _for_me(v, msg.target_system, msg.target_component):
            _ftp_nak(v, msg, src_sys, src_comp)
    elif t in MISSION_MESSAGES:
        if _for_me(v, msg.target_system, msg.target_component):
            v.mission.handle(v, msg, (src_sys, src_comp))
    elif t == "SETUP_SIGNING":
        if _for_me(v, msg.target_system, msg.target_component):
            v.io.set_signing_key(bytes(msg.secret_key))  # from now on signed only (unsigned ones refused)
            v.log("signing key set by SETUP_SIGNING: unsigned messages are refused from now on")
    elif t == "TIMESYNC":
        if msg.tc1 == 0:
            v.queue_out([mavlink.MAVLink_timesync_message(time.monotonic_ns(), msg.ts1)])
    elif t == "PING":
        if msg.target_system == 0:
            v.queue_out([mavlink.MAVLink_ping_message(msg.time_usec, msg.seq, src_sys, src_comp)])
    # everything else (REQUEST_DATA_STREAM, MANUAL_CONTROL, RADIO_STATUS, ...) is ignored, as PX4 does


def _frame_param(v: VehicleHost, msg) -> bool:
    """Answer PARAM_REQUEST_READ of a frame or camera parameter (by name); False if it is not one."""
    if not _for_me(v, msg.target_system, msg.target_component) or msg.param_index >= 0:
        return False
    pid = param_id(msg.param_id)
    reply = v.mixer.param_value_message(v.config.autopilot, pid)
    if reply is None:
        reply = camera_param_message(v.config.autopilot, v.config.camera, pid)
    if reply is None:
        return False
    v.queue_out([reply])
    return True


def _offboard_setpoint(v: VehicleHost, msg) -> None:
    try:
        if msg.get_type() == "SET_POSITION_TARGET_LOCAL_NED":
            setpoint = position_setpoint(msg, v.measurement, v.hold[1])
        else:
            setpoint = attitude_setpoint(msg)
    except SetpointRefused as exc:
        v.statustext(str(exc), SEV_WARNING, key=exc.key)
        return
    v.offboard_sp = setpoint
    v.offboard_last_s = time.monotonic()
    if flavour.is_ardupilot(v) and v.ap_mode == flavour.AP["GUIDED"] and v.flying and v.mode == px4.MODE_LOITER:
        v.set_mode(px4.MODE_OFFBOARD, announce=False, ap_mode=flavour.AP["GUIDED"])  # GUIDED flies setpoints


def _ftp_nak(v: VehicleHost, msg, src_sys: int, src_comp: int) -> None:
    """MAVFTP: none here; an immediate NAK makes ground stations fall back to PARAM_REQUEST_LIST."""
    payload = list(msg.payload)
    if len(payload) < 12:
        return
    seq = payload[0] | (payload[1] << 8)
    session, opcode = payload[2], payload[3]
    out = [0] * 251
    out[0], out[1] = (seq + 1) & 0xFF, ((seq + 1) >> 8) & 0xFF
    out[2] = session
    out[5] = opcode  # req_opcode
    if opcode in (1, 2):  # TerminateSession, ResetSessions: nothing open, fine
        out[3], out[4] = 128, 0  # ACK
    else:
        out[3], out[4] = 129, 1  # NAK, one byte of error code
        out[12] = 10 if opcode in (3, 4, 14) else (4 if opcode in (5, 7, 15) else 7)
    v.queue_out([mavlink.MAVLink_file_transfer_protocol_message(0, src_sys, src_comp, out)])
