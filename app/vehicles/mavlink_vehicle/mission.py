"""Missions on the simulated vehicle: the MAVLink mission protocol, flying the mission in the
mission mode (PX4 AUTO.MISSION, ArduCopter AUTO) and the distance-triggered camera.

The mission protocol (upload, download, clear, set current; ArduPilot's stored frames and its NO_SPACE
after boot) is ``mission_protocol``'s, the base of ``VehicleMission``; here: MAV_CMD_MISSION_START and
MAV_CMD_DO_SET_MISSION_CURRENT (``commands``) and, as a real PX4 does, its mission mode not available for
PX4_MISSION_CHECK_S after an upload (``switch_refusal``).

- PX4: MISSION_CURRENT at 1 Hz and on every change (mission_state ACTIVE while items are left, COMPLETE
  once the last is reached; total 65535 without a mission). MISSION_ITEM_REACHED as a real PX4 SITL sent
  it (bench/bench_sitl.py; its mavlink_mission.cpp): the item reached last once the vehicle flies a NAV
  item again — a waypoint's DO items run at once, so a survey's waypoints show as the camera item after
  them — once on a change, then with the next PX4_REACHED_REPEATS 1 Hz MISSION_CURRENTs. ArduPilot, as a real
  ArduCopter 4.7 did: MISSION_CURRENT only as a stream asked for (SET_MESSAGE_INTERVAL; ``current_message``),
  never on a change, MISSION_ITEM_REACHED for all but the camera's items, and STATUSTEXTs "Mission: N name"
  as each item starts and "Reached command #N" for each waypoint.

Flying (``guide``, every physics tick in the mission mode): NAV_TAKEOFF climbs where the vehicle is;
NAV_WAYPOINT flies the straight leg from the previous waypoint at the mission's speed
(DO_CHANGE_SPEED; DEFAULT_SPEED_M_S), accelerating out of the last waypoint and braking into the next
at LEG_ACCEL_M_S2 (to CORNER_SPEED_M_S: a survey's turns are 90° or more), and is reached when the vehicle passes the plane through the
waypoint across the leg within ACCEPT_RADIUS_M of it (with the distance camera on, half a trigger
distance past it: the run-out that takes a line's last photo even when its first came a little late;
one passed wider, as at the corner before a line, is flown back to first);
NAV_LOITER_UNLIM slows to its position and holds there (reached within LOITER_RADIUS_M);
NAV_LAND / NAV_RETURN_TO_LAUNCH switch to the vehicle's land / return behaviour. After the last item
the vehicle holds where it is, still in the mission mode. Yaw turns towards each leg's heading at
YAW_RATE_RAD_S.

Camera (only with one configured, ``VehicleConfig.camera``): DO_SET_CAM_TRIGG_DIST d (param3 = 1: one photo at once) fires a photo whenever the vehicle's
horizontal position is d from the last photo's, in any mode while in the air, until d = 0 (ArduPilot's
behaviour). Each photo sends CAMERA_FEEDBACK (ArduPilot; position, attitude estimate, img_idx counted
from 1 since the mission was uploaded, no CAMERA_TRIGGER) or CAMERA_IMAGE_CAPTURED (PX4, image_index from
0 at boot and on through later missions, camera_id 1), as the real firmware's GCS link does
(``camera.photo_message``). A final NAV_LOITER_UNLIM is never reported reached (nor the mission complete):
a real PX4 and a real ArduCopter ("Mission: 11 LoitUnlim", then nothing) just hold there.

Link loss: the mission goes on (``failsafe``: the GCS-loss hold applies to the manual/guided modes
only), as ArduPilot with its default FS_GCS_ENABLE = 0 (and with 2, "continue in AUTO") and PX4 with
its default NAV_DLL_ACT = 0.
"""
from __future__ import annotations

import math
import time
from typing import Optional

from sim.sensors import Measurement

