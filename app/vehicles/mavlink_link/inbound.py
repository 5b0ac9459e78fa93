"""The source's handling of incoming messages on its I/O thread (``SourceInbound``, a part of
``source.MavlinkSource``): every message of the followed vehicle is kept as the latest of its type
(``msg`` / ``msg_time``) and goes to its handler by message id (``HANDLERS``, in one place): the
vehicle's heartbeat (a new vehicle or a reboot resets what was known of the last one), ATTITUDE and
the position messages into the ground-side estimates, the GG_ DEBUG_VECTs, PARAM_VALUE, COMMAND_ACK,
STATUSTEXT, SYSTEM_TIME, HOME_POSITION and the live mission's messages (``mission``).

A RADIO_STATUS (the link's radio's own, whichever system it carries) and the heartbeats of every
system are looked at before the filter that keeps the followed vehicle's messages only.

The state it reads and writes is the source's (``source.MavlinkSource._init_state``): this class only
groups that job's methods, and has no state of its own.
"""
from __future__ import annotations

import math
import struct

from app.vehicles import frames, modes
from app.vehicles.mavlink_common import mavlink
from app.vehicles.mavlink_link.camera import camera_params
from app.vehicles.mavlink_link.ground_estimator import GROUND_OBSERVER_GAINS
from app.vehicles.mavlink_link.mission import FOLLOWED_MESSAGE_IDS
from app.vehicles.mavlink_link.params import decode_param_value
from app.vehicles.mavlink_link.telemetry import (SEVERITY_NAMES, attitude_ref_rad, mavlink_text, motor_thrust_n)
from app.vehicles.mavlink_signing import setup_signing_message

REBOOT_CLOCK_JUMP_MS = 5000  # the vehicle's boot time went back by more than this: it rebooted


