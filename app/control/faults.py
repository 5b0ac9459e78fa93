"""The flight controller's faults as flags, the one rule that makes them alert episodes, and their text.

The controller (``FlightController.update``) reports each tick's faults as ``Fault`` flags: the
compiled tick's (kernels/layout.py ``F_*``) plus ``OSCILLATION`` on the tick the oscillation monitor
fires (app/control/oscillation.py). Whoever flies it (the tick driver of a simulated vehicle, the
dashboard's loop, the MAVLink vehicle, a compiled loop's fault record) feeds those flags with the
time into an ``AlertLog``; the log opens an alert episode by the one rule of ``EpisodeRule`` and
keeps the episodes as ``FaultEvent`` (flags, not text). ``alert_text`` makes the operator's line
of an episode, where it is shown or stored (the snapshot, the recorder, ``fly --json``).

The rule, for each kind of fault on a tick (sensor, attitude divergence, position divergence,
oscillation): the tick continues that kind's episode when the kind was last seen less than the
rule's window for it ago, no sensor or divergence episode of another kind absent from this tick
opened since, and the tick switched no compensation off; otherwise it opens a new episode. A tick that switched compensation off is
always news (the operator may have turned it back on during the fault).
"""
from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field

from app.control.kernels import layout as L
from app.control.kernels import tick as KT
from app.control.oscillation import alert_text as oscillation_text


class Fault(enum.IntFlag):
    """One tick's faults (the compiled tick's ``F_*`` bits, and the oscillation monitor's)."""

    NONE = 0
    SENSOR = L.F_SENSOR  # implausible measurement: baseline control on the last good one
    ATTITUDE_DIVERGED = L.F_ATT_DIVERGED
    POSITION_DIVERGED = L.F_POS_DIVERGED
    ATT_COMP_OFF = L.F_ATT_COMP_OFF  # the attitude compensation switched off by a sensor / attitude fault
    POS_COMP_OFF = L.F_POS_COMP_OFF  # the position compensation switched off by a sensor / attitude fault
    POS_COMP_OFF_TRANS = L.F_POS_COMP_OFF_TRANS  # ... by the translational divergence
    OSCILLATION = 64  # a sustained attitude oscillation began (OscillationMonitor)


assert not Fault.OSCILLATION & (L.F_SENSOR | L.F_ATT_DIVERGED | L.F_POS_DIVERGED | L.F_ATT_COMP_OFF
                                | L.F_POS_COMP_OFF | L.F_POS_COMP_OFF_TRANS), "OSCILLATION must be a bit of its own"

SWITCHED_OFF = Fault.ATT_COMP_OFF | Fault.POS_COMP_OFF | Fault.POS_COMP_OFF_TRANS
#: the kinds an episode is of, in the order a tick's alerts are listed
KINDS = (Fault.SENSOR, Fault.ATTITUDE_DIVERGED, Fault.POSITION_DIVERGED, Fault.OSCILLATION)
KIND_MASK = Fault.SENSOR | Fault.ATTITUDE_DIVERGED | Fault.POSITION_DIVERGED | Fault.OSCILLATION


@dataclass(frozen=True)
class FaultEvent:
    """An alert episode as it opened: its kind with the tick's other flags (what was switched off),
    the time (s) of the tick, and the oscillation's RMS (deg) for an oscillation."""

    flags: Fault
    t_s: float = 0.0
    rms_deg: float = 0.0

    @property
    def kind(self) -> Fault:
        return self.flags & KIND_MASK


@dataclass(frozen=True)
class EpisodeRule:
    """How long (s) after a kind was last seen it still continues the same episode (see the module
    docstring). ``LIVE`` for an operator's alerts; ``RECORD`` for a recorded flight's, as the compiled
    loops log them (``hover_loop.log_faults``: a bad-data episode lasts until another fault is
    alerted, every divergence and every oscillation onset is an alert)."""

    sensor_s: float
    diverged_s: float
    oscillation_s: float = 0.0

    def window_s(self, kind: Fault) -> float:
        if kind == Fault.SENSOR:
            return self.sensor_s
        return self.oscillation_s if kind == Fault.OSCILLATION else self.diverged_s


