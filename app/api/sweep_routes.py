"""GET /api/sweep and GET /api/sweep/pictures/{name}: the latest ``gustguard sweep --out``.

``serve --sweep-dir DIR`` (default: $GUSTGUARD_SWEEP_DIR, else ./gustguard-sweep) names the
folder a sweep wrote; the page's sweep card shows its pictures and a one-line summary. Both
routes are read-only (anyone watching may see them); only the known picture names are served.
The directory is read on each request, so a sweep finished while the dashboard runs shows up on
the page's next poll.
"""
from __future__ import annotations

import json
from pathlib import Path

from fastapi import APIRouter, HTTPException, Request
from fastapi.responses import FileResponse

from app.sweep.names import PICTURES, SWEEP_JSON

router = APIRouter(prefix="/api")


def _dir(request: Request) -> Path | None:
    return request.app.state.sweep_dir  # set once in app/server.py (None: no folder)


def sweep_summary(sweep_dir: Path | None) -> dict:
    """What the card shows: the pictures present and a few figures of sweep.json."""
    out = {"available": False, "directory": None if sweep_dir is None else str(sweep_dir), "pictures": [],
           "summary": None}
    if sweep_dir is None or not (sweep_dir / SWEEP_JSON).is_file():
        return out
    summary = _summary_of(sweep_dir / SWEEP_JSON)
    if summary is None:
        return out  # half-written or foreign: as if there were none
    mtime = int(summary["written_unix_s"])
    out.update(available=True, summary=dict(summary),
               pictures=[{"name": n, "url": f"/api/sweep/pictures/{n}?v={mtime}"} for n in PICTURES
                         if (sweep_dir / n).is_file()])
    return out


_cache: dict = {}  # (path, mtime_ns, size) -> summary: the page polls it every few seconds, the file is ~100 KB


def _summary_of(path: Path) -> dict | None:
    """The card's figures of a sweep.json, parsed once per version of the file (None: unreadable)."""
    try:
        st = path.stat()
    except OSError:
        return None
    key = (str(path), st.st_mtime_ns, st.st_size)
    if key not in _cache:
        _cache.clear()
        _cache[key] = _parse_summary(path)
    return _cache[key]


def _parse_summary(path: Path) -> dict | None:
    sweep_dir = path.parent
    try:
        result = json.loads(path.read_text())
        cases = result["cases"]
        config = result["config"]
        summary = {"cases": len(cases), "seeds": config.get("seeds"), "vehicle_steps": result["vehicle_steps"],
                   "wall_seconds": result["wall_seconds"], "duration_s": config.get("duration_s"),
                   "diverged_runs": sum(c["diverged"] for c in cases),
                   "runs": sum(c["seeds"] for c in cases),
                   "written_unix_s": (sweep_dir / SWEEP_JSON).stat().st_mtime}
    except (OSError, ValueError, KeyError, TypeError):
        return None
    return summary


@router.get("/sweep", summary="The latest sweep (serve --sweep-dir): its pictures and a summary")
async def get_sweep(request: Request) -> dict:
    return sweep_summary(_dir(request))


@router.get("/sweep/pictures/{name}", summary="One picture of the latest sweep (PNG)",
            responses={200: {"content": {"image/png": {}}}, 404: {"description": "no such picture"}})
async def get_sweep_picture(name: str, request: Request):
    d = _dir(request)
    if name not in PICTURES or d is None or not (d / name).is_file():
        raise HTTPException(status_code=404, detail=f"no sweep picture {name!r}")
    return FileResponse(d / name, media_type="image/png", headers={"Cache-Control": "no-cache"})
