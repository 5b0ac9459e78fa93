"""The survey on the dashboard: a background job, an HTTP router and a viser layer.

Nothing here is wired in by itself; the dashboard needs two hooks (its files are not ours):

* ``app/server.py`` ``create_app``:  ``app.include_router(survey_router(SurveyService()))``
  (and ``service.close()`` in the lifespan's shutdown);
* ``app/view/dashboard.py`` ``DashboardView.start``:  ``self.survey = SurveyLayer(server)``
  and, at the panel rate, ``self.survey.sync(service)`` (it redraws only when a new result
  arrived).

The job
-------
A survey flies ~1000 simulated seconds per run; in the dashboard's process it would hold the
GIL for tens of seconds and starve the real-time flight loop.  ``SurveyService`` therefore
runs it in ONE spawned worker process (the two runs of ``"both"`` one after the other, so it
takes one core and leaves the other to the loop).  One job at a time: a second start while
one runs is refused (``SurveyBusy`` → HTTP 409).

HTTP (prefix ``/api/survey``)
----------------------------
* ``POST /api/survey/plan``  body: ``SurveyConfig`` fields (SI, fractions) → the plan
  summary, its lines and trigger points (instant; nothing is flown).  Unknown fields or
  invalid values → 422 with the reason.
* ``POST /api/survey``  same body → 202 and the job status; 409 while a job runs.
* ``GET /api/survey``  → ``{"state": "idle"|"running"|"done"|"failed", "elapsed_s", "config",
  "error", "result"}``; ``result`` is the ``gustguard survey --json`` dict once done.
* ``GET /api/survey/detail/{on|off}``  → the run's path, photo footprints with their quality
  numbers and the check-point errors (``run.run_detail``); 404 until that run exists.
* ``GET /api/survey/checkpoints.png?run=on|off``  → a PNG of that run's check-point errors,
  one map per pipeline (``checkpoint_plot``; rendered once, in the worker); 404 until a job
  has finished with that run.

Both pipelines
--------------
The job flies with the config's pipeline (sfm by default) and, on the same flights, also
reports direct georeferencing (every run computes it: ``run.SurveyRun.dem``), so the card can
show them side by side: ``result["pipelines"]`` is ``{"sfm"|"direct": {"off": numbers | None,
"on": numbers | None, "improvement_pct", "improvement_relative_pct"}}`` with ``numbers`` =
``dem_vertical_rmse_m``, ``dem_horizontal_rmse_m``, ``dem_relative_vertical_rmse_m``,
``dem_vertical_bias_m``, ``dem_rmse_m`` (``pipeline_numbers``); the sfm entry's runs are None
when the job flew ``pipeline="direct"``.

The 3D layer
------------
Under ``/survey`` in the viser scene: the terrain mesh, the planned lines, and per run
(``/survey/off``, ``/survey/on``) the flown path, the photo footprints coloured by tilt
(green 0° → red ≥ 10°) and the check points coloured by their 3-D error (green 0 → red
≥ 2 m); with the sfm pipeline also the ADJUSTED tie-point cloud (``/survey/{run}/cloud``,
where the bundle adjustment put the points, coloured by height), shown with the run when the
"Point cloud" checkbox is on.  A "Survey" GUI folder shows the numbers side by side and
switches between the runs.
"""
from __future__ import annotations

import dataclasses
import gc
import math
import os
import threading
import time
import typing
from typing import Any, Literal

import numpy as np
from pydantic import ConfigDict, create_model

from .config import SurveyConfig
from .fly import direct_relative_rmse
from .run import fly_runs, improvement_pct, plan_summary, run_detail, summarize

__all__ = ["SurveyBusy", "SurveyService", "survey_router", "SurveyLayer", "survey_job", "plan_preview",
           "config_from_mapping", "pipeline_numbers", "compare_pipelines", "adjusted_cloud"]

TILT_RED_DEG = 10.0
ERROR_RED_M = 2.0
TERRAIN_STRIDE = 5
TRACK_STRIDE = 5          # 10 Hz track -> 2 Hz path for display
SURVEY_WORKER_NICE = 10
CLOUD_MAX_POINTS = 50_000  # adjusted tie points drawn per run (the default survey has ~8000)


class SurveyBusy(RuntimeError):
    """A survey job is already running."""


