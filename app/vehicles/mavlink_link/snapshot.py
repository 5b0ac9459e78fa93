"""The ``Snapshot`` the dashboard reads on a MAVLink link, assembled on the I/O thread from
the vehicle's latest telemetry and the link state. ``Snapshot.link`` carries what only a
real link has (state, heartbeat age, loss, battery, GPS, ...)."""
from __future__ import annotations

from types import MappingProxyType
from typing import Optional

from app.live.snapshot import Snapshot, WindEstimateInfo, WindInfo
from app.vehicles import frames, modes
from app.vehicles.coordinates import euler_to_quat, ne_from_latlon
from app.vehicles.mavlink_common import mavlink
from app.vehicles.mavlink_signing import signing_status
from app.vehicles.mavlink_link.ground_estimator import GROUND_OBSERVER_GAINS
from app.vehicles.mavlink_link.ground_wind import MIN_INPUT_HZ
from app.vehicles.mavlink_link.link_budget import budget_text
from app.vehicles.mavlink_link.host import SourceHost
from app.vehicles.mavlink_link.telemetry import (ardupilot_wind_reading, attitude_ref_rad, motor_thrust_n,
                                                 wind_cov_reading)

ONBOARD_FRESH_S = 1.0  # GG_DHAT / GG_DTRUE older than this: the estimate is the ground-side one
GROUND_WIND_FRESH_S = 1.0  # no velocity sample into the ground-side wind estimate for this long: no reading
AUTOPILOTS = {mavlink.MAV_AUTOPILOT_PX4: "PX4", mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA: "ArduPilot",
              mavlink.MAV_AUTOPILOT_GENERIC: "generic"}
LANDED_STATES = {0: "undefined", 1: "on_ground", 2: "in_air", 3: "takeoff", 4: "landing"}  # MAV_LANDED_STATE


