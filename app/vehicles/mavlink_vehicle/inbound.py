"""Incoming messages, on the flight thread: each goes to its handler by message id (``HANDLERS``,
``handle_message``); the small services are answered right here: MAVFTP (none: a NAK), TIMESYNC and
PING. Commands are ``commands``' (by MAV_CMD), the mission protocol ``mission_protocol``'s.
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
from app.vehicles.mavlink_vehicle.mission_protocol import MESSAGE_IDS as MISSION_MESSAGE_IDS
from app.vehicles.mavlink_vehicle.offboard import SetpointRefused, attitude_setpoint, position_setpoint
from app.vehicles.mavlink_vehicle import flavour
from app.vehicles.mavlink_vehicle.params import handle_param_read, handle_param_set, param_id
from app.vehicles.mavlink_vehicle.statustext import SEV_WARNING

ANYONE, TO_SYSTEM, TO_COMPONENT = "anyone", "system", "component"  # whom a message must be addressed to
# MAVFTP (https://mavlink.io/en/services/ftp.html): opcodes, replies and error codes (no pymavlink names)
FTP_TERMINATE_SESSION, FTP_RESET_SESSIONS = 1, 2
FTP_LIST_DIRECTORY, FTP_OPEN_FILE_RO, FTP_CALC_FILE_CRC32 = 3, 4, 14
FTP_READ_FILE, FTP_WRITE_FILE, FTP_BURST_READ_FILE = 5, 7, 15
FTP_ACK, FTP_NAK = 128, 129
FTP_ERR_INVALID_SESSION, FTP_ERR_FILE_NOT_FOUND, FTP_ERR_UNKNOWN_COMMAND = 4, 10, 7


def _for_me(v: VehicleHost, target_system: int, target_component: Optional[int] = None) -> bool:
    if target_system not in (0, v.sysid):
        return False
    return target_component is None or target_component in (0, v.compid)


def handle_message(v: VehicleHost, msg) -> None:
    """One incoming message, on the flight thread: to its handler in ``HANDLERS`` (by message id) when it is
    addressed to this vehicle (or broadcast); everything else (REQUEST_DATA_STREAM, MANUAL_CONTROL,
    RADIO_STATUS, ...) is ignored, as PX4 does."""
    src_sys, src_comp = msg.get_srcSystem(), msg.get_srcComponent()
    if src_sys == v.sysid and src_comp == v.compid:
        return  # our own echo (broadcast links)
    entry = HANDLERS.get(msg.get_msgId())
    if entry is None:
        return
    handler, addressed = entry
    if addressed == TO_COMPONENT and not _for_me(v, msg.target_system, msg.target_component):
        return
    if addressed == TO_SYSTEM and not _for_me(v, msg.target_system):
        return
    handler(v, msg, src_sys, src_comp)


def _heartbeat(v: VehicleHost, msg, src_sys: int, src_comp: int) -> None:
    if msg.type == mavlink.MAV_TYPE_GCS:
        gcs_heartbeat(v, src_sys, src_comp)


def _command(v: VehicleHost, msg, src_sys: int, src_comp: int) -> None:
    handle_command(v, msg, src_sys, src_comp)


def _param_request_list(v: VehicleHost, msg, src_sys: int, src_comp: int) -> None:
    if not v.config.stock:  # a stock autopilot has none of our parameters (and says nothing about unknown ones)
        v.param_list.restart()


def _param_request_read(v: VehicleHost, msg, src_sys: int, src_comp: int) -> None:
    if _frame_param(v, msg):
        return  # a frame or camera parameter (FRAME_*, CA_ROTOR*, CAM1_TYPE, TRIG_*): the autopilot's own
    if not v.config.stock:
        handle_param_read(v, msg)


def _param_set(v: VehicleHost, msg, src_sys: int, src_comp: int) -> None:
    if not v.config.stock:
        handle_param_set(v, msg)


def _set_mode(v: VehicleHost, msg, src_sys: int, src_comp: int) -> None:
    result, reason = do_set_mode(v, float(msg.base_mode), msg.custom_mode)
    ack(v, mavlink.MAV_CMD_DO_SET_MODE, result, reason, src_sys, src_comp)


def _mission(v: VehicleHost, msg, src_sys: int, src_comp: int) -> None:
    v.mission.handle(v, msg, (src_sys, src_comp))


def _setup_signing(v: VehicleHost, msg, src_sys: int, src_comp: int) -> None:
    if flavour.is_ardupilot(v) and v.armed:  # as ArduPilot's GCS_MAVLINK::handle_setup_signing
        v.statustext("ERROR: Won't setup signing when armed", SEV_WARNING)
        return
    v.io.set_signing_key(bytes(msg.secret_key))  # from now on signed only (unsigned ones refused)
    v.log("signing key set by SETUP_SIGNING: unsigned messages are refused from now on")


def _timesync(v: VehicleHost, msg, src_sys: int, src_comp: int) -> None:
    if msg.tc1 == 0:
        v.queue_out([mavlink.MAVLink_timesync_message(time.monotonic_ns(), msg.ts1)])


def _ping(v: VehicleHost, msg, src_sys: int, src_comp: int) -> None:
    if msg.target_system == 0:
        v.queue_out([mavlink.MAVLink_ping_message(msg.time_usec, msg.seq, src_sys, src_comp)])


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


def _offboard_setpoint(v: VehicleHost, msg, src_sys: int, src_comp: int) -> None:
    try:
        if msg.get_msgId() == mavlink.MAVLINK_MSG_ID_SET_POSITION_TARGET_LOCAL_NED:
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
    if opcode in (FTP_TERMINATE_SESSION, FTP_RESET_SESSIONS):  # nothing open, fine
        out[3], out[4] = FTP_ACK, 0
    else:
        out[3], out[4] = FTP_NAK, 1  # one byte of error code
        if opcode in (FTP_LIST_DIRECTORY, FTP_OPEN_FILE_RO, FTP_CALC_FILE_CRC32):
            out[12] = FTP_ERR_FILE_NOT_FOUND
        elif opcode in (FTP_READ_FILE, FTP_WRITE_FILE, FTP_BURST_READ_FILE):
            out[12] = FTP_ERR_INVALID_SESSION
        else:
            out[12] = FTP_ERR_UNKNOWN_COMMAND
    v.queue_out([mavlink.MAVLink_file_transfer_protocol_message(0, src_sys, src_comp, out)])


_M = mavlink
# message id -> (handler, whom it must be addressed to): every message the vehicle answers, in one place
HANDLERS = {
    _M.MAVLINK_MSG_ID_HEARTBEAT: (_heartbeat, ANYONE),
    _M.MAVLINK_MSG_ID_COMMAND_LONG: (_command, TO_COMPONENT),
    _M.MAVLINK_MSG_ID_COMMAND_INT: (_command, TO_COMPONENT),
    _M.MAVLINK_MSG_ID_PARAM_REQUEST_LIST: (_param_request_list, TO_COMPONENT),
    _M.MAVLINK_MSG_ID_PARAM_REQUEST_READ: (_param_request_read, TO_COMPONENT),
    _M.MAVLINK_MSG_ID_PARAM_SET: (_param_set, TO_COMPONENT),
    _M.MAVLINK_MSG_ID_SET_POSITION_TARGET_LOCAL_NED: (_offboard_setpoint, TO_COMPONENT),
    _M.MAVLINK_MSG_ID_SET_ATTITUDE_TARGET: (_offboard_setpoint, TO_COMPONENT),
    _M.MAVLINK_MSG_ID_SET_MODE: (_set_mode, TO_SYSTEM),
    _M.MAVLINK_MSG_ID_FILE_TRANSFER_PROTOCOL: (_ftp_nak, TO_COMPONENT),
    _M.MAVLINK_MSG_ID_SETUP_SIGNING: (_setup_signing, TO_COMPONENT),
    _M.MAVLINK_MSG_ID_TIMESYNC: (_timesync, ANYONE),
    _M.MAVLINK_MSG_ID_PING: (_ping, ANYONE),
    **{msg_id: (_mission, TO_COMPONENT) for msg_id in MISSION_MESSAGE_IDS},
}
