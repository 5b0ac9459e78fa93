"""Flight modes and arming of the simulated vehicle, on its flight thread (``FlightModes``, a part of
``vehicle.MavlinkVehicle``): ``set_mode`` (POSCTL / AUTO.LOITER / AUTO.LAND hold where the vehicle is,
AUTO.RTL returns at RTL_MIN_ALT_M at least, AUTO.TAKEOFF / OFFBOARD / AUTO.MISSION lift off when armed on
the ground), ``arm`` / ``disarm`` with their refusals (battery, the flavour's pre-arm checks, modes, no
offboard setpoint stream, in the air), and what the land detector does when it sees a landing.
"""
from __future__ import annotations

import time
from typing import Optional

from app.vehicles import px4_modes as px4
from app.vehicles.mavlink_vehicle import flavour
from app.vehicles.mavlink_vehicle.battery import BATTERY_CRITICAL
from app.vehicles.mavlink_vehicle.failsafe import OFFBOARD_LOSS_S
from app.vehicles.mavlink_vehicle.results import RESULT_ACCEPTED, RESULT_DENIED, RESULT_FAILED
from app.vehicles.mavlink_vehicle.statustext import SEV_CRITICAL, SEV_INFO

RTL_MIN_ALT_M = 10.0


class FlightModes:
    """The vehicle's mode and arming state changes; the vehicle provides its state (``mode``, ``armed``,
    ``flying``, ``hold``, ``measurement``, ``fc``, ``mission``, ``battery``, ...), ``statustext`` and ``log``."""

    def _hold_here(self) -> None:
        m = self.measurement
        d = min(m.pos_d_m, -0.5) if self.flying else m.pos_d_m
        self.hold = ((m.pos_n_m, m.pos_e_m, d), m.yaw_rad)
        self.sp_d = m.pos_d_m

    def set_mode(self, mode: px4.Px4Mode, announce: bool = True, ap_mode: Optional[int] = None) -> None:
        """Fly behaviour ``mode``; ``ap_mode``: the ArduCopter mode number to show (derived when None)."""
        old, old_label = self.mode, flavour.mode_label(self)
        self.ap_mode = ap_mode if ap_mode is not None else flavour.reported_mode_after(self, mode)
        self.mode = mode
        m = self.measurement
        if mode in (px4.MODE_POSCTL, px4.MODE_LOITER):
            self._hold_here()
        elif mode == px4.MODE_LAND:
            self._hold_here()
        elif mode == px4.MODE_RTL:
            self._hold_here()
            pos = self.hold[0]
            self.hold = ((pos[0], pos[1], min(pos[2], -RTL_MIN_ALT_M)), self.hold[1])
            self.rtl_phase = "return"
        elif mode == px4.MODE_TAKEOFF:
            self.takeoff_ne = (m.pos_n_m, m.pos_e_m)
            self.sp_d = m.pos_d_m
            self.hold = (self.hold[0], m.yaw_rad)
            if self.armed and not self.flying:
                self._start_flying()
        elif mode == px4.MODE_OFFBOARD:
            self.carrot = None
            if self.armed and not self.flying:
                self._start_flying()
        elif mode == px4.MODE_MISSION:
            self.mission.enter(self)
            if self.armed and not self.flying:
                self._start_flying()
        label = flavour.mode_label(self)
        if announce and (old != mode or old_label != label):
            self.statustext(f"mode {label}", SEV_INFO)
        elif old != mode or old_label != label:
            self.log(f"mode {old_label} -> {label}")

    def _start_flying(self) -> None:
        self.fc.reset()
        self.flying = True
        self.landed_since_s = None
        self.contact = 0.0
        self.arm_time_s = self.t_s

    def start_mission_flight(self) -> None:
        """Armed on the ground in the mission mode (MAV_CMD_MISSION_START): lift off into the mission."""
        self.mission.enter(self)
        self._start_flying()

    def _landed_now(self, t: float) -> None:
        self.flying = False
        self.landed_since_s = t
        self.contact = 0.0
        self.statustext("landing detected", SEV_INFO)
        if flavour.is_ardupilot(self):
            pass  # ArduCopter stays in LAND / RTL on the ground (and disarms)
        elif self.mode in (px4.MODE_LAND, px4.MODE_RTL, px4.MODE_OFFBOARD, px4.MODE_TAKEOFF, px4.MODE_MISSION):
            self.set_mode(px4.MODE_LOITER, announce=False)
        self._hold_here()

    def arm(self) -> tuple[int, Optional[str]]:
        """(MAV_RESULT, reason for a refusal)."""
        if self.armed:
            return RESULT_ACCEPTED, None
        if self.battery.soc < BATTERY_CRITICAL:
            return RESULT_DENIED, f"arming denied: battery {self.battery.soc * 100:.0f} % (critical)"
        prearm = flavour.prearm_refusal(self)
        if prearm is not None:
            return RESULT_FAILED, prearm
        if self.mode in (px4.MODE_LAND, px4.MODE_RTL):
            return RESULT_DENIED, f"arming denied in {self.mode.name}: switch to POSCTL or AUTO.LOITER"
        if self.mode == px4.MODE_OFFBOARD and time.monotonic() - self.offboard_last_s > OFFBOARD_LOSS_S:
            return RESULT_DENIED, "arming denied: OFFBOARD without a setpoint stream"
        self.armed = True
        self.arm_time_s = self.t_s
        self.landed_since_s = None
        self.fc.reset()
        self.statustext("armed", SEV_INFO)
        if self.mode in (px4.MODE_TAKEOFF, px4.MODE_OFFBOARD, px4.MODE_MISSION):
            self.set_mode(self.mode, announce=False)
            self._start_flying()
        return RESULT_ACCEPTED, None

    def disarm(self, reason: str, force: bool = False) -> tuple[int, Optional[str]]:
        """(MAV_RESULT, reason for a refusal); in the air only with ``force``. ``reason`` is announced."""
        if not self.armed:
            return RESULT_ACCEPTED, None
        if self.flying and not force:
            return RESULT_DENIED, "disarming denied: not landed (param2=21196 forces it)"
        self.armed = False
        self.flying = False
        self.fc.reset()
        self.statustext(reason, SEV_CRITICAL if force else SEV_INFO, force=True)
        return RESULT_ACCEPTED, None