def make_snapshot(src: SourceHost, now: float) -> Snapshot:
    """The source's state at ``now`` (monotonic s) as the dashboard sees it."""
    msg, received_at = src.msg, src.msg_time
    hb = src.link.heartbeat
    att = msg.get("ATTITUDE")
    eta = (att.roll, att.pitch, att.yaw) if att is not None else (0.0, 0.0, 0.0)
    aq = msg.get("ATTITUDE_QUATERNION")
    if aq is not None and now - received_at["ATTITUDE_QUATERNION"] < 0.5:
        q = (aq.q1, aq.q2, aq.q3, aq.q4)
    else:
        q = euler_to_quat(*eta)
    ref = attitude_ref_rad(msg, received_at, now) or eta
    pos, vel = _position(src)
    pt = msg.get("POSITION_TARGET_LOCAL_NED")
    setpoint = (pt.x, pt.y, pt.z) if pt is not None and now - received_at["POSITION_TARGET_LOCAL_NED"] < 2.0 else pos
    onboard = src.dhat is not None and now - src.dhat_time < ONBOARD_FRESH_S
    estimate = src.dhat if onboard else src.ground_estimator.estimate
    disturbance = src.dtrue if src.dtrue is not None and now - src.dtrue_time < ONBOARD_FRESH_S else None
    thrust = motor_thrust_n(msg, received_at, now, src.ground_estimator.model.motor_thrust_max_n)
    armed = bool(hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED) if hb is not None else False
    kind = None if hb is None else modes.flavour(hb.autopilot)
    mode = "UNKNOWN" if hb is None else modes.mode_name(kind, hb.custom_mode)
    if src.gustguard_onboard:
        gains = dict(src.params.confirmed_gains(fill_defaults=False))
        compensation = bool(gains.get("comp_en", 0.0))
    else:
        gains = {k: src.ground_estimator.gains[k] for k in GROUND_OBSERVER_GAINS}
        compensation = False
    loss_pct, msgs_s, att_hz = src.packets.rates(now, src.link.connected_at, src.link.first_heartbeat_at)
    link = {
        "state": src.link.state,
        "connection": src.connection,
        "ever_connected": src.link.ever_connected,
        "heartbeat_age_s": None if src.link.heartbeat_at is None else now - src.link.heartbeat_at,
        "packet_loss_pct": loss_pct,
        "packets_received": src.packets.received,
        "packets_lost": src.packets.lost,
        "telemetry_msgs_per_s": msgs_s,
        "attitude_hz": att_hz,
        "system_id": None if src.link.target is None else src.link.target[0],
        "component_id": None if src.link.target is None else src.link.target[1],
        "autopilot": None if hb is None else AUTOPILOTS.get(hb.autopilot, str(hb.autopilot)),
        "vehicle_type": None if hb is None else ("quadrotor" if hb.type == mavlink.MAV_TYPE_QUADROTOR
                                                 else str(hb.type)),
        "system_status": None if hb is None else hb.system_status,
        "autopilot_kind": kind,  # "px4" | "ardupilot" | None: whose mode names and commands apply
        "frame": None if src.frame is None else src.frame.label,
        "frame_known": isinstance(src.frame, frames.FrameGeometry),
        "position_estimate": _position_fresh(msg, received_at, now),
        "home_known": src.home_from_vehicle or msg.get("GLOBAL_POSITION_INT") is not None,
        "gustguard_onboard": src.gustguard_onboard,
        "estimate_input": "onboard" if onboard else src.ground_estimator.input_model,
        "ground_estimate": src.ground_estimator.estimate,
        "lost_count": src.link.lost_count,
        "reconnect_count": src.link.reconnect_count,
        "vehicle_epoch_unix_s": src.epoch_unix_s,
        "battery": _battery(msg),
        "gps": _gps(msg),
        "landed_state": _landed_state(msg),
        "rx_bad": src.io.rx_bad,
        "signing": signing_status(src.io.signing_mav(), src.io.signing_key is not None),
        "link_kind": src.link_kind,
        "budget": budget_text(src.link_kind, src.requested_intervals_us, src.io.signing_key is not None)
        if src.requested_intervals_us else None,
        "radio": _radio(src, now),
    }
    return Snapshot(
        t_s=(att.time_boot_ms * 1e-3) if att is not None else 0.0,
        source=src.source,
        loop_hz=att_hz,
        paused=False,
        compensation=compensation,
        gains=gains,
        attitude_rad=eta,
        attitude_ref_rad=tuple(ref),
        q_wxyz=tuple(q),
        position_ned_m=pos,
        setpoint_ned_m=tuple(setpoint),
        true_position_ned_m=None,
        velocity_ned_m_s=vel,
        disturbance=disturbance,
        estimate=None if estimate is None else tuple(estimate),
        estimate_origin="onboard" if onboard else "ground",
        wind=WindInfo(),
        motor_thrust_n=() if thrust is None else thrust,
        armed=armed,
        mode=mode,
        alerts=tuple(src.alerts),
        link=MappingProxyType(link),
        position_compensation=bool(gains.get("comp_pos", 0.0)),
        mission=src.mission.status(pos),
        **_winds(src, now),
    )


def _radio(src: SourceHost, now: float) -> Optional[dict]:
    """The telemetry radio's own report (RADIO_STATUS: signal and noise, 0..254 as the radio gives them)."""
    r = src.radio_status
    if r is None or now - src.radio_status_time > 5.0:
        return None
    return {"rssi": r.rssi, "remrssi": r.remrssi, "noise": r.noise, "remnoise": r.remnoise, "txbuf_pct": r.txbuf,
            "rxerrors": r.rxerrors, "fixed": r.fixed}


