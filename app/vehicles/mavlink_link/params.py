"""Parameters over the link: the vehicle's GG_* parameters as it last reported them
(PARAM_VALUE), PARAM_SET retried until the vehicle confirms it, and the gains that makes.

The I/O thread records every PARAM_VALUE (``VehicleParams.received``); callers read and
wait under the source's condition variable.
"""
from __future__ import annotations

import struct
import threading
import time
from types import MappingProxyType
from typing import Callable, Optional

from app.control.params import SPEC_BY_MAVLINK_ID, Gains, ParamSpec, default_gains
from app.vehicles.mavlink_common import mavlink
from app.vehicles.mavlink_link.replies import Replies
from app.vehicles.mavlink_link.telemetry import mavlink_text

PARAM_TIMEOUT_S = 2.0
PARAM_RETRY_S = 0.6


def f32(x: float) -> float:
    """``x`` as the float32 a MAVLink parameter carries."""
    return struct.unpack("<f", struct.pack("<f", float(x)))[0]


def tidy(x: float) -> float:
    """A float32 parameter as the decimal it was set to (0.0020000000949949026 -> 0.002)."""
    short = float(f"{x:.7g}")
    return short if f32(short) == f32(x) else float(x)


def decode_param_value(msg, autopilot: Optional[int]) -> Optional[tuple[str, ParamSpec, float]]:
    """PARAM_VALUE → (MAVLink id, spec, value); None for a parameter that is not ours."""
    pid = mavlink_text(msg.param_id)
    spec = SPEC_BY_MAVLINK_ID.get(pid)
    if spec is None:
        return None
    value = float(msg.param_value)
    if autopilot == mavlink.MAV_AUTOPILOT_PX4 and msg.param_type in (mavlink.MAV_PARAM_TYPE_INT32,
                                                                     mavlink.MAV_PARAM_TYPE_UINT32):
        value = float(struct.unpack("<i", struct.pack("<f", value))[0])  # PX4 bytewise int encoding
    return pid, spec, value


class NotConfirmed(Exception):
    def __init__(self, missing: list[str]) -> None:
        super().__init__(", ".join(missing))
        self.missing = missing


class VehicleParams:
    """``reported``: MAVLink id → the value the vehicle last reported (since the link began)."""

    def __init__(self, cond: threading.Condition) -> None:
        self._cond = cond
        self.reported: dict[str, float] = {}
        self._confirmations = Replies(cond)

    def clear(self) -> None:
        with self._cond:
            self.reported = {}

    def received(self, pid: str, value: float) -> None:
        """(I/O thread) A PARAM_VALUE of ours."""
        with self._cond:
            self.reported[pid] = value
            self._confirmations.resolve(pid, value)

    def confirmed_gains(self, fill_defaults: bool) -> Gains:
        """The gains the vehicle reported (by gain name), on top of the defaults if ``fill_defaults``."""
        with self._cond:
            params = dict(self.reported)
        out = dict(default_gains()) if fill_defaults else {}
        for pid, value in params.items():
            spec = SPEC_BY_MAVLINK_ID.get(pid)
            if spec is not None:
                out[spec.name] = tidy(value)
        return MappingProxyType(out)

    def set_and_wait(self, wanted: dict[str, float], timeout_s: float,
                     send: Callable[[dict[str, float]], None], keep_trying: Callable[[], bool]) -> dict[str, float]:
        """``send`` PARAM_SET for the ``wanted`` values (MAVLink id → value) the vehicle has not
        confirmed yet, again every PARAM_RETRY_S, until it has confirmed them all; the values it
        confirmed. NotConfirmed after ``timeout_s``, or once ``keep_trying()`` is false."""
        waiters = {pid: self._confirmations.expect(pid) for pid in wanted}
        try:
            t_end = time.monotonic() + timeout_s
            while True:
                send({pid: wanted[pid] for pid, w in waiters.items() if not w.done})
                if self._confirmations.wait(waiters.values(), min(PARAM_RETRY_S, max(0.0, t_end - time.monotonic()))):
                    return {pid: w.value for pid, w in waiters.items()}
                if time.monotonic() >= t_end or not keep_trying():
                    raise NotConfirmed([pid for pid, w in waiters.items() if not w.done])
        finally:
            for pid, w in waiters.items():
                self._confirmations.forget(pid, w)
