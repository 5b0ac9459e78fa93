"""Telemetry: the vehicle's state as the MAVLink messages it streams (see ``streams``)."""
from __future__ import annotations

import math
import time

from app.vehicles import px4_modes as px4
from app.vehicles.coordinates import euler_to_quat, latlon_from_ne
from app.vehicles.mavlink_common import mavlink
from app.vehicles.mavlink_vehicle import flavour
from app.vehicles.mavlink_vehicle.battery import BATTERY_CAPACITY_MAH, BATTERY_CELLS, BATTERY_CRITICAL, BATTERY_LOW
from app.vehicles.mavlink_vehicle.host import VehicleHost
from app.vehicles.mavlink_vehicle.streams import (ACTUATOR_OUTPUT_STATUS, ATTITUDE, ATTITUDE_QUATERNION,
                                                  ATTITUDE_TARGET, BATTERY_STATUS, DEBUG_VECT, EXTENDED_SYS_STATE,
                                                  GLOBAL_POSITION_INT, GPS_RAW_INT, HOME_POSITION,
                                                  LOCAL_POSITION_NED, MISSION_CURRENT, POSITION_TARGET_LOCAL_NED,
                                                  SERVO_OUTPUT_RAW, STREAM_ORDER, SYS_STATUS, SYSTEM_TIME, VFR_HUD,
                                                  WIND, WIND_COV)

HEARTBEAT_PERIOD_S = 1.0
VERSION = (0, 1, 0)  # reported in AUTOPILOT_VERSION
PWM_DISARMED, PWM_MIN, PWM_MAX = 900, 1000, 2000  # µs
SENSORS_BITS = (1 | 2 | 4 | 8 | 32 | 1024 | 2048 | 4096 | 8192 | 16384 | 32768 | (1 << 21) | (1 << 25))
PREARM_BIT = 1 << 28
GEOFENCE_BIT = 1 << 20


def messages_for_tick(v: VehicleHost) -> list:
    """What goes out after physics tick ``v.ticks``: HEARTBEAT at 1 Hz, each stream at its period.

    HEARTBEAT keeps the wall clock, as an autopilot's does: a simulation starved of CPU (its time
    slipping behind) is a slow vehicle, not a lost link. The streams keep simulated time."""
    k = v.ticks
    out: list = []
    now = time.monotonic()
    if k == 1 or now - v.heartbeat_sent_s >= HEARTBEAT_PERIOD_S:
        v.heartbeat_sent_s = now
        out.append(heartbeat(v))
    periods = v.streams.period_ticks
    for msg_id in STREAM_ORDER:
        period = periods.get(msg_id, 0)
        if period and (k - 1) % period == 0:  # every stream once on the first tick, then at its rate
            out.extend(stream_messages(v, msg_id))
    return out


def heartbeat(v: VehicleHost):
    """HEARTBEAT: a PX4 or ArduPilot quadrotor (``flavour``); CRITICAL with the GCS lost in flight or the
    battery critical."""
    if v.gcs.lost and v.flying or v.battery.soc < BATTERY_CRITICAL:
        state = mavlink.MAV_STATE_CRITICAL
    else:
        state = mavlink.MAV_STATE_ACTIVE if v.armed else mavlink.MAV_STATE_STANDBY
    autopilot, base_mode, custom_mode = flavour.heartbeat_mode(v)
    return mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_QUADROTOR, autopilot, base_mode, custom_mode, state, 3)


def autopilot_version(v: VehicleHost):
    caps = (mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2 | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
            | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT | mavlink.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
            | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
            | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST)
    major, minor, patch = VERSION
    sw = (major << 24) | (minor << 16) | (patch << 8) | mavlink.FIRMWARE_VERSION_TYPE_DEV
    return mavlink.MAVLink_autopilot_version_message(caps, sw, 0, 0, 0, list(b"gustgrd\x00"), [0] * 8, [0] * 8,
                                                     0, 0, 0x6767000000000000 | v.sysid, [0] * 18)