def config_from_mapping(fields: dict[str, Any]) -> SurveyConfig:
    """A ``SurveyConfig`` from a JSON object; unknown names and bad values raise ValueError."""
    if not isinstance(fields, dict):
        raise ValueError(f"expected a JSON object of survey settings, got {type(fields).__name__}")
    known = {f.name for f in dataclasses.fields(SurveyConfig)} - {"parallel"}
    unknown = sorted(set(fields) - known)
    if unknown:
        raise ValueError(f"unknown survey setting(s): {', '.join(unknown)} (known: {', '.join(sorted(known))})")
    return SurveyConfig(**fields, parallel=False)


def _settings_model():
    """The request body of the survey routes: SurveyConfig's fields, types and defaults (so the
    OpenAPI document shows them); unknown fields, and a bool or string for a number, are refused. The ranges are checked by
    SurveyConfig itself (one copy of them), which the routes turn into 422s."""
    hints = typing.get_type_hints(SurveyConfig)
    fields = {f.name: (hints[f.name], f.default) for f in dataclasses.fields(SurveyConfig) if f.name != "parallel"}
    return create_model("SurveySettings", __config__=ConfigDict(extra="forbid", strict=True), **fields)


SurveySettings = _settings_model()


def plan_preview(config: SurveyConfig) -> dict:
    from .advice import load_dem_evidence, processing_advice

    plan = config.plan()
    return {"plan": plan_summary(plan, config),
            # which processing the measured evidence supports for this GNSS and mount (app/survey/advice.py)
            "advice": processing_advice(config.nav_sigma_m, config.mount, load_dem_evidence()),
            "lines": [[list(a), list(b)] for a, b in plan.lines],
            "triggers": [{"index": t.index, "line": t.line_index, "ned": list(t.position_ned)}
                         for t in plan.triggers]}


def plan_preview_json(config: SurveyConfig) -> bytes:
    """``plan_preview`` as the JSON bytes of the HTTP answer (built and encoded in one go, in a
    worker process: a 20 000-photo preview is ~0.2 s of CPU)."""
    import json
    return json.dumps(plan_preview(config), allow_nan=False, separators=(",", ":")).encode("utf-8")


PIPELINE_NUMBERS = ("dem_vertical_rmse_m", "dem_horizontal_rmse_m", "dem_relative_vertical_rmse_m",
                    "dem_vertical_bias_m", "dem_rmse_m")


def pipeline_numbers(run, checks: np.ndarray) -> dict[str, dict | None]:
    """One flown run's DEM numbers per pipeline: ``sfm`` from its structure-from-motion
    assessment (None when it was not assessed that way), ``direct`` from the direct
    georeferencing every run computes (None without photos)."""
    sfm = None if run.sfm is None else {k: run.sfm.fields.get(k) for k in PIPELINE_NUMBERS}
    d = run.dem
    direct = None if d is None else {
        "dem_vertical_rmse_m": d.vertical_rmse_m, "dem_horizontal_rmse_m": d.horizontal_rmse_m,
        "dem_relative_vertical_rmse_m": direct_relative_rmse(d, checks), "dem_vertical_bias_m": d.vertical_bias_m,
        "dem_rmse_m": d.rmse_m}
    return {"sfm": sfm, "direct": direct}


def compare_pipelines(runs, checks: np.ndarray) -> dict:
    """``result["pipelines"]`` (module docstring): per pipeline the off/on numbers and the improvements."""
    per = {("on" if r.compensation else "off"): pipeline_numbers(r, checks) for r in runs}
    out = {}
    for name in ("sfm", "direct"):
        off, on = (per.get(m, {}).get(name) for m in ("off", "on"))
        out[name] = {"off": off, "on": on,
                     "improvement_pct": improvement_pct(off and off["dem_vertical_rmse_m"],
                                                        on and on["dem_vertical_rmse_m"]),
                     "improvement_relative_pct": improvement_pct(off and off["dem_relative_vertical_rmse_m"],
                                                                 on and on["dem_relative_vertical_rmse_m"])}
    return out


def adjusted_cloud(run, max_points: int = CLOUD_MAX_POINTS) -> dict | None:
    """The run's adjusted tie points (NED, float32) and their vertical error (m, up positive:
    adjusted − true height), evenly thinned to ``max_points``; None without an sfm assessment."""
    if run.sfm is None:
        return None
    adj = run.sfm.sfm
    ok = np.asarray(adj.point_valid, dtype=bool) & np.all(np.isfinite(adj.points_ned), axis=1)
    est, true = np.asarray(adj.points_ned)[ok], np.asarray(run.sfm.ties.points_ned)[ok]
    step = max(1, math.ceil(len(est) / max_points))
    est, true = est[::step], true[::step]
    return {"points_ned": est.astype(np.float32), "vertical_error_m": (true[:, 2] - est[:, 2]).astype(np.float32)}


