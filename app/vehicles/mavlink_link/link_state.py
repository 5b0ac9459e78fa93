"""Link-state tracking on the ground side: which vehicle the link follows, whether it still
hears it (``LinkState``), and how well (``PacketStats``).

States (see the package doc): ``lost`` → a vehicle heartbeat → ``reconnecting`` → synchronised
→ ``connected`` → no heartbeat for ``lost_after_s`` → ``lost``. All written by the I/O thread.
"""
from __future__ import annotations

import collections
from typing import Optional

STATS_WINDOW_S = 10.0  # packet loss over this long
RATE_WINDOW_S = 2.0  # message and ATTITUDE rates over this long


class LinkState:
    """The vehicle followed (system, component), its last HEARTBEAT, and the link's history (monotonic s)."""

    def __init__(self) -> None:
        self.state = "lost"
        self.ever_connected = False
        self.target: Optional[tuple[int, int]] = None
        self.heartbeat: Optional[object] = None
        self.heartbeat_at: Optional[float] = None
        self.first_heartbeat_at: Optional[float] = None  # of this link (since it was last lost)
        self.lost_count = 0
        self.reconnect_count = 0
        self.lost_at: Optional[float] = None
        self.connected_at: Optional[float] = None

    def follows(self, src: tuple[int, int]) -> bool:
        """Whether a vehicle heartbeat from ``src`` is this link's: any, while lost or before the first."""
        return self.target is None or src == self.target or self.state == "lost"

    def begin(self, src: tuple[int, int], now: float) -> None:
        """A heartbeat from ``src`` starts a new link: reconnecting until synchronised."""
        self.target = src
        self.state = "reconnecting"
        self.first_heartbeat_at = now

    def heard(self, heartbeat, now: float) -> None:
        self.heartbeat = heartbeat
        self.heartbeat_at = now

    def check_lost(self, now: float, lost_after_s: float) -> bool:
        """True when the link has just been lost (no heartbeat for ``lost_after_s``)."""
        if self.state in ("connected", "reconnecting") and self.heartbeat_at is not None \
                and now - self.heartbeat_at > lost_after_s:
            self.state = "lost"
            self.lost_count += 1
            self.lost_at = now
            return True
        return False

    def connected(self, now: float) -> Optional[float]:
        """Synchronised: the link is up. After a loss, how long it was down (s; NaN when unknown);
        None the first time."""
        self.state = "connected"
        self.connected_at = now
        down = None
        if self.ever_connected:
            self.reconnect_count += 1
            down = now - self.lost_at if self.lost_at is not None else float("nan")
        self.ever_connected = True
        return down


class PacketStats:
    """Packets from the followed vehicle's components: received, lost (gaps in each component's
    MAVLink sequence numbers), and per-batch counts for the windowed rates."""

    def __init__(self) -> None:
        self._seq: dict[tuple[int, int], int] = {}
        self._loss_window: collections.deque = collections.deque()  # (t, received, lost) per batch
        self._rate_window: collections.deque = collections.deque()  # (t, messages, attitude)
        self.received = 0
        self.lost = 0

    def restart_sequences(self) -> None:
        self._seq.clear()

    def packet(self, src: tuple[int, int], seq: int) -> int:
        """One packet; how many were lost before it."""
        lost = 0
        last = self._seq.get(src)
        if last is not None:
            gap = (seq - last - 1) & 0xFF
            if gap < 128:  # larger: reordered or duplicated, not lost
                lost = gap
        self._seq[src] = seq
        self.received += 1
        self.lost += lost
        return lost

    def add_batch(self, now: float, received: int, lost: int, attitude: int) -> None:
        self._loss_window.append((now, received, lost))
        self._rate_window.append((now, received, attitude))

    def rates(self, now: float, connected_at: Optional[float],
              first_heartbeat_at: Optional[float]) -> tuple[float, float, float]:
        """(packet loss %, messages/s, ATTITUDE/s) over the recent windows; the rates over the
        time since the link came up when that is shorter."""
        for w in (self._loss_window, self._rate_window):
            while w and now - w[0][0] > STATS_WINDOW_S:
                w.popleft()
        rec = sum(x[1] for x in self._loss_window)
        lost = sum(x[2] for x in self._loss_window)
        loss_pct = 100.0 * lost / (rec + lost) if rec + lost > 0 else 0.0
        recent = [x for x in self._rate_window if now - x[0] <= RATE_WINDOW_S]
        span = RATE_WINDOW_S
        if recent and connected_at is not None:
            span = max(0.2, min(RATE_WINDOW_S, now - max(connected_at, first_heartbeat_at or now) + 0.001))
        msgs_s = sum(x[1] for x in recent) / span
        att_hz = sum(x[2] for x in recent) / span
        return loss_pct, msgs_s, att_hz
