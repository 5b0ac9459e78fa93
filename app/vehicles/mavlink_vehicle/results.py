"""MAV_RESULT codes the vehicle answers commands with (one place, for the command handlers and the
flavours' mode rules alike)."""
from __future__ import annotations

RESULT_ACCEPTED, RESULT_TEMP_REJECTED, RESULT_DENIED, RESULT_UNSUPPORTED, RESULT_FAILED = 0, 1, 2, 3, 4