def _checkpoint_pngs(config: SurveyConfig, runs, checks: np.ndarray) -> dict[str, bytes]:
    from .checkpoint_plot import checkpoint_errors, render_checkpoints_png
    out = {}
    for r in runs:
        mode = "on" if r.compensation else "off"
        label = "compensation on (DHGO)" if r.compensation else "compensation off (PID)"
        out[mode] = render_checkpoints_png(checkpoint_errors(r, checks),
                                           f"check-point errors, {label}, {len(checks)} check points, seed {config.seed}")
    return out


def survey_job(config: SurveyConfig) -> dict:
    """What the worker process computes: the JSON result plus per-run detail, the terrain mesh,
    the check-point pictures (PNG bytes per run) and the adjusted point clouds."""
    config = dataclasses.replace(config, parallel=False)
    wall0 = time.perf_counter()
    plan, terrain, checks, runs = fly_runs(config)
    result = summarize(config, plan, runs)
    result["pipelines"] = compare_pipelines(runs, checks)
    from .advice import load_dem_evidence, processing_advice

    result["advice"] = processing_advice(config.nav_sigma_m, config.mount, load_dem_evidence())
    result["wall_seconds"] = time.perf_counter() - wall0
    detail = {("on" if r.compensation else "off"): run_detail(r, plan, terrain, TRACK_STRIDE) for r in runs}
    V, F = terrain.mesh(stride=TERRAIN_STRIDE)
    clouds = {("on" if r.compensation else "off"): adjusted_cloud(r) for r in runs}
    return {"result": result, "detail": detail, "preview": plan_preview(config),
            "terrain": {"vertices_ned": V, "faces": F},
            "checkpoints_png": _checkpoint_pngs(config, runs, checks),
            "clouds": {m: c for m, c in clouds.items() if c is not None}}


class SurveyService:
    """One survey job at a time in a spawned worker process (see the module docstring).

    The worker belongs to a ``multiprocessing`` pool so that ``close()`` can stop a survey in
    flight (the server must not linger, or leave the worker behind, for the minutes a big survey
    takes); a worker whose server died without closing it (SIGKILL) exits by itself."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._pool = None
        self._job = None          # multiprocessing.pool.AsyncResult of the running/last job
        self._config: SurveyConfig | None = None
        self._started = 0.0
        self._finished = 0.0
        self._output: dict | None = None
        self._error: str | None = None
        self.version = 0          # finished jobs: bumps whenever a new result (or failure) is available

    def start(self, config: SurveyConfig) -> dict:
        with self._lock:
            if self._job is not None and not self._job.ready():
                raise SurveyBusy("a survey is already being flown; wait for it to finish")
            if self._pool is None:
                import multiprocessing as mp
                self._pool = mp.get_context("spawn").Pool(1, initializer=survey_worker_init,
                                                          initargs=(os.getpid(),))
            self._config = config
            self._started = time.monotonic()
            self._error = None
            self._job = self._pool.apply_async(survey_job, (config,), callback=self._succeeded,
                                               error_callback=self._failed)
        return self.status()

    def _succeeded(self, output: dict) -> None:   # in the pool's result thread, before ready()
        with self._lock:
            self._finished = time.monotonic()
            self._output, self._error = output, None
            self.version += 1

    def _failed(self, exc: BaseException) -> None:  # the job's failure is reported, never raised
        with self._lock:
            self._finished = time.monotonic()
            self._output, self._error = None, f"{type(exc).__name__}: {exc}"
            self.version += 1

    def wait(self, timeout_s: float | None = None) -> dict:
        job = self._job
        if job is not None:
            job.wait(timeout_s)
        return self.status()

    def status(self) -> dict:
        with self._lock:
            job = self._job
            if job is None:
                state = "idle"
            elif not job.ready():
                state = "running"
            else:
                state = "failed" if self._error else "done"
            end = time.monotonic() if state == "running" else self._finished
            return {"state": state,
                    "elapsed_s": None if job is None else end - self._started,
                    "config": None if self._config is None else self._config.as_dict(),
                    "error": self._error,
                    "result": None if (self._output is None or state == "running") else self._output["result"]}

    def output(self) -> dict | None:
        """The latest finished job's full output (result, detail, preview, terrain) or None."""
        with self._lock:
            return self._output

    def detail(self, mode: str) -> dict | None:
        out = self.output()
        return None if out is None else out["detail"].get(mode)

    def checkpoints_png(self, mode: str) -> bytes | None:
        """The finished job's check-point picture of run ``mode`` (on|off), or None."""
        out = self.output()
        return None if out is None else out.get("checkpoints_png", {}).get(mode)

    def close(self) -> None:
        """Stop the worker, and with it a survey in flight (its job then stays "running").

        The pool's queues hold six POSIX semaphores, unlinked only when the pool object is
        collected; the last job's AsyncResult keeps it alive (result → pool → its cache →
        result), so without the collection below they outlive ``close()`` and a process that
        then dies by a signal leaves them behind ("resource_tracker: There appear to be 6
        leaked semaphore objects")."""
        with self._lock:
            pool, self._pool = self._pool, None
            if pool is not None and self._job is not None:
                self._job = _ClosedJob(self._job.ready())
        if pool is not None:
            pool.terminate()
            pool.join()
            del pool
            gc.collect()  # the pool and its queues are a reference cycle: free the semaphores now


