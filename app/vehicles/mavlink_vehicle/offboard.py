"""Offboard setpoints: SET_POSITION_TARGET_LOCAL_NED and SET_ATTITUDE_TARGET, checked and turned
into the setpoint guidance flies in OFFBOARD. One of

- ``("position", position NED m, velocity NED m/s, yaw rad)``
- ``("velocity", velocity NED m/s, yaw rad)``
- ``("attitude", (roll, pitch, yaw) rad, thrust 0..1)``

A setpoint the vehicle will not fly raises ``SetpointRefused`` with the reason and a key
(the vehicle says it in a STATUSTEXT, each key at most every 5 s). When the stream stops, the
offboard failsafe (``failsafe.py``) takes over.
"""
from __future__ import annotations

import math
from typing import TYPE_CHECKING

from app.vehicles.coordinates import quat_to_euler
from app.vehicles.mavlink_common import mavlink
from app.vehicles.mavlink_vehicle.config import ALTITUDE_LIMIT_M, POSITION_SETPOINT_LIMIT_M, finite

if TYPE_CHECKING:
    from sim.sensors import Measurement


class SetpointRefused(ValueError):
    def __init__(self, reason: str, key: str) -> None:
        super().__init__(reason)
        self.key = key


def position_setpoint(msg, measurement: Measurement, hold_yaw_rad: float) -> tuple:
    """SET_POSITION_TARGET_LOCAL_NED (LOCAL_NED, or LOCAL_OFFSET_NED from the vehicle's position);
    without a yaw, the held one."""
    mask = msg.type_mask
    use_pos = not mask & 0b111
    use_vel = not mask & 0b111000
    use_yaw = not mask & 1024
    frame = msg.coordinate_frame
    if frame not in (mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_LOCAL_OFFSET_NED):
        raise SetpointRefused(f"position setpoint refused: frame {frame} (use LOCAL_NED or LOCAL_OFFSET_NED)",
                              "spframe")
    if not (use_pos or use_vel):
        raise SetpointRefused("position setpoint refused: neither position nor velocity given", "spmask")
    pos = (msg.x, msg.y, msg.z)
    vel = (msg.vx, msg.vy, msg.vz) if use_vel else (0.0, 0.0, 0.0)
    yaw = msg.yaw if use_yaw else hold_yaw_rad
    if not finite(*(pos if use_pos else ()), *vel, yaw):
        raise SetpointRefused("position setpoint refused: non-finite value", "spnan")
    if use_pos and frame == mavlink.MAV_FRAME_LOCAL_OFFSET_NED:
        m = measurement
        pos = (m.pos_n_m + pos[0], m.pos_e_m + pos[1], m.pos_d_m + pos[2])
    if use_pos and not (abs(pos[0]) <= POSITION_SETPOINT_LIMIT_M and abs(pos[1]) <= POSITION_SETPOINT_LIMIT_M
                        and -ALTITUDE_LIMIT_M <= pos[2] <= 0.5):
        raise SetpointRefused("position setpoint refused: out of range (5 km, 0..500 m above home)", "sprange")
    if max(abs(v) for v in vel) > 20.0:
        raise SetpointRefused("position setpoint refused: velocity above 20 m/s", "spvel")
    if use_pos:
        return "position", tuple(float(x) for x in pos), tuple(float(v) for v in vel), float(yaw)
    return "velocity", tuple(float(v) for v in vel), float(yaw)


def attitude_setpoint(msg) -> tuple:
    """SET_ATTITUDE_TARGET with a quaternion (body-rate-only setpoints are refused); no thrust: 0.5."""
    mask = msg.type_mask
    if mask & 128:
        raise SetpointRefused("attitude setpoint refused: body-rate-only setpoints are not supported (send q)",
                              "atrates")
    q = tuple(msg.q)
    thrust = msg.thrust if not mask & 64 else 0.5
    if not finite(*q, thrust):
        raise SetpointRefused("attitude setpoint refused: non-finite value", "atnan")
    norm = math.sqrt(sum(x * x for x in q))
    if abs(norm - 1.0) > 0.1:
        raise SetpointRefused(f"attitude setpoint refused: quaternion norm {norm:.3f} (must be 1)", "atnorm")
    if not 0.0 <= thrust <= 1.0:
        raise SetpointRefused(f"attitude setpoint refused: thrust {thrust:g} outside 0..1", "atthr")
    eta = quat_to_euler(*(x / norm for x in q))
    return "attitude", eta, float(thrust)