from app.control.firmware import Setpoint
from app.control.observers import wrap_pi
from app.vehicles import mission_items as mi
from app.vehicles import px4_modes as px4
from app.vehicles.mavlink_common import mavlink
from app.vehicles.mavlink_vehicle import flavour
from app.vehicles.mavlink_vehicle.camera import photo_message
from app.vehicles.mavlink_vehicle.config import finite
from app.vehicles.mavlink_vehicle.host import VehicleHost
from app.vehicles.mavlink_vehicle.mission_protocol import SPEED_LIMITS_M_S, MissionProtocol
from app.vehicles.mavlink_vehicle.results import RESULT_ACCEPTED, RESULT_TEMP_REJECTED
from app.vehicles.mavlink_vehicle.statustext import SEV_INFO, SEV_WARNING

CURRENT_PERIOD_S = 1.0
PX4_REACHED_REPEATS = 10  # a real PX4 says an item reached once, then again with 10 of its 1 Hz MISSION_CURRENTs
DEFAULT_SPEED_M_S = 5.0  # PX4 MPC_XY_CRUISE
TAKEOFF_CLIMB_M_S = 1.5
TAKEOFF_ACCEPT_M = 0.3
LOITER_RADIUS_M = 1.0
ACCEPT_RADIUS_M = 1.0  # a waypoint passed farther than this is flown back to
LEG_ACCEL_M_S2 = 1.5  # along a leg: out of the last waypoint, into the next
CORNER_SPEED_M_S = 0.5
YAW_RATE_RAD_S = math.radians(60.0)
MAX_DO_ITEMS_PER_TICK = 20
PX4_MISSION_CHECK_S = 1.5  # a real PX4 refused AUTO.MISSION right after an upload, took it 2 s after
MODE_MISSION = px4.Px4Mode(px4.AUTO, px4.AUTO_MISSION)
AP_ITEM_NAMES = {mi.NAV_WAYPOINT: "WP", mi.NAV_LOITER_UNLIM: "LoitUnlim", mi.NAV_RETURN_TO_LAUNCH: "RTL",
                 mi.NAV_LAND: "Land", mi.NAV_TAKEOFF: "Takeoff", mi.DO_CHANGE_SPEED: "ChangeSpeed",
                 mi.DO_SET_CAM_TRIGG_DIST: "SetCamTrigDst"}  # ArduPilot's names in its "Mission: N name" texts


