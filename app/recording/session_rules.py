"""What a recorded session's events are made from: the session clock (the flight time made to increase
across a session's restarts) and the rules that turn two snapshots into ``alerts_cleared``, ``alert``
and ``gains_in_force`` events (the format is in ``app.recording.recorder``'s docstring). The replay
infers an older record's session time with the same clock.
"""
from __future__ import annotations

import math
from typing import Mapping

__all__ = ["SessionClock", "alerts_cleared", "new_alerts", "changed_gains", "EVENT_AHEAD_S"]

EVENT_AHEAD_S = 1.0  # an event's flight time this far past the latest recorded snapshot's is that far on


class SessionClock:
    """The session time: the flight time made to increase across the restarts of a session.

    Within one run of the flight (no reset) it is the flight time plus a constant offset, 0 in the
    first run: a session without a restart has ``session_t_s == t_s``. Where the flight time goes
    back (the simulator's reset, a vehicle's reboot, an ATTITUDE received out of order on a UDP
    link) the session time goes on from the last one by the new flight time — the time the
    restarted flight has run — but by no more than the last forward step of the flight time
    (one publish period): a restart costs no dead time in a replay, and a reordered or
    rebooted vehicle's clock is not a jump. The same rule infers the session time of an older
    record (``app/recording/replay.py``)."""

    def __init__(self) -> None:
        self.t_s: float | None = None  # the latest flight time
        self.session_t_s: float | None = None
        self.offset_s = 0.0  # session time − flight time, in the current run
        self.step_s = 0.0  # the latest forward step of the flight time
        self.restarts = 0

    def advance(self, t_s: float) -> tuple[float | None, bool]:
        """The session time of the next snapshot, of flight time ``t_s``, and whether the flight
        time went back there (a restart). A non-finite ``t_s`` leaves the clock as it is (and has
        the latest session time, None before any)."""
        if not math.isfinite(t_s):
            return self.session_t_s, False
        if self.t_s is None:
            self.t_s = self.session_t_s = t_s
            return t_s, False
        restarted = t_s < self.t_s
        if restarted:
            session = self.session_t_s + min(max(t_s, 0.0), self.step_s)
            self.offset_s = session - t_s
            self.restarts += 1
        else:
            if t_s > self.t_s:
                self.step_s = t_s - self.t_s
            session = self.offset_s + t_s
        self.t_s, self.session_t_s = t_s, session
        return session, restarted

    def event_time(self, t_s: object) -> float | None:
        """The session time of an event journalled now with flight time ``t_s`` (the flight time
        of the snapshot its caller read, which may be a snapshot or two away from the latest one
        recorded, on either side of a restart): the latest recorded snapshot's session time,
        plus how far ``t_s`` is past that snapshot's flight time, if it is (by at most
        ``EVENT_AHEAD_S``: a snapshot published but not yet recorded). None: no flight time."""
        if isinstance(t_s, bool) or not isinstance(t_s, (int, float)) or not math.isfinite(t_s):
            return None
        if self.t_s is None:
            return float(t_s)
        ahead = t_s - self.t_s
        return self.session_t_s + (ahead if 0.0 <= ahead <= EVENT_AHEAD_S else 0.0)


def _retains(prev: tuple[str, ...], cur: tuple[str, ...]) -> int:
    """How many of ``prev``'s last alerts ``cur`` begins with (0: none)."""
    for k in range(min(len(prev), len(cur)), 0, -1):
        if prev[-k:] == cur[:k]:
            return k
    return 0


def alerts_cleared(prev: tuple[str, ...], cur: tuple[str, ...]) -> bool:
    """The source's alert list was emptied between two snapshots (a reset): ``cur`` keeps none
    of ``prev``. (Indistinguishable, and equivalent for a reader of the list: every earlier alert
    pushed out by new ones at once.)"""
    return bool(prev) and cur != prev and _retains(prev, cur) == 0


def new_alerts(prev: tuple[str, ...], cur: tuple[str, ...]) -> tuple[str, ...]:
    """The alerts in ``cur`` that were not in ``prev``: sources keep their latest alerts in a
    bounded list (oldest dropped first, cleared on reset), so ``cur`` is some tail of ``prev``
    followed by the new ones. A repeated alert text is a new alert, not a duplicate."""
    if cur == prev:
        return ()
    return cur[_retains(prev, cur):]


def _same(a: object, b: object) -> bool:
    return a == b or (isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b))


def changed_gains(prev: Mapping[str, object], cur: Mapping[str, object]) -> tuple[dict, dict]:
    """``(old, new)``: the gains that differ between two snapshots, by name (None = not reported);
    both empty when nothing changed."""
    names = [k for k in cur if k not in prev or not _same(prev[k], cur[k])] + [k for k in prev if k not in cur]
    return {k: prev.get(k) for k in names}, {k: cur.get(k) for k in names}
