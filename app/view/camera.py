"""The 3D view's camera modes, per viser client (each tab has its own camera, notes/viser.md §3):

* ``follow`` (the default): the camera chases the aircraft. Entering it places the camera behind
  the direction of flight and above; from then on it keeps whatever offset the operator orbits
  or zooms to and moves with the aircraft, so the aircraft stays in the middle of the view;
* ``map``: top-down over the whole survey (plan, footprints, the way there and back), framed to
  that tab's field of view and aspect; set when chosen and again when the survey changes, the
  operator may pan and zoom meanwhile;
* ``free``: the camera stays where the operator puts it.

The view's updater thread calls ``CameraDirector.update`` (every camera write happens there);
``set_mode`` (a tab's dropdown, or POST /api/view/camera) only records the choice.
Frames: viser's world is ENU (x east, y north, z up), app/view/frames.py.
"""
from __future__ import annotations

import math
import threading

import numpy as np

MODES = ("follow", "map", "free")
DEFAULT_MODE = "follow"
FOLLOW_DISTANCE_M = 9.0  # from the aircraft when follow is entered
FOLLOW_ELEVATION_DEG = 30.0
FOLLOW_MIN_M, FOLLOW_MAX_M = 1.0, 2000.0  # an offset outside (a degenerate report): back to the default
MOVE_EPS_M = 0.02  # the aircraft moved less: the camera is not rewritten
MAP_MARGIN = 1.08  # the survey's extent × this fills the view
MAP_TILT = 0.02  # of the height, to the south: north is up on the screen, no degenerate straight-down look
MAP_MIN_HALF_M = 8.0
UP = np.array([0.0, 0.0, 1.0])


def chase_offset(velocity_enu, distance_m: float = FOLLOW_DISTANCE_M,
                 elevation_deg: float = FOLLOW_ELEVATION_DEG) -> np.ndarray:
    """Camera − aircraft (ENU) for a chase view: behind the horizontal direction of flight
    (from the south-west, looking north-east, when it hardly moves) and ``elevation_deg`` up."""
    v = np.asarray(velocity_enu, dtype=float)
    h = math.hypot(v[0], v[1]) if np.all(np.isfinite(v)) else 0.0
    back = -v[:2] / h if h > 0.5 else np.array([-math.sqrt(0.5), -math.sqrt(0.5)])
    el = math.radians(elevation_deg)
    return distance_m * np.array([math.cos(el) * back[0], math.cos(el) * back[1], math.sin(el)])


def map_pose(lo, hi, fov_rad: float, aspect: float) -> tuple[np.ndarray, np.ndarray]:
    """(position, look_at) of a camera looking down on the box ``lo``..``hi`` (ENU) so that its
    top face, the nearest to the camera and so the largest on screen, fits the view with a margin."""
    lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    centre = (lo + hi) / 2.0
    half_e = max((hi[0] - lo[0]) / 2.0, MAP_MIN_HALF_M) * MAP_MARGIN
    half_n = max((hi[1] - lo[1]) / 2.0, MAP_MIN_HALF_M) * MAP_MARGIN
    t = math.tan(min(max(fov_rad, 0.1), 3.0) / 2.0)
    aspect = aspect if math.isfinite(aspect) and aspect > 0.05 else 1.0
    # the tilt to the south moves the box's north edge up the screen a little: count it
    height = max(half_n * (1.0 + 2.0 * MAP_TILT) / t, half_e / (t * aspect))
    look_at = np.array([centre[0], centre[1], centre[2]])
    above = (hi[2] - centre[2]) + height
    position = look_at + np.array([0.0, -MAP_TILT * above, above])
    return position, look_at


def camera_reported(camera) -> bool:
    """The tab has sent its camera at least once (before that viser's handle refuses reads)."""
    try:
        camera.update_timestamp
    except AssertionError:
        return False
    return True


class CameraDirector:
    """Each client's camera mode, and the camera writes that mode asks for."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._modes: dict[int, str] = {}
        self._pending: set[int] = set()  # entered a mode: place the camera afresh
        self._map_key: dict[int, tuple] = {}  # the extent each map-mode client was framed to

    def mode(self, client_id: int) -> str:
        with self._lock:
            return self._modes.get(client_id, DEFAULT_MODE)

    def set_mode(self, client_id: int, mode: str) -> str:
        if mode not in MODES:
            raise ValueError(f"camera mode must be one of {', '.join(MODES)}, got {mode!r}")
        with self._lock:
            self._modes[client_id] = mode
            self._pending.add(client_id)
            self._map_key.pop(client_id, None)
        return mode

    def forget(self, client_id: int) -> None:
        with self._lock:
            self._modes.pop(client_id, None)
            self._pending.discard(client_id)
            self._map_key.pop(client_id, None)

    def update(self, clients: dict, aircraft_enu, velocity_enu, extent) -> None:
        """Move the camera of every follow client with the aircraft, frame every map client on
        ``extent`` = (lo, hi) ENU. ``clients``: viser's {client id: ClientHandle}."""
        p = np.asarray(aircraft_enu, dtype=float)
        if not np.all(np.isfinite(p)):
            return
        for cid, client in clients.items():
            cam = client.camera
            if not camera_reported(cam):
                continue
            with self._lock:
                mode = self._modes.get(cid, DEFAULT_MODE)
                fresh = cid in self._pending
                self._pending.discard(cid)
            if mode == "follow":
                self._follow(client, p, velocity_enu, fresh)
            elif mode == "map" and extent is not None:
                key = tuple(np.round(np.concatenate([extent[0], extent[1]]), 1))
                with self._lock:
                    if not fresh and self._map_key.get(cid) == key:
                        continue
                    self._map_key[cid] = key
                position, look_at = map_pose(extent[0], extent[1], cam.fov, cam.aspect)
                with client.atomic():
                    cam.up_direction = UP
                    cam.position = position
                    cam.look_at = look_at

    @staticmethod
    def _follow(client, p: np.ndarray, velocity_enu, fresh: bool) -> None:
        cam = client.camera
        offset = np.asarray(cam.position, dtype=float) - np.asarray(cam.look_at, dtype=float)
        d = float(np.linalg.norm(offset))
        if fresh or not (FOLLOW_MIN_M <= d <= FOLLOW_MAX_M) or not np.all(np.isfinite(offset)):
            offset = chase_offset(velocity_enu)
        elif float(np.linalg.norm(np.asarray(cam.look_at, dtype=float) - p)) < MOVE_EPS_M:
            return
        with client.atomic():
            if fresh:
                cam.up_direction = UP
            cam.position = p + offset  # viser moves look_at with it: the orientation is kept
            cam.look_at = p  # (a no-op unless the offset was replaced)
