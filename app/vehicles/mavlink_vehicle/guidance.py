"""Guidance: the flight mode → the firmware's setpoint, every physics tick in the air.

AUTO.TAKEOFF climbs at TAKEOFF_CLIMB_M_S to the target altitude, then holds (AUTO.LOITER);
AUTO.LAND descends at LAND_DESCENT_M_S; AUTO.RTL returns at RTL_SPEED_M_S at its altitude,
then descends; AUTO.MISSION flies the mission (``mission``); OFFBOARD flies the offboard setpoint; POSCTL and AUTO.LOITER hold position.
"""
from __future__ import annotations

import math

from sim.sensors import Measurement

from app.control.firmware import Setpoint
from app.vehicles import px4_modes as px4
from app.vehicles.mavlink_vehicle.host import VehicleHost
from app.vehicles.mavlink_vehicle.statustext import SEV_INFO

TAKEOFF_CLIMB_M_S = 1.5
LAND_DESCENT_M_S = 0.7
RTL_SPEED_M_S = 3.0


def guide(v: VehicleHost, m: Measurement) -> None:
    """Set the firmware's setpoint for this tick from the mode (and the mode's progress)."""
    mode, dt = v.mode, v.dt_s
    fc = v.fc
    if mode == px4.MODE_TAKEOFF:
        target_d = -v.target_alt_m
        step = TAKEOFF_CLIMB_M_S * dt
        if v.sp_d > target_d + step:
            v.sp_d -= step
            vd = -TAKEOFF_CLIMB_M_S
        elif v.sp_d < target_d - step:  # asked to go lower than where it is
            v.sp_d += step
            vd = TAKEOFF_CLIMB_M_S
        else:
            v.sp_d, vd = target_d, 0.0
            if abs(m.pos_d_m - target_d) < 0.3:
                v.hold = ((v.takeoff_ne[0], v.takeoff_ne[1], target_d), v.hold[1])
                v.set_mode(px4.MODE_LOITER, announce=False)
                v.statustext(f"takeoff complete: holding at {v.target_alt_m:g} m", SEV_INFO)
        fc.setpoint = Setpoint(position_ned_m=(v.takeoff_ne[0], v.takeoff_ne[1], v.sp_d),
                               velocity_ned_m_s=(0.0, 0.0, vd), yaw_rad=v.hold[1])
    elif mode == px4.MODE_LAND or (mode == px4.MODE_RTL and v.rtl_phase == "descend"):
        v.sp_d += LAND_DESCENT_M_S * dt
        # a setpoint up to 3 m below the vehicle: on the ground (whatever the nav altitude error)
        # that asks for clearly less thrust than the weight, and the land detector sees it
        v.sp_d = min(v.sp_d, m.pos_d_m + 3.0)
        pos, yaw = v.hold
        fc.setpoint = Setpoint(position_ned_m=(pos[0], pos[1], v.sp_d),
                               velocity_ned_m_s=(0.0, 0.0, LAND_DESCENT_M_S), yaw_rad=yaw)
    elif mode == px4.MODE_RTL:
        pos, yaw = v.hold
        dn, de = -pos[0], -pos[1]
        dist = math.hypot(dn, de)
        step = RTL_SPEED_M_S * dt
        if dist <= step:
            v.hold = ((0.0, 0.0, pos[2]), yaw)
            if math.hypot(m.pos_n_m, m.pos_e_m) < 1.0:
                v.rtl_phase = "descend"
                v.sp_d = pos[2]
            vel = (0.0, 0.0, 0.0)
        else:
            vel = (RTL_SPEED_M_S * dn / dist, RTL_SPEED_M_S * de / dist, 0.0)
            v.hold = ((pos[0] + vel[0] * dt, pos[1] + vel[1] * dt, pos[2]), yaw)
        fc.setpoint = Setpoint(position_ned_m=v.hold[0], velocity_ned_m_s=vel, yaw_rad=yaw)
    elif mode == px4.MODE_MISSION:
        v.mission.guide(v, m)
    elif mode == px4.MODE_OFFBOARD and v.offboard_sp is not None:
        sp = v.offboard_sp
        if sp[0] == "position":
            fc.setpoint = Setpoint(position_ned_m=sp[1], velocity_ned_m_s=sp[2], yaw_rad=sp[3])
        elif sp[0] == "velocity":
            c = v.carrot or (m.pos_n_m, m.pos_e_m, m.pos_d_m)
            vel = sp[1]
            c = (c[0] + vel[0] * dt, c[1] + vel[1] * dt, min(c[2] + vel[2] * dt, 0.5))
            # the carrot never runs away from the vehicle
            c = tuple(min(max(ci, pi - 2.0), pi + 2.0) for ci, pi in zip(c, (m.pos_n_m, m.pos_e_m, m.pos_d_m)))
            v.carrot = c
            fc.setpoint = Setpoint(position_ned_m=c, velocity_ned_m_s=vel, yaw_rad=sp[2])
        else:
            tilt = math.radians(v.gains["tilt_max"])
            eta = sp[1]
            fc.setpoint = Setpoint(mode="attitude", attitude_rad=(max(-tilt, min(tilt, eta[0])),
                                                                  max(-tilt, min(tilt, eta[1])), eta[2]),
                                   thrust_fraction=sp[2])
    else:  # POSCTL, AUTO.LOITER: hold
        pos, yaw = v.hold
        sp = fc.setpoint
        if sp.mode != "position" or sp.position_ned_m != pos or sp.velocity_ned_m_s != (0.0, 0.0, 0.0):
            fc.setpoint = Setpoint(position_ned_m=pos, yaw_rad=yaw)
