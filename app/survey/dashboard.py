"""The survey on the dashboard: a background job (``SurveyService``) and its HTTP router. What the job
computes is ``app.survey.survey_job``; the viser layer that draws it is ``app.survey.survey_layer``.

Nothing here is wired in by itself; the dashboard needs two hooks (its files are not ours):

* ``app/server.py`` ``create_app``:  ``app.include_router(survey_router(SurveyService()))``
  (and ``service.close()`` in the lifespan's shutdown);
* ``app/view/dashboard.py`` ``DashboardView.start``:  ``self.survey = SurveyLayer(server)``
  (``app.survey.survey_layer``)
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
reports direct georeferencing (every run computes it: ``fly.SurveyRun.dem``), so the card can
show them side by side: ``result["pipelines"]`` is ``{"sfm"|"direct": {"off": numbers | None,
"on": numbers | None, "improvement_pct", "improvement_relative_pct"}}`` with ``numbers`` =
``dem_vertical_rmse_m``, ``dem_horizontal_rmse_m``, ``dem_relative_vertical_rmse_m``,
``dem_vertical_bias_m``, ``dem_rmse_m`` (``pipeline_numbers``); the sfm entry's runs are None
when the job flew ``pipeline="direct"``.

The 3D layer
------------
``app.survey.survey_layer.SurveyLayer`` draws a finished job under ``/survey`` in the viser scene.
"""
from __future__ import annotations

import dataclasses
import gc
import os
import threading
import time
import typing
from typing import Any, Literal

from pydantic import ConfigDict, create_model

from .config import SurveyConfig
from .survey_job import plan_preview_json, survey_job

__all__ = ["SurveyBusy", "SurveyService", "survey_router", "config_from_mapping", "SurveySettings"]

SURVEY_WORKER_NICE = 10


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