def _pwm(v: VehicleHost, thrust_n: float) -> int:
    """The PWM (µs) a motor at this thrust shows on SERVO_OUTPUT_RAW: linear in thrust, 900 disarmed."""
    if not v.armed:
        return PWM_DISARMED
    f = thrust_n / v.t_max_n if math.isfinite(thrust_n) else 0.0
    return int(round(PWM_MIN + (PWM_MAX - PWM_MIN) * min(1.0, max(0.0, f))))


def stream_messages(v: VehicleHost, msg_id: int) -> list:
    """The message(s) of stream ``msg_id`` now (none when it has nothing to say, e.g. DEBUG_VECT when stock)."""
    m = v.measurement
    fc = v.fc
    tb = v.time_boot_ms
    if msg_id in (LOCAL_POSITION_NED, HOME_POSITION) and not v.ekf_ready:
        return []  # no EKF origin yet (as ArduPilot: local position and home come only once it is set)
    if msg_id == ATTITUDE:
        return [mavlink.MAVLink_attitude_message(tb, m.roll_rad, m.pitch_rad, m.yaw_rad, m.rate_p_rad_s,
                                                 m.rate_q_rad_s, m.rate_r_rad_s)]
    if msg_id == ATTITUDE_QUATERNION:
        q = euler_to_quat(m.roll_rad, m.pitch_rad, m.yaw_rad)
        return [mavlink.MAVLink_attitude_quaternion_message(tb, q[0], q[1], q[2], q[3], m.rate_p_rad_s,
                                                            m.rate_q_rad_s, m.rate_r_rad_s, [0.0] * 4)]
    if msg_id == DEBUG_VECT:
        if v.config.stock:
            return []
        us = v.time_usec
        e, d = fc.estimate if v.flying else (0.0, 0.0, 0.0), v.disturbance
        return [mavlink.MAVLink_debug_vect_message(b"GG_DHAT", us, e[0], e[1], e[2]),
                mavlink.MAVLink_debug_vect_message(b"GG_DTRUE", us, d[0], d[1], d[2])]
    if msg_id == ATTITUDE_TARGET:
        if v.flying:
            ref = fc.eta_ref
            err = fc.attitude.error_rad
            kp = fc.attitude.kp
            er = (kp[0] * err[0], kp[1] * err[1], kp[2] * err[2])  # Euler-rate reference
            sr, cr = math.sin(m.roll_rad), math.cos(m.roll_rad)
            sp, cp = math.sin(m.pitch_rad), math.cos(m.pitch_rad)
            p_ = er[0] - sp * er[2]
            q_ = cr * er[1] + sr * cp * er[2]
            r_ = -sr * er[1] + cr * cp * er[2]
            thrust = fc.thrust_n / (4.0 * v.t_max_n)
        else:
            ref = (m.roll_rad, m.pitch_rad, m.yaw_rad)
            p_ = q_ = r_ = 0.0
            thrust = sum(v.motor_cmd) / (4.0 * v.t_max_n)
        q = euler_to_quat(*ref)
        return [mavlink.MAVLink_attitude_target_message(tb, 0, list(q), p_, q_, r_, min(1.0, max(0.0, thrust)))]
    if msg_id == SERVO_OUTPUT_RAW:
        pw = [_pwm(v, x) for x in v.motor_cmd]
        return [mavlink.MAVLink_servo_output_raw_message(v.time_usec & 0xFFFFFFFF, 0, pw[0], pw[1], pw[2], pw[3],
                                                         0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0)]
    if msg_id == ACTUATOR_OUTPUT_STATUS:
        pw = [float(_pwm(v, x)) for x in v.motor_cmd]
        return [mavlink.MAVLink_actuator_output_status_message(v.time_usec, 0b1111, pw + [0.0] * 28)]
    if msg_id == LOCAL_POSITION_NED:
        return [mavlink.MAVLink_local_position_ned_message(tb, m.pos_n_m, m.pos_e_m, m.pos_d_m, m.vel_n_m_s,
                                                           m.vel_e_m_s, m.vel_d_m_s)]
    if msg_id == POSITION_TARGET_LOCAL_NED:
        sp = fc.setpoint
        if not v.flying or sp.mode != "position":
            return []
        p, vel = sp.position_ned_m, sp.velocity_ned_m_s
        return [mavlink.MAVLink_position_target_local_ned_message(tb, mavlink.MAV_FRAME_LOCAL_NED, 0b100111000000,
                                                                  p[0], p[1], p[2], vel[0], vel[1], vel[2], 0.0, 0.0, 0.0,
                                                                  sp.yaw_rad, 0.0)]
    if msg_id == GLOBAL_POSITION_INT:
        lat, lon = latlon_from_ne(m.pos_n_m, m.pos_e_m, v.config.home_lat_deg, v.config.home_lon_deg)
        alt = v.config.home_alt_amsl_m - m.pos_d_m
        hdg = int(round(math.degrees(m.yaw_rad) * 100.0)) % 36000
        return [mavlink.MAVLink_global_position_int_message(
            tb, int(round(lat * 1e7)), int(round(lon * 1e7)), int(round(alt * 1000.0)),
            int(round(-m.pos_d_m * 1000.0)), _cm_s(m.vel_n_m_s), _cm_s(m.vel_e_m_s),
            _cm_s(m.vel_d_m_s), hdg)]
    if msg_id == GPS_RAW_INT:
        lat, lon = latlon_from_ne(m.pos_n_m, m.pos_e_m, v.config.home_lat_deg, v.config.home_lon_deg)
        alt = v.config.home_alt_amsl_m - m.pos_d_m
        speed = math.hypot(m.vel_n_m_s, m.vel_e_m_s)
        cog = int(round(math.degrees(math.atan2(m.vel_e_m_s, m.vel_n_m_s)) * 100.0)) % 36000 if speed > 0.3 else 65535
        sc = v.sim.config.sensors
        return [mavlink.MAVLink_gps_raw_int_message(
            v.epoch_unix_us(), 3, int(round(lat * 1e7)), int(round(lon * 1e7)), int(round(alt * 1000.0)),
            80, 120, int(round(speed * 100.0)), cog, 14, int(round(alt * 1000.0)),
            int(sc.nav_horizontal_sigma_m * 1000), int(sc.nav_vertical_sigma_m * 1000),
            int(sc.nav_velocity_sigma_m_s * 1000), 0, 0)]
    if msg_id == VFR_HUD:
        speed = math.hypot(m.vel_n_m_s, m.vel_e_m_s)
        throttle = int(round(100.0 * sum(v.motor_cmd) / (4.0 * v.t_max_n))) if v.armed else 0
        return [mavlink.MAVLink_vfr_hud_message(speed, speed, int(round(math.degrees(m.yaw_rad))) % 360,
                                                max(0, min(100, throttle)),
                                                v.config.home_alt_amsl_m - m.pos_d_m, -m.vel_d_m_s)]
    if msg_id == SYS_STATUS:
        health = SENSORS_BITS | GEOFENCE_BIT
        prearm = PREARM_BIT if v.battery.soc >= BATTERY_CRITICAL else 0
        present = SENSORS_BITS | PREARM_BIT
        return [mavlink.MAVLink_sys_status_message(
            present, present, health | prearm, int(min(1000, v.cpu_load * 1000)),
            int(v.battery.voltage_v * 1000), int(v.battery.current_a * 100),
            int(round(v.battery.soc * 100)), 0, min(65535, v.io.rx_bad + v.rx_dropped),
            min(65535, v.overruns), min(65535, v.handler_errors), 0, 0, 0, 0, 0)]
    if msg_id == BATTERY_STATUS:
        cell = int(v.battery.voltage_v / BATTERY_CELLS * 1000)
        volts = [cell] * BATTERY_CELLS + [65535] * (10 - BATTERY_CELLS)
        rate_mah_s = v.battery.current_a / 3.6
        remaining_s = int((BATTERY_CAPACITY_MAH - v.battery.mah_used) / rate_mah_s) if rate_mah_s > 0 else 0
        soc = v.battery.soc
        charge = (mavlink.MAV_BATTERY_CHARGE_STATE_CRITICAL if soc < BATTERY_CRITICAL else
                  mavlink.MAV_BATTERY_CHARGE_STATE_LOW if soc < BATTERY_LOW else mavlink.MAV_BATTERY_CHARGE_STATE_OK)
        return [mavlink.MAVLink_battery_status_message(
            0, mavlink.MAV_BATTERY_FUNCTION_ALL, mavlink.MAV_BATTERY_TYPE_LIPO, 32767, volts,
            int(v.battery.current_a * 100), int(v.battery.mah_used),
            int(v.battery.mah_used * 3.6 * BATTERY_CELLS * 3.7 / 100.0), int(round(soc * 100)),
            remaining_s, charge, [0] * 4, 0, 0)]
    if msg_id == EXTENDED_SYS_STATE:
        if not v.flying:
            landed = mavlink.MAV_LANDED_STATE_ON_GROUND
        elif v.mode == px4.MODE_TAKEOFF:
            landed = mavlink.MAV_LANDED_STATE_TAKEOFF
        elif v.mode == px4.MODE_LAND or (v.mode == px4.MODE_RTL and v.rtl_phase == "descend"):
            landed = mavlink.MAV_LANDED_STATE_LANDING
        else:
            landed = mavlink.MAV_LANDED_STATE_IN_AIR
        return [mavlink.MAVLink_extended_sys_state_message(0, landed)]
    if msg_id == SYSTEM_TIME:
        return [mavlink.MAVLink_system_time_message(v.epoch_unix_us(), tb)]
    if msg_id == WIND_COV:
        return wind_cov(v)
    if msg_id == WIND:
        return [ardupilot_wind(v)]
    if msg_id == MISSION_CURRENT:
        return [v.mission.current_message(v)]
    if msg_id == HOME_POSITION:
        c = v.config
        return [mavlink.MAVLink_home_position_message(
            int(round(c.home_lat_deg * 1e7)), int(round(c.home_lon_deg * 1e7)), int(round(c.home_alt_amsl_m * 1000)),
            0.0, 0.0, 0.0, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, v.epoch_unix_us())]
    return []


