"""The live survey in the 3D view: plan, flown track, photo footprints as they are
taken, check points and terrain, each a layer the operator switches with a checkbox.

Under ``/mission`` in the viser scene:

* ``/mission/terrain`` — the survey's terrain mesh (the river basin the photos look at);
* ``/mission/plan`` — the planned lines (navy);
* ``/mission/check_points`` — where the report's DEM is checked (small white points, under the footprints);
* ``/mission/track`` — the TRUE flown track, cyan where compensation was on, orange where off
  (redrawn every ``TRACK_REDRAW_S``);
* ``/mission/footprints/ph_NNNN`` — one node per photo as it is taken: the image's outline on
  the terrain, coloured by the photo's tilt (green 0° → red ≥ ``TILT_RED_DEG``).

A new mission (a different ``LiveMission`` on the source) removes every node of the old one
first, and hides the batch survey's layer (``SurveyLayer``: its result belongs beside a hover,
not over a live flight). ``sync`` runs in the view's updater thread at the panel rate.
"""
from __future__ import annotations

import logging
import time

import numpy as np

from app.live.holder import SourceHolder
from app.view.frames import ned_to_viser

log = logging.getLogger(__name__)

TILT_RED_DEG = 10.0
TERRAIN_STRIDE = 5
TRACK_REDRAW_S = 1.0
TRACK_STRIDE = 20           # of the mission's 100 Hz samples: 5 Hz on screen
PLAN_RGB = (25, 45, 130)  # navy: reads on the sky, the ground and the terrain
COMP_ON_RGB = (60, 200, 255)
COMP_OFF_RGB = (255, 140, 30)
LAYERS = ("plan", "track", "footprints", "check points", "terrain")
LEGEND = ("**Live survey** — footprints by tilt: <span style='color:#14e614'>0°</span> → "
          "<span style='color:#e6e614'>5°</span> → <span style='color:#f01414'>≥ 10°</span>; "
          "track: <span style='color:#3cc8ff'>compensation on</span>, "
          "<span style='color:#ff8c1e'>off</span>")


def tilt_colours(tilt_deg: np.ndarray, full_deg: float = TILT_RED_DEG) -> np.ndarray:
    """Green (0) → yellow → red (≥ full), uint8 RGB per photo."""
    f = np.clip(np.nan_to_num(np.asarray(tilt_deg, dtype=float)) / full_deg, 0.0, 1.0)
    rgb = np.stack([np.clip(2.0 * f, 0, 1), np.clip(2.0 * (1.0 - f), 0, 1), np.zeros_like(f)], axis=-1) * 220 + 20
    return rgb.astype(np.uint8)


