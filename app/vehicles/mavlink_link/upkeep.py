"""The source's housekeeping on its I/O thread (``SourceUpkeep``, a part of ``source.MavlinkSource``),
after every wake-up of the link (~50 Hz at least): the ground station's heartbeat, the link-loss check,
the synchronisation after a (re)connection (the GG_ parameters read back: gustguard on board or a stock
autopilot), the frame parameters asked for until known, the telemetry asked for at the rates this link
carries (``link_budget``; again when the link kind or what the vehicle runs changes) and HOME_POSITION
asked for until it comes.

The state it reads and writes is the source's (``source.MavlinkSource._init_state``): this class only
groups that job's methods, and has no state of its own.
"""
from __future__ import annotations

import time

from app.control.params import PARAM_SPECS
from app.vehicles import frames
from app.vehicles.mavlink_common import mavlink
from app.vehicles.mavlink_link.link_budget import fitted_intervals, is_serial

SYNC_TIMEOUT_S = 1.5  # no GG_COMP_EN answer within this after the first heartbeat: a stock vehicle
FRAME_TIMEOUT_S = 6.0  # the frame parameters not reported within this after the first heartbeat: unknown
HOME_REQUEST_S = 5.0  # ask for HOME_POSITION again this often until it comes (ArduPilot sets home late)
SNAPSHOT_IDLE_S = 0.1
RATE_REQUEST_REPEATS, RATE_REQUEST_EVERY_S = 3, 1.5  # the telemetry requests, sent this many times this far apart
RADIO_STATUS_FRESH_S = 5.0  # a RADIO_STATUS this recent: the link is a telemetry radio


