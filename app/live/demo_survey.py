"""``gustguard serve --demo-survey``: the dashboard shows a survey being flown, over and over.

A small survey (``DEMO_SURVEY``: 30 m up over 40 m × 20 m, 3 lines, ~2 min a round with the
flight out and back) is started on the live simulator as soon as it flies, with end action
``"return"``; ``PAUSE_S`` after one is done the next round starts. An operator's abort (or a
reset during a round) ends the demo: the operator has taken over. Journalled as
``demo@server``. The Docker image runs with it (Dockerfile CMD).
"""
from __future__ import annotations

import logging
import threading

from app.live.holder import acting_as
from app.live.source import SourceUnavailable

log = logging.getLogger(__name__)

DEMO_SURVEY = {"altitude_m": 30.0, "area_north_m": 40.0, "area_east_m": 20.0}
PAUSE_S = 5.0
POLL_S = 0.5


class DemoSurvey:
    """Repeats ``DEMO_SURVEY`` on ``holder`` (the app's SourceHolder) in a daemon thread."""

    def __init__(self, holder, settings: dict | None = None, pause_s: float = PAUSE_S) -> None:
        from app.survey.dashboard import config_from_mapping
        self.holder = holder
        self.config = config_from_mapping(dict(settings or DEMO_SURVEY))
        self.pause_s = pause_s
        self.rounds = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="gustguard-demo-survey", daemon=True)

    def start(self) -> "DemoSurvey":
        self._thread.start()
        return self

    def stop(self, timeout_s: float = 5.0) -> None:
        """Ends the demo and waits up to ``timeout_s`` for its thread: the server calls it before it stops
        the flight source, so no round is asked of a source that is gone."""
        self._stop.set()
        if self._thread.is_alive() and self._thread is not threading.current_thread():
            self._thread.join(timeout_s)

    def _run(self) -> None:
        while not self._stop.wait(POLL_S):  # until the loop flies
            if self.holder.live.snapshot().loop_hz > 0:
                break
        while not self._stop.is_set():
            try:
                state = self.holder.mission_status().state
            except (SourceUnavailable, TimeoutError) as exc:  # the flight process ended (or is ending with the server)
                if not self._stop.is_set():
                    log.info("demo survey: the source is unavailable (%s); trying again", exc)
                self._stop.wait(self.pause_s)
                continue
            if state == "aborted" and self.rounds:
                log.info("demo survey: aborted by the operator; the demo stops")
                return
            if state != "flying":
                if self.rounds and self._stop.wait(self.pause_s):
                    return
                try:
                    with acting_as("demo@server"):
                        self.holder.start_mission(self.config.plan(), "return", self.config)
                    self.rounds += 1
                except Exception as exc:  # a replay being shown, an operator's mission: try later
                    log.info("demo survey: not started (%s)", exc)
                    if self._stop.wait(self.pause_s):
                        return
            self._stop.wait(POLL_S)