class MissionLayer:
    """The live survey's nodes in ``server``'s scene and its layer checkboxes (module docstring)."""

    def __init__(self, server, survey_layer=None, gui: bool = True) -> None:
        self.server = server
        self.survey_layer = survey_layer
        self.mission = None              # the LiveMission drawn
        self.nodes: dict[str, list] = {name: [] for name in LAYERS}
        self.footprints_drawn = 0        # photos whose footprint is in the scene
        self.terrain_floor_m = 0.0       # the lowest point of the survey's terrain (ENU z)
        self._photos_seen = 0
        self._track_at = 0.0
        self.visible = {name: True for name in LAYERS}
        self.checkboxes: dict[str, object] = {}
        self.gui_text = None
        if gui:
            with server.gui.add_folder("Live survey", order=4, expand_by_default=False):
                self.gui_text = server.gui.add_markdown("No live survey yet (the page's “Fly it live”, "
                                                        "or POST /api/mission).")
                for name in LAYERS:
                    box = server.gui.add_checkbox(f"Show {name}", initial_value=True,
                                                  hint=f"Show or hide the live survey's {name} in the 3D view")
                    box.on_update(lambda _e, n=name, b=box: self.set_visible(n, bool(b.value)))
                    self.checkboxes[name] = box

    # -- layers ----------------------------------------------------------------------
    def set_visible(self, layer: str, on: bool) -> None:
        if layer not in self.nodes:
            raise ValueError(f"unknown layer {layer!r}; one of {', '.join(LAYERS)}")
        self.visible[layer] = on
        for h in self.nodes[layer]:
            h.visible = on

    def _add(self, layer: str, handle) -> None:
        handle.visible = self.visible[layer]
        self.nodes[layer].append(handle)

    def clear(self) -> None:
        for handles in self.nodes.values():
            for h in handles:
                try:
                    h.remove()
                except Exception:  # already gone with its client/server
                    pass
        self.nodes = {name: [] for name in LAYERS}
        self.footprints_drawn = 0
        self._photos_seen = 0

    def extent_enu(self) -> tuple[np.ndarray, np.ndarray] | None:
        """(lo, hi) in viser's ENU of what the map view shows: the plan's lines and the flown
        trajectory's segments (run-ins, turns) widened by half a photo footprint (the photos'
        outlines), and the point the flight starts from and returns to; fixed for a mission, so
        the map is framed once.
        None before any mission."""
        m = self.mission
        if m is None:
            return None
        pts = [np.asarray(p, dtype=float) for line in m.plan.lines for p in line]
        pts.append(np.asarray(m.start_ned, dtype=float))
        for seg in getattr(getattr(m, "trajectory", None), "segments", ()):  # run-ins and turns past the lines
            start = np.asarray(seg.start_ned, dtype=float)
            pts += [start, start + seg.length_m * np.asarray(seg.unit_ned, dtype=float)]
        enu = ned_to_viser(np.array(pts))
        enu = enu[np.all(np.isfinite(enu), axis=1)]
        if not len(enu):
            return None
        pad = 0.5 * max(float(m.plan.footprint_across_m), float(m.plan.footprint_along_m))
        lo, hi = enu.min(axis=0), enu.max(axis=0)
        lo[:2] -= pad
        hi[:2] += pad
        lo[2] = min(lo[2], 0.0)  # down to the ground the footprints lie on
        return lo, hi

    @property
    def terrain_shown(self) -> bool:
        return bool(self.nodes["terrain"]) and self.visible["terrain"]

    def ground_z_m(self) -> float:
        """Where the scene's ground plane goes: just under the survey's terrain while it is shown
        (it would cut through it), else at 0."""
        return self.terrain_floor_m - 0.5 if self.terrain_shown else -0.05

    def node_names(self) -> dict[str, list[str]]:
        """The scene nodes per layer (tests: what the operator would see)."""
        return {k: [h.name for h in v] for k, v in self.nodes.items()}

    # -- drawing ------------------------------------------------------------------------
    def sync(self, source: SourceHolder) -> None:
        mission = source.live_mission  # the built-in simulator's (SIMULATED); None for another source
        if mission is None:
            return
        if mission is not self.mission:
            self._begin(mission)
        self._draw_new_photos()
        now = time.monotonic()
        if now - self._track_at >= TRACK_REDRAW_S:
            self._track_at = now
            self._draw_track()
        if self.gui_text is not None:
            st = mission.status()
            self.gui_text.content = (f"{LEGEND}\n\n{st.state}: line {st.line} of {st.lines}, "
                                     f"{st.photos_taken} of {st.photos_planned} photos")

    def _begin(self, mission) -> None:
        self.clear()
        self.mission = mission
        if self.survey_layer is not None:  # the batch result must not stay over the live flight
            for h in list(getattr(self.survey_layer, "_handles", ())):
                h.visible = False
        sc = self.server.scene
        v = ned_to_viser
        with self.server.atomic():
            if mission.terrain is not None:
                V, F = mission.terrain.mesh(stride=TERRAIN_STRIDE)
                self.terrain_floor_m = float(np.min(v(V)[:, 2]))
                self._add("terrain", sc.add_mesh_simple("/mission/terrain", v(V).astype(np.float32),
                                                        np.asarray(F, dtype=np.uint32), color=(110, 140, 100),
                                                        side="double", flat_shading=False))
            lines = np.array([[a, b] for a, b in mission.plan.lines], dtype=float)
            if lines.size:
                self._add("plan", sc.add_line_segments("/mission/plan", v(lines), colors=PLAN_RGB,
                                                       thickness=2.0, thickness_units="screen"))
            if mission.check_points is not None and len(mission.check_points):
                pts = v(np.asarray(mission.check_points, dtype=float)) + (0.0, 0.0, 0.1)
                self._add("check points", sc.add_point_cloud("/mission/check_points", pts.astype(np.float32),
                                                             (235, 235, 235), point_size=0.35, point_shape="circle",
                                                             point_shading="flat", precision="float32"))

    def _draw_new_photos(self) -> None:
        from app.survey.camera import footprint_corners
        m = self.mission
        photos = m.photos[self._photos_seen:]
        if not photos or m.terrain is None:
            return
        infos = m.mission_photos[self._photos_seen:self._photos_seen + len(photos)]
        cam = m.plan.camera
        sc = self.server.scene
        for ph, info in zip(photos, infos):
            self._photos_seen += 1
            c = footprint_corners(ph.true_pose, cam, m.terrain)
            if not np.all(np.isfinite(c)):
                continue
            segs = ned_to_viser(np.stack([c, np.roll(c, -1, axis=0)], axis=1)) + (0.0, 0.0, 0.2)
            col = tilt_colours(np.array([info.tilt_deg]))[0]
            self._add("footprints", sc.add_line_segments(f"/mission/footprints/ph_{info.index:04d}", segs,
                                                         colors=tuple(int(x) for x in col), thickness=1.5,
                                                         thickness_units="screen"))
            self.footprints_drawn += 1

    def _draw_track(self) -> None:
        rows = self.mission.track[::TRACK_STRIDE]
        if len(rows) < 2:
            return
        arr = np.array([r[1:4] for r in rows], dtype=float)
        comp = np.array([r[4] for r in rows], dtype=bool)
        p = ned_to_viser(arr)
        segs = np.stack([p[:-1], p[1:]], axis=1)
        col = np.where(comp[:-1, None], np.array(COMP_ON_RGB), np.array(COMP_OFF_RGB)).astype(np.uint8)
        self.nodes["track"] = []  # the same name: viser replaces the node (removing the old would flicker)
        self._add("track", self.server.scene.add_line_segments(
            "/mission/track", segs, colors=np.repeat(col[:, None, :], 2, axis=1), thickness=2.5,
            thickness_units="screen"))