class _ClosedJob:
    """What is left of the last job once the pool is closed: whether it had finished."""

    def __init__(self, ready: bool) -> None:
        self._ready = ready

    def ready(self) -> bool:
        return self._ready

    def wait(self, timeout_s: float | None = None) -> None:
        return None


def survey_worker_init(parent_pid: int) -> None:
    """Pool-worker initializer of the survey job: a lower CPU priority (the job takes a core for
    minutes; the flight loop's process comes first when both want one), and ``exit_with_parent``."""
    try:
        os.nice(SURVEY_WORKER_NICE)
    except OSError:
        pass
    exit_with_parent(parent_pid)


def exit_with_parent(parent_pid: int, poll_s: float = 1.0) -> None:
    """Pool-worker initializer: leave when the process that started us is gone (a server killed
    with SIGKILL cannot terminate its pool; its worker would fly on, an orphan, for minutes)."""
    def watch() -> None:
        while os.getppid() == parent_pid:
            time.sleep(poll_s)
        os._exit(1)
    threading.Thread(target=watch, name="gustguard-exit-with-parent", daemon=True).start()


def survey_router(service: SurveyService, work=None):
    """FastAPI router for ``/api/survey`` (see the module docstring). ``work``: where a plan
    preview is built (``app.api.costly.CostlyWork``: its worker process); None: in a thread."""
    from fastapi import APIRouter, Body, HTTPException, Query
    from fastapi.concurrency import run_in_threadpool
    from fastapi.responses import Response

    router = APIRouter(prefix="/api/survey", tags=["survey"])

    def _config(body: SurveySettings | None) -> SurveyConfig:
        try:
            return config_from_mapping(body.model_dump(exclude_unset=True) if body is not None else {})
        except (ValueError, TypeError) as exc:
            raise HTTPException(status_code=422,
                                detail=[{"loc": ["body"], "msg": str(exc), "type": "value_error"}]) from None

    @router.post("/plan", summary="Plan a survey (nothing is flown): counts, lines, trigger points",
                 response_class=Response, responses={200: {"content": {"application/json": {}}}})
    async def plan(body: SurveySettings | None = Body(default=None)):
        config = _config(body)  # refused here (422) before anything is built: the count is closed-form
        text = plan_preview_json(config) if work is None else await work.run(plan_preview_json, config)
        return Response(content=text, media_type="application/json")

    @router.post("", status_code=202, summary="Fly a survey in the background (409 while one is running)")
    async def start(body: SurveySettings | None = Body(default=None)) -> dict:
        config = _config(body)
        try:
            return await run_in_threadpool(service.start, config)
        except SurveyBusy as exc:
            raise HTTPException(status_code=409, detail=str(exc)) from None

    @router.get("", summary="State of the survey job and, once done, the survey --json result")
    def status() -> dict:
        return service.status()

    @router.get("/detail/{mode}", summary="Path, photo footprints and check-point errors of one run (on|off)")
    def detail(mode: Literal["on", "off"]) -> dict:
        d = service.detail(mode)
        if d is None:
            raise HTTPException(status_code=404, detail=f"no finished survey run with compensation {mode}")
        return d

    @router.get("/checkpoints.png", summary="Picture of one run's check-point errors, both pipelines (PNG)",
                response_class=Response, responses={200: {"content": {"image/png": {}}}})
    def checkpoints_png(run: Literal["on", "off"] = Query(..., description="the run: compensation on or off")):
        png = service.checkpoints_png(run)
        if png is None:
            raise HTTPException(status_code=404, detail=f"no finished survey run with compensation {run}")
        return Response(content=png, media_type="image/png", headers={"Cache-Control": "no-store"})

    return router


# --- viser ----------------------------------------------------------------------------------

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