class VehicleMission(MissionProtocol):
    """The vehicle's mission (its protocol: ``MissionProtocol``), the executor's progress and the camera."""

    def __init__(self) -> None:
        super().__init__()
        self.finished = False
        self.leg_start: Optional[tuple[float, float, float]] = None
        self.speed_m_s = DEFAULT_SPEED_M_S
        self.yaw_sp: Optional[float] = None
        self.hold_ned: Optional[tuple[float, float, float]] = None
        self.takeoff_sp_d: Optional[float] = None
        self.loiter_reached = False
        self.trigger_distance_m = 0.0
        self.last_photo_ne: Optional[tuple[float, float]] = None
        self.img_idx = 0
        self.current_sent_at = -1e9
        self.current_sent: Optional[tuple[int, int]] = None
        self.reached_pending: Optional[int] = None  # PX4: the item reached last, not yet said
        self.reached_said: Optional[int] = None  # PX4: the item said reached last, and how often it was repeated
        self.reached_repeats = 0
        self.accepted_at = -1e9  # monotonic s the last upload was accepted
        self.unavailable_said = False  # PX4: "Switching to Mission is currently not available" said for it

    # -- state ------------------------------------------------------------------------------
    def first(self, v: VehicleHost) -> int:
        return mi.first_item("ardupilot" if flavour.is_ardupilot(v) else "px4")

    def has_mission(self, v: VehicleHost) -> bool:
        return len(self.items) > self.first(v)

    def taking_off(self, v: VehicleHost) -> bool:
        return (v.mode == MODE_MISSION and not self.finished and self.current < len(self.items)
                and self.items[self.current].command == mi.NAV_TAKEOFF)

    def restart(self, v: VehicleHost, seq: Optional[int] = None) -> None:
        """Fly from item ``seq`` (default the first) on, from where the vehicle is."""
        self.current = self.first(v) if seq is None else seq
        self.finished = not self.has_mission(v)
        self._leg_from_here(v)
        self.send_current(v)

    def _leg_from_here(self, v: VehicleHost) -> None:
        m = v.measurement
        self.leg_start = (m.pos_n_m, m.pos_e_m, m.pos_d_m)
        self.hold_ned = None
        self.takeoff_sp_d = None
        self.loiter_reached = False
        self.yaw_sp = None

    def accepted(self, v: VehicleHost) -> None:
        """A new mission was uploaded: its mission mode checked first (PX4), flown from its start. ArduPilot
        counts its photos from 1 again; PX4's image_index counts on since boot (camera_trigger's sequence)."""
        if flavour.is_ardupilot(v):
            self.img_idx = 0
        self.reached_pending = self.reached_said = None
        self.trigger_distance_m = 0.0
        self.accepted_at = time.monotonic()
        self.unavailable_said = False
        self.restart(v)

    def enter(self, v: VehicleHost) -> None:
        """The vehicle switched into the mission mode: continue from the current item, from here."""
        if self.current < self.first(v) or self.current >= len(self.items):
            self.current = self.first(v)
        self.finished = not self.has_mission(v)
        self._leg_from_here(v)
        self._announce(v)
        self.send_current(v)

    def supervise(self, v: VehicleHost, now: float) -> None:
        """Every 10 ms: upload time-outs, MISSION_CURRENT at 1 Hz (PX4)."""
        self.upload_timeouts(v, now)
        if now - self.current_sent_at >= CURRENT_PERIOD_S:
            self.send_current(v, force=True)
            if self.reached_said is not None and self.reached_repeats < PX4_REACHED_REPEATS:
                self.reached_repeats += 1
                v.queue_out([mavlink.MAVLink_mission_item_reached_message(self.reached_said)])

    def send_current(self, v: VehicleHost, force: bool = False) -> None:
        """MISSION_CURRENT on a change (or ``force``d) — PX4's way; an ArduPilot sends it only as a stream."""
        if flavour.is_ardupilot(v):
            return
        state = self.mission_state(v)
        key = (self.current, state)
        if not force and key == self.current_sent:
            return
        self.current_sent = key
        self.current_sent_at = time.monotonic()
        v.queue_out([self.current_message(v)])

    def current_message(self, v: VehicleHost):
        """MISSION_CURRENT now (the stream's, asked for by SET_MESSAGE_INTERVAL). As a real ArduCopter sends it:
        seq 0 until the mission is started, total = the last item's seq (home not counted), mission_mode 0
        outside AUTO."""
        state = self.mission_state(v)
        in_mission = v.mode == MODE_MISSION
        if flavour.is_ardupilot(v):
            seq = 0 if state == mavlink.MISSION_STATE_NOT_STARTED else self.current
            return mavlink.MAVLink_mission_current_message(seq, max(0, len(self.items) - 1), state, int(in_mission))
        return mavlink.MAVLink_mission_current_message(self.current, len(self.items) or 65535, state,
                                                       1 if in_mission else 2)

    def mission_state(self, v: VehicleHost) -> int:
        if not self.has_mission(v):
            return mavlink.MISSION_STATE_NO_MISSION
        if self.finished:
            return mavlink.MISSION_STATE_COMPLETE
        if v.mode != MODE_MISSION:
            return mavlink.MISSION_STATE_NOT_STARTED if self.current == self.first(v) else mavlink.MISSION_STATE_PAUSED
        return mavlink.MISSION_STATE_ACTIVE

    def switch_refusal(self, v: VehicleHost) -> Optional[tuple[int, str]]:
        """PX4 checks a new mission for PX4_MISSION_CHECK_S before its mission mode is available (a real
        PX4): a switch in that time is ACKed but not done, with "Switching to Mission is currently not
        available"; a repeat is temporarily rejected. None: the switch may go ahead."""
        if flavour.is_ardupilot(v) or time.monotonic() - self.accepted_at >= PX4_MISSION_CHECK_S:
            return None
        reason = "Switching to Mission is currently not available"
        if not self.unavailable_said:
            self.unavailable_said = True
            return RESULT_ACCEPTED, reason
        return RESULT_TEMP_REJECTED, reason

    def clear(self, v: VehicleHost) -> None:
        self.items = ()
        self.current = 0
        self.finished = True
        self.trigger_distance_m = 0.0
        if v.mode == MODE_MISSION:
            v.set_mode(px4.MODE_LOITER if v.flying else px4.MODE_POSCTL, announce=False,
                       ap_mode=flavour.AP["LOITER"] if v.flying else None)
            v.statustext("mission cleared: holding position", SEV_WARNING, force=True)
        self.send_current(v, force=True)

    def set_current(self, v: VehicleHost, seq) -> tuple[bool, str]:
        if not finite(seq) or not self.first(v) <= int(seq) < len(self.items):
            return False, f"mission: no item {seq!r} to make current (items {self.first(v)}..{len(self.items) - 1})"
        self.restart(v, int(seq))
        return True, ""

    # -- flying -----------------------------------------------------------------------------
    def _reached(self, v: VehicleHost, report: bool = True) -> None:
        """The current item done: MISSION_ITEM_REACHED (``report``; on ArduPilot not for the camera's items,
        which its mission library runs itself, as a real ArduCopter did), then the next one."""
        cmd = self.items[self.current].command
        ardupilot = flavour.is_ardupilot(v)
        if report and not ardupilot:
            self.reached_pending = self.current  # said once the vehicle flies a NAV item (``_say_reached``)
        elif report and cmd != mi.DO_SET_CAM_TRIGG_DIST:
            v.queue_out([mavlink.MAVLink_mission_item_reached_message(self.current)])
        if report and ardupilot and cmd == mi.NAV_WAYPOINT:
            v.statustext(f"Reached command #{self.current}", SEV_INFO, key=f"mission:reached:{self.current}")
        self.current += 1
        if self.current >= len(self.items):
            self.current = len(self.items) - 1
            self.finished = True
            v.statustext("mission complete: holding position", SEV_INFO)
        else:
            self._announce(v)
        self.send_current(v)

    def _say_reached(self, v: VehicleHost) -> None:
        """PX4: MISSION_ITEM_REACHED for the item reached last, now that the DO items after it have run."""
        if self.reached_pending is not None and self.reached_pending != self.reached_said:
            self.reached_said, self.reached_repeats = self.reached_pending, 0
            v.queue_out([mavlink.MAVLink_mission_item_reached_message(self.reached_said)])
        self.reached_pending = None

    def _announce(self, v: VehicleHost) -> None:
        """ArduPilot says which item it starts: "Mission: 3 WP" (as a real ArduCopter does)."""
        if flavour.is_ardupilot(v) and self.first(v) <= self.current < len(self.items):
            name = AP_ITEM_NAMES.get(self.items[self.current].command, str(self.items[self.current].command))
            v.statustext(f"Mission: {self.current} {name}", SEV_INFO, key=f"mission:item:{self.current}")

    def guide(self, v: VehicleHost, m: Measurement) -> None:
        """The firmware's setpoint for this tick in the mission mode."""
        pos = (m.pos_n_m, m.pos_e_m, m.pos_d_m)
        for _ in range(MAX_DO_ITEMS_PER_TICK):
            if self.finished or self.current >= len(self.items):
                break
            it = self.items[self.current]
            if it.command in mi.NAV_COMMANDS:
                break
            self._do(v, it, pos)
            self._reached(v)
        self._say_reached(v)
        if self.finished or self.current >= len(self.items):
            self._hold(v, m)
            return
        it = self.items[self.current]
        home = mi.Home(v.config.home_lat_deg, v.config.home_lon_deg, v.config.home_alt_amsl_m)
        if it.command == mi.NAV_TAKEOFF:
            self._takeoff(v, m, it)
        elif it.command == mi.NAV_WAYPOINT:
            target = mi.item_ned(it, home) or pos
            self._leg(v, m, pos, target, loiter=False)
        elif it.command == mi.NAV_LOITER_UNLIM:
            target = mi.item_ned(it, home) or self.leg_start or pos
            self._leg(v, m, pos, target, loiter=True)
        elif it.command == mi.NAV_LAND:
            self._reached(v)
            self._say_reached(v)
            v.set_mode(px4.MODE_LAND, announce=False)
        elif it.command == mi.NAV_RETURN_TO_LAUNCH:
            self._reached(v)
            self._say_reached(v)
            v.set_mode(px4.MODE_RTL, announce=False)

    def _do(self, v: VehicleHost, it: mi.MissionItem, pos) -> None:
        if it.command == mi.DO_CHANGE_SPEED and finite(it.param2) and it.param2 > 0:
            self.speed_m_s = min(max(it.param2, SPEED_LIMITS_M_S[0]), SPEED_LIMITS_M_S[1])
        elif it.command == mi.DO_SET_CAM_TRIGG_DIST:
            if not v.config.camera:
                return  # no camera configured: the firmware takes no photos (``camera``)
            self.trigger_distance_m = it.param1
            self.last_photo_ne = None
            if it.param3 == 1.0 and v.flying:
                self.photo(v, v.measurement)
            elif it.param1 > 0:
                self.last_photo_ne = (pos[0], pos[1])

    def _hold(self, v: VehicleHost, m: Measurement) -> None:
        if self.hold_ned is None:
            self.hold_ned = (m.pos_n_m, m.pos_e_m, min(m.pos_d_m, -0.5))
        self._setpoint(v, self.hold_ned, (0.0, 0.0, 0.0), None)

    def _takeoff(self, v: VehicleHost, m: Measurement, it: mi.MissionItem) -> None:
        alt = it.z if it.frame in mi.RELATIVE_FRAMES else it.z - v.config.home_alt_amsl_m
        target_d = -alt
        if self.takeoff_sp_d is None:
            self.takeoff_sp_d = m.pos_d_m
            self.leg_start = (m.pos_n_m, m.pos_e_m, m.pos_d_m)
            if m.pos_d_m <= target_d + TAKEOFF_ACCEPT_M:  # already up there (ArduPilot: not reported)
                self.leg_start = (m.pos_n_m, m.pos_e_m, m.pos_d_m)
                self.takeoff_sp_d = None
                self._reached(v, report=not flavour.is_ardupilot(v))
                return
        step = TAKEOFF_CLIMB_M_S * v.dt_s
        vd = 0.0
        if self.takeoff_sp_d > target_d + step:
            self.takeoff_sp_d -= step
            vd = -TAKEOFF_CLIMB_M_S
        else:
            self.takeoff_sp_d = target_d
        n0, e0, _ = self.leg_start
        self._setpoint(v, (n0, e0, self.takeoff_sp_d), (0.0, 0.0, vd), None)
        if self.takeoff_sp_d == target_d and abs(m.pos_d_m - target_d) < TAKEOFF_ACCEPT_M:
            self.leg_start = (n0, e0, target_d)
            self.takeoff_sp_d = None
            self._reached(v)

    def _leg(self, v: VehicleHost, m: Measurement, pos, target, loiter: bool) -> None:
        if loiter and self.hold_ned is not None:  # at the loiter point: hold there (for ever)
            self._setpoint(v, self.hold_ned, (0.0, 0.0, 0.0), None)
            if not self.loiter_reached and math.dist(pos, self.hold_ned) < LOITER_RADIUS_M:
                self.loiter_reached = True  # (never reported: a loiter-unlimited item is never done)
            return
        start = self.leg_start or pos
        vec = (target[0] - start[0], target[1] - start[1], target[2] - start[2])
        length = math.sqrt(vec[0] ** 2 + vec[1] ** 2 + vec[2] ** 2)
        u = (vec[0] / length, vec[1] / length, vec[2] / length) if length > 1e-3 else (0.0, 0.0, 0.0)
        s = (pos[0] - start[0]) * u[0] + (pos[1] - start[1]) * u[1] + (pos[2] - start[2]) * u[2]
        # with the distance camera on (along a survey line), run out half a trigger distance past the
        # waypoint: the line's last photo is taken even when its first came up to that much late
        run_out = 0.5 * self.trigger_distance_m if not loiter and length > 1e-3 else 0.0
        passed = (start[0] + (length + run_out) * u[0], start[1] + (length + run_out) * u[1],
                  start[2] + (length + run_out) * u[2])
        if length <= 1e-3 or s >= length + run_out:  # passed the plane through the target, across the leg
            if loiter:
                self.hold_ned = target
                self._setpoint(v, target, (0.0, 0.0, 0.0), None)
                return
            if math.dist(pos, passed) > ACCEPT_RADIUS_M:  # passed it wide (a corner cut): go back to it
                self._setpoint(v, passed, (0.0, 0.0, 0.0), None)
                return
            self.leg_start = target  # the next leg is the planned straight line from this waypoint
            self._reached(v)
            return
        # accelerate out of the last waypoint and brake into this one (every turn of a survey is ~90°
        # or more), down to CORNER_SPEED_M_S at the waypoint (0 for a loiter point)
        v_end = 0.0 if loiter else CORNER_SPEED_M_S
        speed = min(self.speed_m_s, v_end + math.sqrt(2.0 * LEG_ACCEL_M_S2 * max(0.0, length + run_out - s)),
                    CORNER_SPEED_M_S + math.sqrt(2.0 * LEG_ACCEL_M_S2 * max(0.0, s)))
        c = max(0.0, s)
        sp = (start[0] + c * u[0], start[1] + c * u[1], start[2] + c * u[2])
        horiz = math.hypot(vec[0], vec[1])
        heading = math.atan2(vec[1], vec[0]) if horiz > 1.0 else None
        self._setpoint(v, sp, (speed * u[0], speed * u[1], speed * u[2]), heading)

    def _setpoint(self, v: VehicleHost, pos, vel, heading: Optional[float]) -> None:
        if self.yaw_sp is None:
            self.yaw_sp = v.measurement.yaw_rad
        if heading is not None:
            step = YAW_RATE_RAD_S * v.dt_s
            self.yaw_sp = wrap_pi(self.yaw_sp + max(-step, min(step, wrap_pi(heading - self.yaw_sp))))
        v.hold = (pos, self.yaw_sp)
        v.fc.setpoint = Setpoint(position_ned_m=pos, velocity_ned_m_s=vel, yaw_rad=self.yaw_sp)

    # -- camera -----------------------------------------------------------------------------
    def camera_tick(self, v: VehicleHost, m: Measurement) -> None:
        d = self.trigger_distance_m
        if d <= 0.0:
            return
        last = self.last_photo_ne
        if last is None:
            self.last_photo_ne = (m.pos_n_m, m.pos_e_m)
            return
        if math.hypot(m.pos_n_m - last[0], m.pos_e_m - last[1]) >= d:
            self.photo(v, m)

    def photo(self, v: VehicleHost, m: Measurement) -> None:
        self.img_idx += 1
        self.last_photo_ne = (m.pos_n_m, m.pos_e_m)
        v.queue_out([photo_message(v, m, self.img_idx)])