class SourceInbound:
    """The message handling of the source's I/O thread (see the module doc)."""

    def _on_messages(self, batch: list, now: float) -> None:
        received = lost = att = 0
        for msg in batch:
            try:
                r, l_, a = self._handle(msg, now)
            except Exception as exc:  # a malformed message must never take the link down
                self._alert(f"ignored malformed {msg.get_type()}: {exc!r}")
                continue
            received += r
            lost += l_
            att += a
        if received:
            self.packets.add_batch(now, received, lost, att)
        self._publish(now)

    def _vehicle_heartbeat(self, msg, now: float) -> None:
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        link = self.link
        if link.state == "lost" or link.target is None:
            if link.target != src and link.target is not None:
                self._alert(f"a different vehicle {src[0]}:{src[1]} replaces {link.target[0]}:{link.target[1]}")
            link.begin(src, now)
            link.heard(msg, now)  # (its autopilot known before the telemetry is asked for)
            self._param_reads_sent = 0.0
            self.params.clear()
            self.gustguard_onboard = None
            self.packets.restart_sequences()
            self.ground_estimator.reset()
            self.ground_wind.forget_airframe()  # another vehicle (or a reboot): its drag is identified anew
            self.last_boot_ms = None
            self.frame_values = {}
            self.camera_values = {}
            self.frame = None
            self.ground_estimator.set_frame(None)
            self._frame_reads_sent = 0.0
            self._home_requested = now
            self.home_from_vehicle = False
            if self.signing_setup:  # in the clear: only over a trusted link (serve --mavlink-signing-setup)
                self.io.send(setup_signing_message(src, self.signing_key))
                self._alert(f"gave vehicle {src[0]}:{src[1]} the signing key (SETUP_SIGNING)")
            if self.request_rates:
                self._requested_for = None
                self._request_rates(src)
                self.io.send(mavlink.MAVLink_command_long_message(src[0], src[1], mavlink.MAV_CMD_REQUEST_MESSAGE, 0,
                                                                  mavlink.MAVLINK_MSG_ID_HOME_POSITION,
                                                                  0, 0, 0, 0, 0, 0))
            self._sync(now)
        link.heard(msg, now)

    def _handle(self, msg, now: float) -> tuple[int, int, int]:
        """One message: (1 if it is the followed vehicle's system's, packets lost before it, 1 if ATTITUDE)."""
        msg_id = msg.get_msgId()
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        if msg_id == mavlink.MAVLINK_MSG_ID_RADIO_STATUS:  # the radio's own (SiK: system 51), whichever system it carries
            self.radio_status, self.radio_status_time = msg, now
            return 0, 0, 0
        if msg_id == mavlink.MAVLINK_MSG_ID_HEARTBEAT:
            if msg.type != mavlink.MAV_TYPE_GCS and msg.autopilot != mavlink.MAV_AUTOPILOT_INVALID \
                    and self.link.follows(src):
                self._vehicle_heartbeat(msg, now)
        if self.link.target is None or src[0] != self.link.target[0]:
            return 0, 0, 0
        lost = self.packets.packet(src, msg.get_seq())  # from the sequence numbers of this vehicle's components
        if src != self.link.target:
            return 1, lost, 0
        t = msg.get_type()
        self.msg[t] = msg
        self.msg_time[t] = now
        handler = HANDLERS.get(msg_id)
        if handler is not None:
            handler(self, msg, now)
        return 1, lost, int(msg_id == mavlink.MAVLINK_MSG_ID_ATTITUDE)

    def _on_attitude(self, msg, now: float) -> None:
        boot_ms = msg.time_boot_ms
        if self.last_boot_ms is not None and boot_ms + REBOOT_CLOCK_JUMP_MS < self.last_boot_ms:
            self._alert("vehicle rebooted (its clock went back)")
            self.ground_estimator.reset()
            self.ground_wind.reset()
        self.last_boot_ms = boot_ms
        self._ground_update(msg, now)

    def _on_local_position(self, msg, now: float) -> None:
        self._ground_wind_update(msg, now)

    def _on_global_position(self, msg, now: float) -> None:
        if not self._local_position_fresh(now):  # (LOCAL_POSITION_NED is the better velocity)
            self._ground_wind_update(msg, now)

    def _on_debug_vect(self, msg, now: float) -> None:
        name = mavlink_text(msg.name)
        if name == "GG_DHAT":
            self.dhat, self.dhat_time = (msg.x, msg.y, msg.z), now
        elif name == "GG_DTRUE":
            self.dtrue, self.dtrue_time = (msg.x, msg.y, msg.z), now

    def _on_command_ack(self, msg, now: float) -> None:
        self._acks.resolve(msg.command, msg.result)

    def _on_system_time(self, msg, now: float) -> None:
        if msg.time_unix_usec > 0:
            self.epoch_unix_s = msg.time_unix_usec * 1e-6 - msg.time_boot_ms * 1e-3

    def _on_home_position(self, msg, now: float) -> None:
        self.home_latlon = (msg.latitude * 1e-7, msg.longitude * 1e-7, msg.altitude * 1e-3)
        self.home_from_vehicle = True

    def _on_mission_message(self, msg, now: float) -> None:
        self.mission.on_message(msg, now)

    def _param_value(self, msg, now: float) -> None:
        pid = mavlink_text(msg.param_id)
        if pid in frames.frame_params(self.autopilot_kind) or pid in camera_params():
            value = float(msg.param_value)
            if self.autopilot_kind == modes.PX4 and msg.param_type in (mavlink.MAV_PARAM_TYPE_INT32,
                                                                     mavlink.MAV_PARAM_TYPE_UINT32):
                value = float(struct.unpack("<i", struct.pack("<f", value))[0])  # PX4 bytewise int encoding
            (self.camera_values if pid in camera_params() else self.frame_values)[pid] = value
            return
        decoded = decode_param_value(msg, getattr(self.link.heartbeat, "autopilot", None))
        if decoded is None:
            return
        pid, spec, value = decoded
        self.params.received(pid, value)
        if self.gustguard_onboard is None:
            self.gustguard_onboard = True
        if spec.name in GROUND_OBSERVER_GAINS:
            self.ground_estimator.set_gains({**self.ground_estimator.gains, spec.name: value})

    def _statustext(self, msg, now: float) -> None:
        text = self._statustexts.add(msg)
        if text is not None:
            self._alert(f"vehicle {SEVERITY_NAMES.get(msg.severity, msg.severity)}: {text}")

    def _ground_update(self, att, now: float) -> None:
        eta = (att.roll, att.pitch, att.yaw)
        rates = (att.rollspeed, att.pitchspeed, att.yawspeed)
        if not all(math.isfinite(x) for x in eta + rates):
            self.ground_estimator.reset()
            return
        if self.link.heartbeat is not None and not self.link.heartbeat.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED:
            self.ground_estimator.reset()  # on the ground, disarmed: nothing to estimate
            return
        thrust = motor_thrust_n(self.msg, self.msg_time, now, self.ground_estimator.model.motor_thrust_max_n)
        ref = attitude_ref_rad(self.msg, self.msg_time, now)
        self.ground_estimator.update(att.time_boot_ms * 1e-3, eta, rates, thrust, ref)

    def _local_position_fresh(self, now: float) -> bool:
        return "LOCAL_POSITION_NED" in self.msg and now - self.msg_time["LOCAL_POSITION_NED"] < 1.0

    def _ground_wind_update(self, pos, now: float) -> None:
        """One velocity sample (LOCAL_POSITION_NED, else GLOBAL_POSITION_INT) into the ground-side wind
        estimate, with the latest attitude; in the air only (armed, and not landed where the vehicle says)."""
        att = self.msg.get("ATTITUDE")
        if att is None or now - self.msg_time["ATTITUDE"] > 0.5:
            self.ground_wind.reset()
            return
        if pos.get_type() == "LOCAL_POSITION_NED":
            vel = (pos.vx, pos.vy, pos.vz)
        else:
            vel = (pos.vx * 0.01, pos.vy * 0.01, pos.vz * 0.01)
        hb = self.link.heartbeat
        armed = hb is not None and bool(hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
        ext = self.msg.get("EXTENDED_SYS_STATE")
        landed = ext is not None and now - self.msg_time["EXTENDED_SYS_STATE"] < 3.0 and ext.landed_state in (
            mavlink.MAV_LANDED_STATE_ON_GROUND, mavlink.MAV_LANDED_STATE_TAKEOFF)
        thrust = motor_thrust_n(self.msg, self.msg_time, now, self.ground_wind.model.motor_thrust_max_n)
        self.ground_wind.update(pos.time_boot_ms * 1e-3, (att.roll, att.pitch, att.yaw), vel,
                                in_air=armed and not landed, motor_thrust_n=thrust)
        self.ground_wind_time = now


_M, _C = mavlink, SourceInbound
# message id -> handler(source, msg, now), for the followed vehicle's messages
HANDLERS = {
    _M.MAVLINK_MSG_ID_ATTITUDE: _C._on_attitude,
    _M.MAVLINK_MSG_ID_LOCAL_POSITION_NED: _C._on_local_position,
    _M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: _C._on_global_position,
    _M.MAVLINK_MSG_ID_DEBUG_VECT: _C._on_debug_vect,
    _M.MAVLINK_MSG_ID_PARAM_VALUE: _C._param_value,
    _M.MAVLINK_MSG_ID_COMMAND_ACK: _C._on_command_ack,
    _M.MAVLINK_MSG_ID_STATUSTEXT: _C._statustext,
    _M.MAVLINK_MSG_ID_SYSTEM_TIME: _C._on_system_time,
    _M.MAVLINK_MSG_ID_HOME_POSITION: _C._on_home_position,
    **{msg_id: _C._on_mission_message for msg_id in FOLLOWED_MESSAGE_IDS},
}
