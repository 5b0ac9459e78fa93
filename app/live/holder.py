"""The dashboard's active flight source, and the journal of operator actions.

``SourceHolder`` is what the API, the stream and the 3D view talk to. It forwards to the live
source (simulator or MAVLink) or, while a recorded flight is replayed, to a read-only
``ReplaySource``; the live source keeps flying (and being recorded) meanwhile, and
``stop_replay`` switches back. Every change that goes through it is written to the journal
(the flight recorder's events) with who did it and the old → new value, whether it came from
the HTTP API or the viser panel. *Who* is taken from ``actor``, a context variable the caller
sets (``with acting_as("operator@10.0.0.7"):``); FastAPI copies it into its worker threads.

What the live source can do beyond ``FlightSource`` is resolved once, when it is installed here
(``live_capabilities``, app/live/capabilities.py); ``need`` hands a capability out or refuses with
the reason (a replay being shown refuses every live-only one: it is read-only).
"""
from __future__ import annotations

import contextlib
import contextvars
import dataclasses
import logging
import threading
from typing import Any, Callable, Iterator, Mapping, Optional

from app.control.params import Gains
from app.live.capabilities import MISSIONS, SIMULATED, Capabilities, Capability, T, refusal
from app.live.snapshot import Snapshot
from app.live.source import FlightSource, NotSupported, WindSettings
from app.survey.live_status import MissionPhoto, MissionStatus

log = logging.getLogger(__name__)
actor: contextvars.ContextVar[str] = contextvars.ContextVar("gustguard_actor", default="operator@local")

Journal = Callable[[str, str, Any, Any, Optional[float]], None]  # (who, what, old, new, t_s)


@contextlib.contextmanager
def acting_as(who: str) -> Iterator[None]:
    token = actor.set(who)
    try:
        yield
    finally:
        actor.reset(token)


def _wind_dict(snap: Snapshot) -> dict:
    w = snap.wind
    return {"model": w.model, "speed_m_s": w.speed_m_s, "gust_m_s": w.gust_m_s, "from_deg": w.from_deg}


