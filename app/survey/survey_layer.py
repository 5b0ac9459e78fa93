"""The survey's 3D layer on the dashboard's viser scene (``SurveyLayer``).

Under ``/survey``: the terrain mesh, the planned lines, and per run (``/survey/off``,
``/survey/on``) the flown path, the photo footprints coloured by tilt (green 0° → red ≥ 10°) and
the check points coloured by their 3-D error (green 0 → red ≥ 2 m); with the sfm pipeline also the
ADJUSTED tie-point cloud (``/survey/{run}/cloud``, coloured by height), shown with the run when the
"Point cloud" checkbox is on. A "Survey" GUI folder shows the numbers side by side and switches
between the runs. It draws the output of ``app.survey.survey_job.survey_job`` as
``app.survey.dashboard.SurveyService`` holds it.
"""
from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from .dashboard import SurveyService

__all__ = ["SurveyLayer"]

TILT_RED_DEG = 10.0
ERROR_RED_M = 2.0


def _ramp(x: np.ndarray, full: float) -> np.ndarray:
    """Green (0) -> yellow -> red (>= full), uint8 RGB per value; grey for NaN."""
    x = np.asarray(x, dtype=float)
    f = np.clip(np.nan_to_num(x, nan=0.0) / full, 0.0, 1.0)
    r = np.clip(2.0 * f, 0.0, 1.0)
    g = np.clip(2.0 * (1.0 - f), 0.0, 1.0)
    rgb = np.stack([r, g, np.zeros_like(f)], axis=-1) * 220.0 + 20.0
    rgb[~np.isfinite(x)] = (128, 128, 128)
    return rgb.astype(np.uint8)


