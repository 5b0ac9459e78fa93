"""The server's copy of the live survey flown in the flight process (app/live/loop_child.py): what the 3D
view's mission layer (app/view/mission_layer.py) reads of a ``LiveMission`` — its plan, start, trajectory,
terrain and check points, the photos and the track so far, its status — kept up to date by the
stream's messages (``MissionCursor`` there). The per-line summary and the quality report are asked
of the flight process itself (``mission_detail``)."""
from __future__ import annotations

from app.survey.live_mission import TRACK_KEEP
from app.survey.live_status import MissionStatus


class MissionMirror:
    """One mission as the server sees it; ``status()`` is the last snapshot's."""

    def __init__(self, new: dict, terrain=None, check_points=None) -> None:
        self.plan = new["plan"]
        self.config = new["config"]
        self.end_action = new["end_action"]
        self.start_ned = tuple(new["start_ned"])
        self.trajectory = new["trajectory"]
        self.planned_time_s = new["planned_time_s"]
        self.terrain, self.check_points = terrain, check_points
        self.photos: list = []
        self.mission_photos: list = []
        self.track: list = []
        self._status = MissionStatus(state="flying", lines=self.plan.line_count,
                                     photos_planned=self.plan.photo_count, end_action=self.end_action)

    def update(self, msg: dict) -> None:
        """A stream message's mission part (from the stream's reader thread)."""
        if "photos" in msg:
            photos, infos = msg["photos"]
            self.photos.extend(photos)
            self.mission_photos.extend(infos)
        if msg.get("track_reset"):
            self.track = list(msg.get("track", ()))
        elif "track" in msg:
            self.track.extend(msg["track"])
            if len(self.track) > TRACK_KEEP:  # as the flight process thins its own
                self.track = self.track[::2]

    def set_status(self, status: MissionStatus) -> None:
        self._status = status

    def status(self) -> MissionStatus:
        return self._status

    @property
    def state(self) -> str:
        return self._status.state

    def photos_since(self, since_index: int = 0):
        return list(self.mission_photos[max(0, int(since_index)):])
