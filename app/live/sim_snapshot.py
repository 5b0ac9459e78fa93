"""The Snapshot of the built-in simulator's loop (app/live/flight.py ``SimFlightLoop``): its vehicle,
wind, gains, alerts, mission and pace, or before it flies what is known already."""
from __future__ import annotations

from app.live.snapshot import Snapshot, WindEstimateInfo, WindInfo


def flight_snapshot(loop, loop_hz: float) -> Snapshot:
    """The picture of the flight now (in the loop thread, or with the loop stopped)."""
    v = loop.vehicle
    fc, sim, m = v.fc, v.sim, v.measurement
    w = loop._wind
    west = fc.wind_estimate()
    return Snapshot(
        t_s=sim.t_s,
        source=loop.source,
        loop_hz=loop_hz,
        paused=loop._paused,
        compensation=fc.compensation,
        compensation_settling=fc.compensation_settling,
        gains=dict(fc.gains),
        attitude_rad=(m.roll_rad, m.pitch_rad, m.yaw_rad),
        attitude_ref_rad=tuple(fc.eta_ref),
        q_wxyz=tuple(float(x) for x in sim.state[6:10]),
        position_ned_m=(m.pos_n_m, m.pos_e_m, m.pos_d_m),
        setpoint_ned_m=fc.setpoint.position_ned_m,
        true_position_ned_m=tuple(float(x) for x in sim.state[0:3]),
        velocity_ned_m_s=(m.vel_n_m_s, m.vel_e_m_s, m.vel_d_m_s),
        disturbance=v.true_disturbance() if sim.t_s > 0 else (0.0, 0.0, 0.0),
        estimate=tuple(fc.estimate),
        estimate_origin="onboard",
        wind=WindInfo(model=w.model, speed_m_s=w.speed_m_s, gust_m_s=w.gust_m_s, from_deg=w.from_deg,
                      true_ned_m_s=tuple(sim.wind_ned_m_s)),
        motor_thrust_n=tuple(float(x) for x in sim.motor_thrust_n),
        armed=True,
        mode="POSITION",
        alerts=loop._alerts.snapshot(),
        link=None,
        position_compensation=fc.position_compensation,
        wind_estimate=WindEstimateInfo(speed_m_s=west.speed_m_s, from_deg=west.from_deg, valid=west.valid),
        mission=None if loop._mission is None else loop._mission.status(),
        speedup=loop._speedup,
        achieved_speedup=loop._ticks_per_real_s() / loop.config.rate_hz if loop_hz > 0 else 0.0,
        real_time_s=loop._real_s,
    )


def starting_snapshot(loop, reason: str) -> Snapshot:
    """What is known before the vehicle flies: the settings, the hold point, why it waits."""
    alt = loop.config.hover_altitude_m
    w = loop._wind
    g = loop.gains
    return Snapshot(source=loop.source, gains=dict(g), compensation=bool(g["comp_en"]),
                    position_compensation=bool(g.get("comp_pos", 0.0)),
                    position_ned_m=(0.0, 0.0, -alt), setpoint_ned_m=(0.0, 0.0, -alt),
                    true_position_ned_m=(0.0, 0.0, -alt),
                    wind=WindInfo(model=w.model, speed_m_s=w.speed_m_s, gust_m_s=w.gust_m_s, from_deg=w.from_deg),
                    mode="STARTING", status="starting", starting_reason=reason, speedup=loop._speedup)
