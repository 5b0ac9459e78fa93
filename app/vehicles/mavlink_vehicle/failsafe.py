"""Failsafes on lost links, as PX4 has them; the vehicle checks them every 10 ms.

- GCS link: no ground-station HEARTBEAT for ``VehicleConfig.gcs_timeout_s``. In the air in
  POSCTL, OFFBOARD, AUTO.TAKEOFF or AUTO.LOITER the vehicle holds position (AUTO.LOITER);
  otherwise it only says so: a mission (AUTO.MISSION / AUTO) flies on, as PX4 with its default
  NAV_DLL_ACT = 0 and ArduCopter with FS_GCS_ENABLE = 0 (or 2, "continue the mission in AUTO").
  When heartbeats come back it says that too; the mode stays.
- Offboard: OFFBOARD without a setpoint for OFFBOARD_LOSS_S holds position (AUTO.LOITER in
  the air, POSCTL on the ground).
"""
from __future__ import annotations

import dataclasses
import time

from app.vehicles import px4_modes as px4
from app.vehicles.mavlink_vehicle import flavour
from app.vehicles.mavlink_vehicle.host import VehicleHost
from app.vehicles.mavlink_vehicle.statustext import SEV_CRITICAL, SEV_INFO, SEV_WARNING

OFFBOARD_LOSS_S = 1.0  # PX4 COM_OF_LOSS_T
HOLD_ON_GCS_LOSS = (px4.MODE_POSCTL, px4.MODE_OFFBOARD, px4.MODE_TAKEOFF, px4.MODE_LOITER)


@dataclasses.dataclass
class GcsLink:
    """The ground station as the vehicle hears it: ever, last HEARTBEAT (monotonic s), lost now."""

    seen: bool = False
    last_heartbeat_s: float = 0.0
    lost: bool = False


def gcs_heartbeat(v: VehicleHost, src_sys: int, src_comp: int) -> None:
    """A HEARTBEAT from a ground station (MAV_TYPE_GCS) arrived."""
    gcs = v.gcs
    gcs.last_heartbeat_s = time.monotonic()
    if gcs.lost:
        gcs.lost = False
        v.statustext(f"GCS link regained (mode stays {flavour.mode_label(v)})", SEV_INFO, force=True)
    if not gcs.seen:
        gcs.seen = True
        v.log(f"GCS {src_sys}:{src_comp} connected")


def check_link_losses(v: VehicleHost, now_s: float) -> None:
    """The GCS link and the offboard setpoint stream at ``now_s`` (monotonic)."""
    gcs = v.gcs
    if gcs.seen and not gcs.lost and now_s - gcs.last_heartbeat_s > v.config.gcs_timeout_s:
        gcs.lost = True
        if v.flying and v.mode in HOLD_ON_GCS_LOSS:
            v.set_mode(px4.MODE_LOITER, announce=False)
            v.statustext(f"GCS link lost: holding position ({flavour.mode_label(v)})", SEV_CRITICAL, key="gcslost",
                         force=True)
        elif v.flying and v.mode == px4.MODE_MISSION:
            v.statustext(f"GCS link lost: the mission continues ({flavour.mode_label(v)})", SEV_WARNING,
                         key="gcslost", force=True)
        else:
            v.statustext(f"GCS link lost (no heartbeat for {v.config.gcs_timeout_s:g} s)",
                         SEV_WARNING, key="gcslost", force=True)
    if v.mode == px4.MODE_OFFBOARD and now_s - v.offboard_last_s > OFFBOARD_LOSS_S:
        v.set_mode(px4.MODE_LOITER if v.flying else px4.MODE_POSCTL, announce=False)
        v.statustext("offboard setpoints lost: holding position", SEV_CRITICAL, key="oblost", force=True)
