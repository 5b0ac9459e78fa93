"""The 3D view's frame conversion (NED/FRD → viser Z-up) and the observer-arrow direction."""
from __future__ import annotations

import math

import numpy as np
import pytest

from app.live.flight import LoopConfig, SimFlightLoop
from app.view.frames import attitude_to_viser, body_to_ned, ned_to_viser
from app.view.scene import disturbance_push_frd
from app.view.units import from_bearing_deg
from sim.wind import WindConfig


def quat_from_euler_zyx(roll, pitch, yaw):
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy)


def rotate(q, v):
    w, x, y, z = q
    u = np.array([x, y, z])
    v = np.asarray(v, float)
    return v + 2 * np.cross(u, np.cross(u, v) + w * v)


def test_ned_maps_to_east_north_up():
    assert np.allclose(ned_to_viser((1.0, 0.0, 0.0)), (0.0, 1.0, 0.0))  # north → +y
    assert np.allclose(ned_to_viser((0.0, 1.0, 0.0)), (1.0, 0.0, 0.0))  # east → +x
    assert np.allclose(ned_to_viser((0.0, 0.0, -10.0)), (0.0, 0.0, 10.0))  # 10 m up → z = 10
    pts = np.array([[[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]]])
    assert ned_to_viser(pts).shape == (1, 2, 3)


@pytest.mark.parametrize("euler_deg", [(0, 0, 0), (10, -20, 30), (-35, 5, 170), (0, 0, -90)])
def test_attitude_and_vectors_use_the_same_conversion(euler_deg):
    q = quat_from_euler_zyx(*np.radians(euler_deg))
    qv = attitude_to_viser(q)
    assert math.isclose(sum(c * c for c in qv), 1.0, rel_tol=1e-12)
    for axis in np.eye(3):  # a body axis drawn by viser = the same axis rotated to NED, then converted
        assert np.allclose(rotate(qv, axis), ned_to_viser(body_to_ned(q, axis)), atol=1e-12)


def test_level_nose_north_points_the_front_rotor_north():
    qv = attitude_to_viser((1.0, 0.0, 0.0, 0.0))
    assert np.allclose(rotate(qv, (1, 0, 0)), (0, 1, 0))  # FRD front → viser north
    assert np.allclose(rotate(qv, (0, 0, 1)), (0, 0, -1))  # FRD down → viser down


def test_observer_arrow_points_where_the_wind_blows():
    """Steady 6 m/s wind from the east: the observer's push arrow points west (as if from ~090°)."""
    loop = SimFlightLoop(LoopConfig(wind=WindConfig(model="constant", speed_m_s=6.0, gust_m_s=0.0, from_deg=90.0)))
    bearings = []
    for k in range(6000):
        loop.vehicle.tick()
        if k > 3000 and k % 100 == 0:
            snap = loop._make_snapshot(0.0)
            push = body_to_ned(snap.q_wxyz, disturbance_push_frd(snap.estimate[0], snap.estimate[1]))
            bearings.append(from_bearing_deg(push[0], push[1]))
    assert all(abs(b - 90.0) < 15.0 for b in bearings), bearings


def test_the_panel_says_which_gains_a_replayed_record_lacks():
    from app.control.params import default_gains
    from app.live.snapshot import Snapshot
    from app.view.panel import ControlPanel

    partial = ControlPanel._status_text(Snapshot(source="replay", gains={"comp_en": 1.0, "obs_h": 22.0}))
    missing = partial.split("):")[1].replace(",", " ").split()
    assert "not in this record" in partial and "obs_c" in missing and "obs_h" not in missing
    assert "not in this record" not in ControlPanel._status_text(Snapshot(source="replay", gains=default_gains()))
    assert "not in this record" not in ControlPanel._status_text(Snapshot(source="mavlink", gains={}))  # live: as before


def test_wind_estimate_arrow_lies_along_the_true_wind_arrow():
    """Steady 8 m/s wind from 300°: after the observer settles, the wind-estimate arrow points where
    the true-wind arrow does (within 10°) and is as long (within 10 %), both at the same scale."""
    from app.view.scene import VIEW_DEFAULT_M, WIND_FULL_M_S, scaled_arrow, wind_estimate_arrow_ned

    loop = SimFlightLoop(LoopConfig(rate_hz=500.0, wind=WindConfig(model="constant", speed_m_s=8.0, gust_m_s=0.0,
                                                                   from_deg=300.0)))
    for _ in range(8000):  # 16 s
        loop.vehicle.tick()
    snap = loop._make_snapshot(0.0)
    assert snap.wind_estimate.valid and snap.to_api()["wind_estimate"]["origin"] == "onboard"
    tail, head = wind_estimate_arrow_ned(snap.true_position_ned_m, snap.wind_estimate.speed_m_s,
                                         snap.wind_estimate.from_deg)
    arrow = head - tail
    w = np.asarray(snap.wind.true_ned_m_s, dtype=float)
    t_tail, t_head = scaled_arrow(tail, w, float(np.linalg.norm(w)), WIND_FULL_M_S, VIEW_DEFAULT_M)
    true = (t_head - t_tail)[:2]
    assert abs(np.linalg.norm(arrow[:2]) / np.linalg.norm(true) - 1.0) < 0.1
    angle = math.degrees(math.acos(np.dot(arrow[:2], true) / (np.linalg.norm(arrow[:2]) * np.linalg.norm(true))))
    assert angle < 10.0 and arrow[2] == 0.0
