"""The live survey's commands of the built-in simulator's loop (app/live/flight.py ``SimFlightLoop``).

The loop flies the mission tick by tick with its hooks (app/survey/live_mission.py ``LiveMission``);
these methods start, abort and read it, each change made in the loop thread between ticks
(``self._call``).
"""
from __future__ import annotations

from app.survey.live_status import END_ACTIONS, MissionBusy, MissionPhoto, MissionStatus


class LiveSurveyCommands:
    """Mixed into SimFlightLoop: it provides ``_call``, ``vehicle``, ``_mission`` and ``_mission_ground``."""

    def start_mission(self, plan, end_action: str = "hold", config=None, without_photos: bool = False) -> MissionStatus:
        """Fly ``plan`` (a SurveyPlan) from where the vehicle holds now; ``config`` the
        ``SurveyConfig`` it was planned from (shutter lag, seed, pixel noise, check points;
        default: SurveyConfig's defaults). The flight's wind and gains stay the dashboard's.
        MissionBusy while one flies. ``without_photos`` is ignored: the simulated camera is always there."""
        from app.survey.live_mission import LiveMission
        from app.survey.config import SurveyConfig
        from app.survey.mission_ground import mission_ground
        if end_action not in END_ACTIONS:
            raise ValueError(f"end_action must be one of {', '.join(END_ACTIONS)}, got {end_action!r}")
        if self._mission is not None and self._mission.state == "flying":
            raise MissionBusy("a survey is being flown; abort it first")
        config = config or SurveyConfig()
        key = mission_ground_key(config, plan)
        if self._mission_ground is None or self._mission_ground[0] != key:  # the demo repeats its plan
            # outside the loop thread: ~0.7 s (use_mission_ground: built elsewhere)
            self._mission_ground = (key, *mission_ground(config, plan))
        _key, terrain, checks = self._mission_ground

        def apply() -> None:
            if self._mission is not None and self._mission.state == "flying":
                raise MissionBusy("a survey is being flown; abort it first")
            sp = self.vehicle.fc.setpoint  # from where it holds: no jump of the reference
            self._mission = LiveMission(config, plan, end_action, tuple(sp.position_ned_m), sp.yaw_rad,
                                        self.vehicle.dt_s, terrain, checks)
        self._call(apply)
        return self._mission.status()

    def use_mission_ground(self, config, plan, terrain, checks) -> None:
        """The terrain and check points of ``plan`` (planned from ``config``) built elsewhere (the
        server's costly-work process): start_mission with the same plan flies over them instead
        of building them in the caller's thread."""
        self._mission_ground = (mission_ground_key(config, plan), terrain, checks)

    def abort_mission(self) -> MissionStatus:
        """Hold where it is; a mission that is not flying is left as it is."""
        def apply() -> None:
            if self._mission is not None:
                self._mission.abort(self.vehicle)
        self._call(apply)
        return self.mission_status()

    def mission_photos(self, since_index: int = 0) -> list[MissionPhoto]:
        m = self._mission
        return [] if m is None else m.photos_since(since_index)

    def mission_status(self) -> MissionStatus:
        m = self._mission
        return MissionStatus() if m is None else m.status()

    def mission_detail(self) -> dict:
        """Beyond the status: the per-line summary, the quality report once done (None before),
        the mission time flown and the time the trajectory takes (approach, settle, lines with their
        run-ins, turns: the plan's ``flight_time_s`` from here)."""
        m = self._mission
        if m is None:
            return {"lines_summary": [], "report": None, "elapsed_s": None, "planned_time_s": None}
        return {"lines_summary": m.lines_summary(), "report": m.report() if m.state == "done" else None,
                "elapsed_s": m.elapsed_s(), "planned_time_s": m.planned_time_s}

    @property
    def live_mission(self):
        """The LiveMission flown last (None: never): its plan, track, photos, summary, report."""
        return self._mission


def mission_ground_key(config, plan) -> tuple:
    """What the terrain and check points of a plan depend on."""
    return (config.seed, config.check_points, plan.area, plan.footprint_across_m, plan.footprint_along_m)