class SourceUpkeep:
    """The periodic part of the source's I/O thread (see the module doc)."""

    def _on_tick(self, now: float) -> None:
        if self._pending_ground_gains is not None:
            self.ground_estimator.set_gains(self._pending_ground_gains)
            self._publish(now)
            self._pending_ground_gains = None  # the caller waits for this, after the snapshot shows it
        if now - self._last_gcs_hb >= 1.0:
            self._last_gcs_hb = now
            self.io.send(mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0,
                                                           mavlink.MAV_STATE_ACTIVE, 3))
        if self.link.check_lost(now, self.lost_after_s):
            self._alert(f"link lost: no heartbeat from vehicle {self.link.target[0]}:{self.link.target[1]} "
                        f"for {self.lost_after_s:g} s")
            self.ground_estimator.reset()
            self.ground_wind.reset()
            with self._cond:
                self._cond.notify_all()
        if self.link.state == "reconnecting":
            self._sync(now)
        if self.link.state != "lost" and self.link.target is not None:
            self._read_frame(now)
            if self.request_rates and self.link.state != "lost":
                self._request_rates(self.link.target)  # (a radio found, gustguard found on board: refit)
            if self.request_rates and not self.home_from_vehicle and now - self._home_requested >= HOME_REQUEST_S:
                self._home_requested = now
                sys_, comp = self.link.target
                self.io.send(mavlink.MAVLink_command_long_message(sys_, comp, mavlink.MAV_CMD_REQUEST_MESSAGE, 0,
                                                                  mavlink.MAVLINK_MSG_ID_HOME_POSITION, 0, 0, 0, 0, 0, 0))
        self.mission.tick(now)
        if now - self._last_snapshot >= SNAPSHOT_IDLE_S:
            self._publish(now)

    def _sync(self, now: float) -> None:
        """Read the GG_ parameters back; decide whether gustguard runs on board."""
        if self.gustguard_onboard is None:
            if now - self._param_reads_sent >= 0.5:
                self._param_reads_sent = now
                sys_, comp = self.link.target
                missing = [p.mavlink_id for p in PARAM_SPECS if p.mavlink_id not in self.params.reported]
                for pid in missing:
                    self.io.send(mavlink.MAVLink_param_request_read_message(sys_, comp, pid.encode(), -1))
            if now - self.link.first_heartbeat_at > SYNC_TIMEOUT_S:
                self.gustguard_onboard = False
        if self.gustguard_onboard is not None:
            if self.gustguard_onboard and len(self.params.reported) < len(PARAM_SPECS) \
                    and now - self.link.first_heartbeat_at < 3.0 * SYNC_TIMEOUT_S:
                if now - self._param_reads_sent >= 0.5:  # keep asking for the rest, briefly
                    self._param_reads_sent = now
                    sys_, comp = self.link.target
                    for p in PARAM_SPECS:
                        if p.mavlink_id not in self.params.reported:
                            self.io.send(mavlink.MAVLink_param_request_read_message(sys_, comp, p.mavlink_id.encode(), -1))
                return
            down = self.link.connected(now)
            sys_, comp = self.link.target
            if down is not None:
                self._alert(f"link reconnected to vehicle {sys_}:{comp} after {down:.1f} s")
            else:
                self._alert(f"connected to vehicle {sys_}:{comp} "
                            f"({'gustguard on board' if self.gustguard_onboard else 'stock autopilot: ground-side estimate'})")

    def _read_frame(self, now: float) -> None:
        """Ask for the frame parameters (every 0.5 s) until the frame is known; unknown after FRAME_TIMEOUT_S."""
        if self.frame is not None:
            return
        kind = self.autopilot_kind
        frame = frames.frame_from_params(kind, self.frame_values)
        if frame is None and now - self.link.first_heartbeat_at > FRAME_TIMEOUT_S:
            frame = frames.UnknownFrame(f"the vehicle did not report {', '.join(frames.frame_params(kind))} "
                                        f"within {FRAME_TIMEOUT_S:g} s")
        if frame is not None:
            self.frame = frame
            self.ground_estimator.set_frame(frame)
            if isinstance(frame, frames.UnknownFrame):
                self._alert(f"frame {frame.label}: no ground-side estimate")
            return
        if now - self._frame_reads_sent >= 0.5:
            self._frame_reads_sent = now
            sys_, comp = self.link.target
            for pid in frames.frame_params(kind):
                if pid not in self.frame_values:
                    self.io.send(mavlink.MAVLink_param_request_read_message(sys_, comp, pid.encode(), -1))

    @property
    def link_kind(self) -> str:
        """``radio`` (a serial device, a RADIO_STATUS lately, or forced) or ``network``: the telemetry budget."""
        if self.link_kind_setting != "auto":
            return self.link_kind_setting
        if is_serial(self.connection) or (self.radio_status is not None
                                          and time.monotonic() - self.radio_status_time < RADIO_STATUS_FRESH_S):
            return "radio"
        return "network"

    def _request_rates(self, target: tuple[int, int]) -> None:
        """Ask for the telemetry fitted to this link and autopilot (``link_budget``); again when the link kind
        or what the vehicle runs changes."""
        key = (self.link_kind, bool(self.gustguard_onboard), self.autopilot_kind)
        now = time.monotonic()
        if key != self._requested_for:
            self._requested_for = key
            self.requested_intervals_us = fitted_intervals(key[0], self.signing_key is not None, key[1], key[2])
            self._rate_requests_left, self._rate_request_at = RATE_REQUEST_REPEATS, now
        if self._rate_requests_left <= 0 or now < self._rate_request_at:
            return
        # sent a few times over: on a lossy radio one request in twenty is lost, and a stream left at its
        # default rate would eat the budget
        self._rate_requests_left -= 1
        self._rate_request_at = now + RATE_REQUEST_EVERY_S
        off = {mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: -1}  # what ATTITUDE says already
        if key[0] == "radio":
            off[mavlink.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED] = 500000
        for msg_id, interval in {**self.requested_intervals_us, **off}.items():
            self.io.send(mavlink.MAVLink_command_long_message(target[0], target[1], mavlink.MAV_CMD_SET_MESSAGE_INTERVAL,
                                                              0, msg_id, interval, 0, 0, 0, 0, 0))
