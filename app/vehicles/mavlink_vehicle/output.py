"""What the simulated vehicle sends, on its flight thread (``VehicleOutput``, a part of
``vehicle.MavlinkVehicle``): messages queued for the I/O thread (``queue_out``), held back while a
command runs so that its COMMAND_ACK goes first (``hold_output`` / ``release_output``), sent late on
purpose (``queue_late``: ``VehicleConfig.ack_delay_s``, a loaded machine's late ACKs), STATUSTEXTs
(split into 50-character chunks, repeats of one key at most every 5 s), and the vehicle's clocks the
messages carry (time since boot, Unix time).
"""
from __future__ import annotations

import collections
import time
from typing import Optional

from app.vehicles.mavlink_vehicle.statustext import StatusTexts


class VehicleOutput:
    """The vehicle's outgoing side; the vehicle provides ``io``, ``ticks``, ``dt_s``, ``epoch_unix`` and ``log``."""

    def _init_output(self) -> None:
        self._statustexts = StatusTexts()
        self._held_out: Optional[list] = None  # see hold_output
        self._late_out: collections.deque = collections.deque()  # (monotonic s due, messages): queue_late

    def _send_late(self, now: float) -> None:
        """Send what queue_late queued and is due by ``now`` (monotonic s)."""
        while self._late_out and self._late_out[0][0] <= now:
            self.queue_out(self._late_out.popleft()[1])

    def queue_out(self, msgs) -> None:
        if self._held_out is not None:
            self._held_out.extend(msgs)
        else:
            self.io.send_many(msgs)

    def queue_late(self, msgs, delay_s: float) -> None:
        """Send these messages ``delay_s`` from now (``VehicleConfig.ack_delay_s``: late COMMAND_ACKs)."""
        self._late_out.append((time.monotonic() + delay_s, list(msgs)))

    def hold_output(self) -> None:
        """Keep what queue_out is given until release_output() (a command's replies follow its COMMAND_ACK)."""
        self._held_out = []

    def release_output(self) -> list:
        held, self._held_out = self._held_out, None
        return held

    def statustext(self, text: str, severity: int, key: Optional[str] = None, force: bool = False) -> None:
        """STATUSTEXT (split into chunks of 50 characters); repeats of ``key`` at most every 5 s."""
        if not self._statustexts.allow(key or text, time.monotonic(), force):
            return
        self.log(text)
        self.queue_out(self._statustexts.messages(text, severity))

    @property
    def time_boot_ms(self) -> int:
        return int(round(self.ticks * self.dt_s * 1000.0))

    @property
    def time_usec(self) -> int:
        return int(round(self.ticks * self.dt_s * 1e6))

    def epoch_unix_us(self) -> int:
        """Unix time of this tick on the vehicle's clock (boot epoch + simulated time), µs."""
        return int(round((self.epoch_unix + self.ticks * self.dt_s) * 1e6))