def wind_cov(v: VehicleHost) -> list:
    """WIND_COV: the firmware's wind estimate (NED, the velocity of the air); NaN while it is not
    valid (on the ground, converging, manoeuvring hard, saturated). A stock vehicle sends none."""
    if v.config.stock:
        return []
    w = v.fc.wind_estimate()
    nan = float("nan")
    north, east = (w.north_m_s, w.east_m_s) if v.flying and w.valid else (nan, nan)
    alt = v.config.home_alt_amsl_m - v.measurement.pos_d_m
    return [mavlink.MAVLink_wind_cov_message(v.time_usec, north, east, nan, nan, nan, alt, 0.0, 0.0)]


def ardupilot_wind(v: VehicleHost):
    """WIND (ArduPilot): where the wind comes from (deg), its speed; a stock ArduCopter estimates none (a real
    one sent direction -180, speed 0 throughout a flight in a 6 m/s SITL wind), gustguard's is its firmware's."""
    w = None if v.config.stock else v.fc.wind_estimate()
    if w is None or not (v.flying and w.valid):
        return mavlink.MAVLink_wind_message(-180.0, 0.0, 0.0)
    return mavlink.MAVLink_wind_message(math.degrees(math.atan2(-w.east_m_s, -w.north_m_s)),
                                        math.hypot(w.north_m_s, w.east_m_s), 0.0)


def _cm_s(speed_m_s: float) -> int:
    return int(max(-32767, min(32767, round(speed_m_s * 100.0))))
