"""The dashboard loop's alert list: the vehicle's alert episodes as the operator reads them.

The controller reports faults as flags; the simulated vehicle's tick driver opens episodes by the
live rule (app/control/faults.py ``LIVE``: the same fault again within ``ALERT_EPISODE_S`` of
simulated time is the same episode, a fault that switched compensation off is always news).
``LiveAlerts`` takes the episodes each tick and keeps the latest ``KEPT`` lines, each stamped
with the simulated time its episode began; the loop's own alerts (a simulation error) join them.
"""
from __future__ import annotations

import collections

from app.control.faults import SWITCHED_OFF, Fault, FaultEvent, alert_text

KEPT = 20  # the replay keeps as many (app/recording/replay.py ALERTS_KEPT)


class LiveAlerts:
    def __init__(self) -> None:
        self.lines: collections.deque[str] = collections.deque(maxlen=KEPT)

    def add(self, episodes: list[FaultEvent]) -> Fault:
        """Take a tick's new episodes; what they switched off (Fault flags)."""
        off = Fault.NONE
        for e in episodes:
            self.lines.append(f"t={e.t_s:.2f} s: {alert_text(e)}")
            off |= e.flags & SWITCHED_OFF
        return off

    def add_text(self, t_s: float, text: str) -> None:
        """An alert of the loop's own (not a controller fault)."""
        self.lines.append(f"t={t_s:.2f} s: {text}")

    def clear(self) -> None:
        self.lines.clear()

    def snapshot(self) -> tuple[str, ...]:
        return tuple(self.lines)