def _winds(src: SourceHost, now: float) -> dict:
    """A gustguard vehicle's WIND_COV is our estimate (on board); for a stock vehicle ours is the
    server's (``ground_wind``, from its telemetry), and its WIND_COV (PX4) or WIND (ArduPilot) is the
    autopilot's own, shown beside ours."""
    cov = wind_cov_reading(src.msg, src.msg_time, now)
    own = ardupilot_wind_reading(src.msg, src.msg_time, now)
    ours = None
    if cov is not None and src.gustguard_onboard:
        ours = WindEstimateInfo(*cov, origin="onboard")
    elif cov is not None and own is None:
        own = cov
    if ours is None and src.gustguard_onboard is False and src.ground_wind.estimate is not None \
            and now - src.ground_wind_time < GROUND_WIND_FRESH_S:
        g = src.ground_wind.estimate
        cal = src.ground_wind.calibration  # the speed holds only once this airframe's drag is known
        gw = src.ground_wind
        text = cal.text if not gw.starved else (f"{cal.text}; input {gw.input_hz:.1f} Hz, below the "
                                                 f"{MIN_INPUT_HZ:g} Hz it needs: not valid")
        ours = WindEstimateInfo(g.speed_m_s, g.from_deg, g.valid and cal.calibrated and not gw.starved,
                                origin="ground", calibrated=cal.calibrated, bearing_valid=g.valid and not gw.starved,
                                calibration=text)
    return {"wind_estimate": ours, "vehicle_wind": None if own is None else WindEstimateInfo(*own, origin="vehicle")}


def _position(src: SourceHost):
    """(position NED m, velocity NED m/s): LOCAL_POSITION_NED, else GLOBAL_POSITION_INT about home
    (without a HOME_POSITION, home is where the first GLOBAL_POSITION_INT was)."""
    lp = src.msg.get("LOCAL_POSITION_NED")
    if lp is not None:
        return (lp.x, lp.y, lp.z), (lp.vx, lp.vy, lp.vz)
    gp = src.msg.get("GLOBAL_POSITION_INT")
    if gp is None:
        return (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
    lat, lon = gp.lat * 1e-7, gp.lon * 1e-7
    if src.home_latlon is None:
        src.home_latlon = (lat, lon, gp.alt * 1e-3 - gp.relative_alt * 1e-3)
    h_lat, h_lon, _ = src.home_latlon
    n, e = ne_from_latlon(lat, lon, h_lat, h_lon)
    return (n, e, -gp.relative_alt * 1e-3), (gp.vx * 0.01, gp.vy * 0.01, gp.vz * 0.01)


def _position_fresh(msgs: dict, received_at: dict, now: float) -> bool:
    """Whether the vehicle reports a position estimate (LOCAL_POSITION_NED within 2 s; ArduPilot starts
    it only once its EKF has an origin)."""
    return "LOCAL_POSITION_NED" in msgs and now - received_at["LOCAL_POSITION_NED"] < 2.0


def _battery(msgs: dict) -> Optional[dict]:
    b = msgs.get("BATTERY_STATUS")
    s = msgs.get("SYS_STATUS")
    if b is None and s is None:
        return None
    out = {}
    if s is not None:
        out["voltage_v"] = s.voltage_battery * 1e-3 if s.voltage_battery != 65535 else None
        out["current_a"] = s.current_battery * 1e-2 if s.current_battery >= 0 else None
        out["remaining_pct"] = s.battery_remaining if s.battery_remaining >= 0 else None
    if b is not None:
        out["remaining_pct"] = b.battery_remaining if b.battery_remaining >= 0 else out.get("remaining_pct")
        out["consumed_mah"] = b.current_consumed if b.current_consumed >= 0 else None
        out["time_remaining_s"] = getattr(b, "time_remaining", 0) or None
    return out


def _gps(msgs: dict) -> Optional[dict]:
    g = msgs.get("GPS_RAW_INT")
    gp = msgs.get("GLOBAL_POSITION_INT")
    if g is None and gp is None:
        return None
    out = {}
    if g is not None:
        out.update(fix_type=g.fix_type, satellites=g.satellites_visible if g.satellites_visible != 255 else None,
                   eph_m=g.eph * 0.01 if g.eph != 65535 else None, h_acc_m=(getattr(g, "h_acc", 0) or 0) * 1e-3 or None)
    if gp is not None:
        out.update(lat_deg=gp.lat * 1e-7, lon_deg=gp.lon * 1e-7, alt_amsl_m=gp.alt * 1e-3,
                   relative_alt_m=gp.relative_alt * 1e-3)
    return out


def _landed_state(msgs: dict) -> Optional[str]:
    e = msgs.get("EXTENDED_SYS_STATE")
    if e is None:
        return None
    return LANDED_STATES.get(e.landed_state, str(e.landed_state))