#: the same fault again within this (simulated) time is the same episode: one alert
ALERT_EPISODE_S = 1.0
LIVE = EpisodeRule(sensor_s=ALERT_EPISODE_S, diverged_s=ALERT_EPISODE_S)
RECORD = EpisodeRule(sensor_s=math.inf, diverged_s=0.0)
_NOTHING: list = []  # never appended to


@dataclass
class AlertLog:
    """The alert episodes of one flight by ``rule``: ``feed`` each tick's flags; ``episodes`` holds
    every episode opened (``take`` hands over and forgets those opened since the last take)."""

    rule: EpisodeRule = RECORD
    episodes: list[FaultEvent] = field(default_factory=list)
    _last_seen: dict = field(default_factory=dict)  # kind -> time last seen, while its episode may go on

    def feed(self, flags: int, t_s: float, rms_deg: float = 0.0) -> list[FaultEvent]:
        """The episodes this tick opens (also appended to ``episodes``)."""
        flags = Fault(flags)
        opened = []
        news = bool(flags & SWITCHED_OFF)
        for kind in KINDS:
            if not flags & kind:
                continue
            last = self._last_seen.get(kind)
            if news or last is None or not t_s - last < self.rule.window_s(kind):
                other = flags & ~KIND_MASK if kind != Fault.OSCILLATION else Fault.NONE
                opened.append(FaultEvent(kind | other, t_s, rms_deg if kind == Fault.OSCILLATION else 0.0))
                if kind != Fault.OSCILLATION:  # an estimator's or sensor's fault opened: the others' are over
                    self._last_seen = {k: v for k, v in self._last_seen.items() if flags & k}
            self._last_seen[kind] = t_s
        self.episodes.extend(opened)
        return opened

    def take(self) -> list[FaultEvent]:
        if not self.episodes:  # the usual tick: nothing new, nothing allocated
            return _NOTHING
        out, self.episodes = self.episodes, []
        return out

    def texts(self) -> list[str]:
        return [alert_text(e) for e in self.episodes]

    def clear(self) -> None:
        self.episodes = []
        self._last_seen = {}


SENSOR_FAULT = "sensor value non-finite or out of range"
ATTITUDE_DIVERGED = (f"observer diverged (|δ̂| ≥ {KT.ESTIMATE_LIMIT_RAD_S2:g} rad/s² or non-finite); "
                     "estimator reset")
POSITION_DIVERGED = (f"translational observer diverged (|δ̂_p| ≥ {KT.POS_ESTIMATE_LIMIT_M_S2:g} m/s² "
                     "or non-finite); estimator reset")
ATT_OFF = "; compensation off (PID baseline)"
POS_OFF = "; position compensation off (position PID)"


def alert_text(event: FaultEvent) -> str:
    """The operator's line for an alert episode."""
    f = event.flags
    if f & Fault.SENSOR:
        return SENSOR_FAULT + (ATT_OFF if f & Fault.ATT_COMP_OFF else "") + (POS_OFF if f & Fault.POS_COMP_OFF else "")
    if f & Fault.ATTITUDE_DIVERGED:
        return ATTITUDE_DIVERGED + (ATT_OFF if f & Fault.ATT_COMP_OFF else "") + (POS_OFF if f & Fault.POS_COMP_OFF else "")
    if f & Fault.POSITION_DIVERGED:
        return POSITION_DIVERGED + (POS_OFF if f & Fault.POS_COMP_OFF_TRANS else "")
    if f & Fault.OSCILLATION:
        return oscillation_text(event.rms_deg)
    raise ValueError(f"no fault in flags {int(f)}")


def record_events(log: AlertLog, events, dt_s: float, t0_s: float = 0.0) -> None:
    """Feed a compiled loop's fault record (rows of (tick, flags), ``hover_loop.log_faults``) into ``log``."""
    for k, flags in events:
        log.feed(int(flags), t0_s + int(k) * dt_s)