class SourceHolder:
    """A FlightSource that forwards to the active source and journals every change."""

    def __init__(self, live: FlightSource, journal: Journal | None = None) -> None:
        self.live = live
        self.live_capabilities = Capabilities.of(live)  # resolved once, here
        self.replay = None  # a ReplaySource while one is shown
        self.replay_name: Optional[str] = None
        self.replay_load: Any = None  # the latest load of a recording to show (app/api/ops.py ReplayLoad), if any
        self._journal = journal
        self._lock = threading.Lock()

    # -- which source ------------------------------------------------------------
    @property
    def active(self) -> FlightSource:
        replay = self.replay
        return self.live if replay is None else replay

    @property
    def source(self) -> str:
        return self.active.source

    def need(self, cap: Capability[T], action: str, live_only: bool = True) -> T:
        """The live source as ``cap``'s Protocol; NotSupported with the reason when it lacks it or,
        for a ``live_only`` action, while a replay is shown."""
        if live_only and self.replay is not None:
            raise refusal(action, "replay")
        return self.live_capabilities.need(cap, action)

    def start_replay(self, replay, name: str) -> None:
        """Show ``replay`` (a started ReplaySource) instead of the live flight."""
        with self._lock:
            old = self.replay_name
            self.replay, self.replay_name = replay, name
        self.note("replay", old, {"name": name, "speed": replay.speed})

    def stop_replay(self) -> Optional[str]:
        with self._lock:
            old, replay = self.replay_name, self.replay
            self.replay, self.replay_name = None, None
        if replay is not None:
            replay.stop()
            self.note("replay", {"name": old}, None)
        return old

    def set_replay_speed(self, speed: float) -> float:
        replay = self.replay
        if replay is None:
            raise NotSupported("no replay is running")
        old = replay.speed
        replay.set_speed(speed)  # ValueError outside (0, MAX_SPEED]
        self.note("replay_speed", old, replay.speed)
        return replay.speed

    # -- the journal -------------------------------------------------------------------
    def note(self, what: str, old: Any = None, new: Any = None, who: Optional[str] = None) -> None:
        """One event: who (default: the current actor) changed what from old to new."""
        who = who or actor.get()
        t_s = self.live.snapshot().t_s
        log.info("%s: %s %r -> %r (t=%.2f s)", who, what, old, new, t_s)
        if self._journal is not None:
            try:
                self._journal(who, what, old, new, t_s)
            except Exception:  # the journal must never stop a command
                log.exception("could not journal %s", what)

    # -- FlightSource ------------------------------------------------------------
    def start(self) -> None:
        self.live.start()

    def stop(self) -> None:
        self.stop_replay()
        self.live.stop()

    def snapshot(self) -> Snapshot:
        return self.active.snapshot()

    def set_gains(self, changes: Mapping[str, object]) -> Gains:
        src = self.active
        before = src.snapshot().gains
        gains = src.set_gains(changes)
        names = [str(k) for k in changes]
        self.note("gains", {k: before.get(k) for k in names}, {k: gains.get(k) for k in names})
        return gains

    def set_compensation(self, enabled: bool) -> bool:
        src = self.active
        before = src.snapshot().compensation
        confirmed = src.set_compensation(enabled)
        self.note("compensation", bool(before), bool(confirmed))
        return confirmed

    def set_wind(self, wind: WindSettings) -> None:
        """The built-in simulator's wind (ValueError on bad values)."""
        sim = self.need(SIMULATED, "set the wind")
        before = _wind_dict(sim.snapshot())
        sim.set_wind(wind)
        self.note("wind", before, dataclasses.asdict(wind))

    def reset(self) -> None:
        src = self.active
        before = src.snapshot().t_s
        src.reset()
        self.note("reset", {"t_s": before}, {"t_s": 0.0} if src is self.live else {"replay": "restart"})

    def set_paused(self, paused: bool) -> None:
        src = self.active
        before = src.snapshot().paused
        src.set_paused(paused)
        self.note("pause" if src is self.live else "replay_pause", bool(before), bool(paused))

    def set_speedup(self, speedup: float) -> float:
        """The built-in simulator's pace (simulated seconds per real second; ValueError out of
        range); NotSupported for a source that flies in real time only (a MAVLink vehicle)."""
        sim = self.need(SIMULATED, "fly faster than real time", live_only=False)
        before = sim.snapshot().speedup
        now = sim.set_speedup(speedup)
        self.note("speedup", before, now)
        return now

    # -- the live survey (app/survey/live_status.py) ------------------------------------------
    def start_mission(self, plan, end_action: str = "hold", config=None, without_photos: bool = False) -> MissionStatus:
        """Start the live survey on the live source (MissionBusy while one is active); ``config``
        is the plan's SurveyConfig (the simulator flies from it), ``without_photos`` the operator's
        confirmation of a survey without a camera."""
        src = self.need(MISSIONS, "fly a survey")
        sim = self.live_capabilities.get(SIMULATED)
        before = self.mission_status().to_api()["state"]
        if sim is not None:
            status = sim.start_mission(plan, end_action, config, without_photos)
        else:
            status = src.start_mission(plan, end_action, without_photos)
        self.note("mission_start", {"state": before},
                  {"state": status.state, "lines": status.lines, "photos_planned": status.photos_planned,
                   "end_action": status.end_action})
        return status

    def abort_mission(self) -> MissionStatus:
        src = self.need(MISSIONS, "abort a survey")
        before = self.mission_status()
        status = src.abort_mission()
        self.note("mission_abort", before.to_api(), status.to_api())
        return status

    def mission_photos(self, since_index: int = 0) -> list[MissionPhoto]:
        src = self.live_capabilities.get(MISSIONS)
        return [] if src is None else src.mission_photos(since_index)

    def mission_status(self) -> MissionStatus:
        """The live source's mission now (idle for a source that flies none)."""
        src = self.live_capabilities.get(MISSIONS)
        return MissionStatus() if src is None else src.mission_status()

    def mission_detail(self) -> dict:
        """The simulated survey's per-line summary and quality report (empty for a vehicle, which flies
        its mission on board, and for a source that flies none)."""
        sim = self.live_capabilities.get(SIMULATED)
        return {"lines_summary": [], "report": None} if sim is None else sim.mission_detail()

    @property
    def live_mission(self):
        """The built-in simulator's LiveMission flown last (the 3D view draws its track and photos); None else."""
        sim = self.live_capabilities.get(SIMULATED)
        return None if sim is None else sim.live_mission
