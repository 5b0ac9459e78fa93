"""The check-point errors of one survey run as a picture (PNG), for the dashboard's survey card.

``checkpoint_errors(run, checks)`` takes the per-check-point errors of both pipelines out of a
flown ``run.SurveyRun``: the structure-from-motion DEM (``run.sfm.dem``, when the run was
assessed with ``pipeline="sfm"``) and direct georeferencing from the logged poses (``run.dem``,
which every run computes).  ``render_checkpoints_png(errors, title)`` draws one map panel per
pipeline: the check points at their north/east, coloured by the vertical error (DEM − truth;
blue too low, red too high, one symmetric colour scale for both panels so they compare), with
each panel's vertical / horizontal RMSE in its title.  Check points without an estimate are
grey crosses.

Rendering uses matplotlib's headless "Agg" backend (no display, no GUI toolkit) and an explicit
``Figure`` (not pyplot's global state), so it is safe in a worker process or a server thread.
"""
from __future__ import annotations

import io
import math
from typing import Any

import numpy as np

__all__ = ["checkpoint_errors", "render_checkpoints_png", "PIPELINE_LABELS"]

PIPELINE_LABELS = {"sfm": "structure from motion (ODM-like)", "direct": "direct georeferencing"}


def checkpoint_errors(run: Any, checks: np.ndarray) -> dict[str, dict]:
    """``{"sfm"|"direct": {"north_m", "east_m", "vertical_error_m", "horizontal_error_m"}}``
    (lists, NaN where a check point has no estimate) for the pipelines the run has."""
    out: dict[str, dict] = {}
    checks = np.asarray(checks, dtype=float)
    sfm = getattr(run, "sfm", None)
    if sfm is not None:
        d = sfm.dem
        out["sfm"] = {"north_m": d.check_points_ned[:, 0], "east_m": d.check_points_ned[:, 1],
                      "vertical_error_m": d.vertical_error_m, "horizontal_error_m": d.horizontal_error_m}
    d = getattr(run, "dem", None)
    if d is not None:
        v = np.where(d.valid, d.vertical_error_m, np.nan)
        h = np.where(d.valid, d.horizontal_error_m, np.nan)
        out["direct"] = {"north_m": d.check_points_ned[:, 0], "east_m": d.check_points_ned[:, 1],
                         "vertical_error_m": v, "horizontal_error_m": h}
    elif len(checks):
        nan = np.full(len(checks), np.nan)
        out["direct"] = {"north_m": checks[:, 0], "east_m": checks[:, 1], "vertical_error_m": nan,
                         "horizontal_error_m": nan}
    return {k: {name: np.asarray(a, dtype=float) for name, a in v.items()} for k, v in out.items()}


def _rms(x: np.ndarray) -> float | None:
    x = x[np.isfinite(x)]
    return float(np.sqrt(np.mean(x * x))) if x.size else None


def _fmt(x: float | None) -> str:
    return "—" if x is None or not math.isfinite(x) else f"{x:.3f} m"


def render_checkpoints_png(errors: dict[str, dict], title: str = "", dpi: int = 80) -> bytes:
    """PNG bytes: one panel per pipeline in ``errors`` (``checkpoint_errors``' output), sfm first."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.colors import TwoSlopeNorm
    from matplotlib.figure import Figure

    names = [k for k in ("sfm", "direct") if k in errors] or ["direct"]
    fig = Figure(figsize=(4.0 * len(names) + 1.2, 4.6), dpi=dpi, layout="constrained")
    FigureCanvasAgg(fig)
    allv = np.concatenate([np.asarray(errors[k]["vertical_error_m"], dtype=float) for k in names if k in errors]
                          or [np.zeros(1)])
    allv = allv[np.isfinite(allv)]
    lim = max(float(np.max(np.abs(allv))) if allv.size else 0.0, 0.01)
    norm = TwoSlopeNorm(vcenter=0.0, vmin=-lim, vmax=lim)
    axes = fig.subplots(1, len(names), squeeze=False)[0]
    sc = None
    for k, (ax, name) in enumerate(zip(axes, names)):
        e = errors.get(name)
        ax.set_aspect("equal")
        ax.set_xlabel("east (m)")
        if k == 0:
            ax.set_ylabel("north (m)")
        if e is None:
            ax.set_title(f"{PIPELINE_LABELS[name]}\nnot computed", fontsize=9)
            continue
        n, ea = np.asarray(e["north_m"], float), np.asarray(e["east_m"], float)
        v = np.asarray(e["vertical_error_m"], float)
        ok = np.isfinite(v)
        sc = ax.scatter(ea[ok], n[ok], c=v[ok], cmap="RdBu_r", norm=norm, s=20, edgecolors="0.55",
                        linewidths=0.4)
        if (~ok).any():
            ax.scatter(ea[~ok], n[~ok], marker="x", color="0.5", s=14, linewidths=1)
        ax.set_title(f"{PIPELINE_LABELS[name]}\nvertical RMSE {_fmt(_rms(v))} · "
                     f"horizontal {_fmt(_rms(np.asarray(e['horizontal_error_m'], float)))}", fontsize=9)
    if sc is not None:
        cb = fig.colorbar(sc, ax=list(axes), shrink=0.85)
        cb.set_label("vertical error, DEM − truth (m)")
    if title:
        fig.suptitle(title, fontsize=10)
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    return buf.getvalue()