class SurveyLayer:
    """The survey in a viser scene (see the module docstring)."""

    def __init__(self, server, gui: bool = True) -> None:
        from app.view.frames import ned_to_viser  # the view's one NED -> viser conversion
        self._to_viser = ned_to_viser
        self.server = server
        self._version = -1
        self._handles: list = []
        self._run_nodes: dict[str, list] = {"off": [], "on": []}
        self._cloud_nodes: dict = {}      # run -> the adjusted point cloud's handle (sfm runs)
        self.shown = "on"
        self.cloud_shown = True
        self.gui_text = None
        self.gui_show = None
        self.gui_cloud = None
        if gui:
            with server.gui.add_folder("Survey", order=5, expand_by_default=False):
                self.gui_text = server.gui.add_markdown("No survey flown yet (POST /api/survey or "
                                                        "`gustguard survey`).")
                self.gui_show = server.gui.add_dropdown("Show run", ("on", "off"), initial_value="on")
                self.gui_show.on_update(lambda _e: self.show_run(self.gui_show.value))
                self.gui_cloud = server.gui.add_checkbox("Point cloud", initial_value=True,
                                                         hint="the adjusted tie points (sfm), coloured by height")
                self.gui_cloud.on_update(lambda _e: self.show_cloud(self.gui_cloud.value))

    def sync(self, service: SurveyService) -> bool:
        """Redraw if the service has a newer result; True if it redrew."""
        if service.version == self._version:
            return False
        self._version = service.version
        out = service.output()
        if out is not None:
            self.draw(out)
        return True

    def clear(self) -> None:
        for h in self._handles:
            h.remove()
        self._handles = []
        self._run_nodes = {"off": [], "on": []}
        self._cloud_nodes = {}

    def draw(self, output: dict) -> None:
        """Draw a ``survey_job`` output."""
        sc = self.server.scene
        v = self._to_viser
        self.clear()
        with self.server.atomic():
            t = output["terrain"]
            self._handles.append(sc.add_mesh_simple("/survey/terrain", v(t["vertices_ned"]).astype(np.float32),
                                                    np.asarray(t["faces"], dtype=np.uint32), color=(120, 150, 110),
                                                    side="double", flat_shading=False))
            lines = np.array(output["preview"]["lines"], dtype=float)
            if lines.size:
                self._handles.append(sc.add_line_segments("/survey/plan", v(lines), colors=(255, 255, 255),
                                                          thickness=1.5, thickness_units="screen"))
            for mode, det in output["detail"].items():
                nodes = self._draw_run(mode, det)
                self._run_nodes[mode] = nodes
                self._handles.extend(nodes)
            for mode, cloud in output.get("clouds", {}).items():
                h = self._draw_cloud(mode, cloud)
                if h is not None:
                    self._cloud_nodes[mode] = h
                    self._handles.append(h)
        self.show_run(self.shown if self.shown in output["detail"] else next(iter(output["detail"]), "on"))
        if self.gui_text is not None:
            self.gui_text.content = self.summary_markdown(output["result"])

    def _draw_run(self, mode: str, det: dict) -> list:
        sc, v = self.server.scene, self._to_viser
        nodes = []
        rows = np.asarray(det["track"]["rows"], dtype=float)
        if len(rows) >= 2:
            p = v(rows[:, 1:4])
            segs = np.stack([p[:-1], p[1:]], axis=1)
            nodes.append(sc.add_line_segments(f"/survey/{mode}/path", segs, colors=(255, 230, 60),
                                              thickness=2.0, thickness_units="screen"))
        fps, tilts = [], []
        for ph in det["photos"]:
            c = np.array([[np.nan if x is None else x for x in corner] for corner in ph["footprint_ned"]])
            if not np.all(np.isfinite(c)):
                continue
            fps.append(np.stack([c, np.roll(c, -1, axis=0)], axis=1))   # 4 edges
            tilts.append(ph["tilt_deg"])
        if fps:
            segs = v(np.concatenate(fps)) + (0.0, 0.0, 0.2)              # just above the ground
            col = np.repeat(_ramp(np.array(tilts), TILT_RED_DEG), 4, axis=0)
            nodes.append(sc.add_line_segments(f"/survey/{mode}/footprints", segs,
                                              colors=np.repeat(col[:, None, :], 2, axis=1),
                                              thickness=1.0, thickness_units="screen"))
        cps = det["check_points"]
        if cps:
            pts = v(np.array([c["ned"] for c in cps], dtype=float)) + (0.0, 0.0, 0.5)
            err = np.array([np.nan if c["error_ned"] is None else float(np.linalg.norm(c["error_ned"]))
                            for c in cps])
            nodes.append(sc.add_point_cloud(f"/survey/{mode}/check_points", pts.astype(np.float32),
                                            _ramp(err, ERROR_RED_M), point_size=3.0, point_shape="circle",
                                            precision="float32"))
        return nodes

    def _draw_cloud(self, mode: str, cloud: dict):
        """The adjusted tie points of one run, coloured by height (blue low → red high)."""
        pts = np.asarray(cloud["points_ned"], dtype=float)
        if not len(pts):
            return None
        up = -pts[:, 2]
        lo, hi = np.percentile(up, [2, 98])
        f = np.clip((up - lo) / max(hi - lo, 1e-6), 0.0, 1.0)
        rgb = np.stack([f, 1.0 - np.abs(2.0 * f - 1.0), 1.0 - f], axis=1) * 215.0 + 40.0
        return self.server.scene.add_point_cloud(f"/survey/{mode}/cloud", self._to_viser(pts).astype(np.float32),
                                                 rgb.astype(np.uint8), point_size=1.2, point_shape="circle",
                                                 precision="float32")

    def show_run(self, mode: str) -> None:
        self.shown = mode
        for m, nodes in self._run_nodes.items():
            for h in nodes:
                h.visible = m == mode
        self.show_cloud(self.cloud_shown)

    def show_cloud(self, on: bool) -> None:
        """The adjusted point cloud of the shown run on or off (the GUI's "Point cloud")."""
        self.cloud_shown = bool(on)
        for m, h in self._cloud_nodes.items():
            h.visible = self.cloud_shown and m == self.shown

    @staticmethod
    def pipelines_markdown(pipelines: dict | None) -> list[str]:
        """Markdown lines: the vertical RMSE (off → on) and improvement of each pipeline."""
        if not pipelines:
            return []

        def v(x):
            return "—" if x is None or x.get("dem_vertical_rmse_m") is None else f"{x['dem_vertical_rmse_m']:.3f}"
        out = ["", "| pipeline | vertical RMSE off → on m | improvement |", "|---|---|---|"]
        for name in ("sfm", "direct"):
            p = pipelines.get(name) or {}
            if p.get("off") is None and p.get("on") is None:
                continue
            imp = p.get("improvement_pct")
            out.append(f"| {name} | {v(p.get('off'))} → {v(p.get('on'))} | "
                       f"{'—' if imp is None else format(imp, '+.1f') + ' %'} |")
        return out

    @staticmethod
    def summary_markdown(result: dict) -> str:
        pl = result["plan"]
        lines = [f"**Plan** {pl['photos']} photos, {pl['lines']} lines, GSD {pl['gsd_cm']:.2f} cm, "
                 f"{pl['flight_time_s'] / 60:.1f} min ({pl['flight_time_includes']})", "",
                 "| | DEM RMSE m | tilt RMS ° | blur p95 px | gaps |", "|---|---|---|---|---|"]

        def f(x, fmt):
            return "—" if x is None or (isinstance(x, float) and not math.isfinite(x)) else format(x, fmt)
        for r in result["runs"]:
            lines.append(f"| {'on' if r['compensation'] else 'off (PID)'} | {f(r['dem_rmse_m'], '.3f')} | "
                         f"{f(r['photo_tilt_rms_deg'], '.2f')} | {f(r['blur_px_p95'], '.2f')} | {r['gaps']} |")
        if result.get("improvement_pct") is not None:
            lines += ["", f"DEM improvement with compensation: **{result['improvement_pct']:+.1f} %**"]
        lines += SurveyLayer.pipelines_markdown(result.get("pipelines"))
        lines += ["", "footprints: green 0° → red ≥ 10° tilt; check points: green 0 → red ≥ 2 m error"]
        return "\n".join(lines)
