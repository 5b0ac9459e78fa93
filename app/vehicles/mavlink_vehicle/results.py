"""MAV_RESULT codes the vehicle answers commands with (one place, for the command handlers and the
flavours' mode rules alike)."""
from __future__ import annotations

from app.vehicles.mavlink_common import mavlink

RESULT_ACCEPTED, RESULT_TEMP_REJECTED = mavlink.MAV_RESULT_ACCEPTED, mavlink.MAV_RESULT_TEMPORARILY_REJECTED
RESULT_DENIED, RESULT_UNSUPPORTED, RESULT_FAILED = mavlink.MAV_RESULT_DENIED, mavlink.MAV_RESULT_UNSUPPORTED, mavlink.MAV_RESULT_FAILED
