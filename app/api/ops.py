"""Operations routes: flight logs (list, download), recording on/off, replay of a recorded
flight in the dashboard, stream statistics, and (only with ``serve --fault-injection``) sensor
fault injection for drills and tests.

Everything that changes something is an operator action (the ``OperatorOnly`` middleware
checks the token before any of this runs) and is journalled by the SourceHolder.
"""
from __future__ import annotations

import asyncio
import math
import re
import time
from pathlib import Path
from typing import Literal, Optional, Union

from fastapi import APIRouter, Depends, HTTPException, Request
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import JSONResponse, StreamingResponse
from pydantic import BaseModel, ConfigDict, Field, StrictBool

from app.api.capabilities import holder as source_holder, needs
from app.api.log_download import log_download, telemetry_download
from app.live.capabilities import SIMULATED
from app.live.flight import FAULT_FIELDS
from app.limits import Limit
from app.recording.reader import list_sessions, telemetry_parts
from app.recording.replay import MAX_SPEED, ReplaySource
from app.recording.replay_frames import load_part
from app.live.source import Simulated

router = APIRouter(prefix="/api")
SESSION_NAME = re.compile(r"gustguard-\d{8}-\d{6}(-\d{1,4})?")
LOG_FILES = {"telemetry.csv": "text/csv; charset=utf-8", "events.jsonl": "application/x-ndjson; charset=utf-8",
             "mavlink.tlog": "application/octet-stream"}  # the .tlog only on a MAVLink link
REPLAY_SPEED = Limit("speed", "× real time", 0.0, MAX_SPEED, min_exclusive=True, description="playback speed (1 = real time)")
FAULT_DURATION = Limit("duration_s", "s", 0.0, 10.0, min_exclusive=True, description="simulated seconds")
REPLAY_PART_TIMEOUT_S = 600.0  # one telemetry file (a 32 MB segment reads in ~5 s on a quiet core)
SENSOR_ALIASES = {"roll": "roll_rad", "pitch": "pitch_rad", "yaw": "yaw_rad", "p": "rate_p_rad_s",
                  "q": "rate_q_rad_s", "r": "rate_r_rad_s", "north": "pos_n_m", "east": "pos_e_m", "down": "pos_d_m"}


# -- bodies ---------------------------------------------------------------------------------------
class RecordingIn(BaseModel):
    model_config = ConfigDict(extra="forbid")
    enabled: StrictBool = Field(description="true: start a new session (if none is being written); false: close it")


class RecordingOut(BaseModel):
    recording: bool
    session: Optional[str] = Field(description="the session being written, if any")
    log_dir: str
    dropped: int = Field(description="snapshots or events the recorder could not keep up with")
    session_bytes: Optional[int] = Field(None, description="disk space the session being written takes, bytes")
    segments: Optional[int] = Field(None, description="telemetry segments of that session closed and gzipped so far")
    segment_bytes: Optional[int] = Field(None, description="telemetry.csv is closed, gzipped and started anew at "
                                                           "this size, bytes")


class SessionOut(BaseModel):
    name: str
    telemetry_bytes: int = Field(description="the telemetry on disk (gzipped segments + telemetry.csv), bytes")
    events_bytes: int
    segments: int = Field(0, description="closed, gzipped telemetry segments (telemetry-000N.csv.gz)")
    disk_bytes: int = Field(0, description="everything the session takes on disk, bytes")


class LogsOut(BaseModel):
    recording: RecordingOut
    sessions: list[SessionOut]


class ReplayIn(BaseModel):
    model_config = ConfigDict(extra="forbid")
    name: str = Field(max_length=64, description="a session name from GET /api/logs")
    speed: REPLAY_SPEED.field() = Field(1.0, description=REPLAY_SPEED.description)
    wait: StrictBool = Field(True, description="true: answer once the recording is loaded and playing; false: "
                                               "answer at once (202) and load it in the background (GET /api/replay "
                                               "shows the progress)")


class ReplayLoadOut(BaseModel):
    name: str
    progress: float = Field(description="fraction of the recording's telemetry read, 0..1")
    elapsed_s: float
    error: Optional[str] = Field(None, description="why the last load failed (the live flight stays shown)")


class ReplaySpeedIn(BaseModel):
    model_config = ConfigDict(extra="forbid")
    speed: REPLAY_SPEED.field() = Field(description=REPLAY_SPEED.description)


class ReplayOut(BaseModel):
    active: bool = Field(description="true while the dashboard shows a recorded flight instead of the live one")
    name: Optional[str] = None
    speed: Optional[float] = None
    paused: Optional[bool] = None
    t_s: Optional[float] = Field(None, description="flight time of the frame shown, as recorded "
                                                   "(back to 0 after a reset)")
    session_t_s: Optional[float] = Field(
        None, description="session time of the frame shown: its place in the recording, which keeps increasing "
                          "across the session's resets (the flight time until the first one)")
    start_s: Optional[float] = Field(None, description="session time of the first frame")
    end_s: Optional[float] = Field(None, description="session time of the last frame: the recording's end, "
                                                     "across its resets")
    restarts: Optional[int] = Field(None, description="how many times the recorded flight time went back "
                                                      "(resets, reboots)")
    session_time: Optional[Literal["recorded", "inferred"]] = Field(
        None, description='"recorded" (format 3 on) or "inferred" from where the flight time went back (an older '
                          'session); record_note says so when the record has a restart')
    max_speed: float = MAX_SPEED
    recorded_source: Optional[str] = Field(None, description='the source that was recorded ("sim", "mavlink"), if known')
    gains_complete: Optional[bool] = Field(
        None, description="the record holds the gains from the session start on (format 2); false: an older "
                          "session, a gain is known (and in the state's gains) only from its first recorded change on")
    record_note: Optional[str] = Field(None, description="what the record does not hold, in words (null: nothing missing)")
    loading: Optional[ReplayLoadOut] = Field(None, description="a recording being loaded in the background (or the "
                                                               "last load's failure), null otherwise")


class InjectIn(BaseModel):
    model_config = ConfigDict(extra="forbid")
    sensor: Literal[tuple(SENSOR_ALIASES) + FAULT_FIELDS] = Field(  # type: ignore[valid-type]
        description="measurement to break: roll, pitch, yaw, p, q, r, north, east, down (or the field name)")
    value: Union[Literal["nan", "inf", "-inf"], float] = Field(
        description='"nan", "inf", "-inf" or an (absurd) number')
    duration_s: FAULT_DURATION.field() = Field(0.05, description=FAULT_DURATION.description)


class StreamStats(BaseModel):
    clients: int
    frames: int
    dropped: int = Field(description="clients dropped because a send stayed blocked (they stopped reading)")
    disconnects: dict[str, int] = Field(description="why clients went away, counted")
    rate_hz: float


# -- helpers ----------------------------------------------------------------------------------------
def _recording(request: Request):
    rec = request.app.state.recording  # set once in app/server.py (None: no recorder)
    if rec is None:
        raise HTTPException(404, "the flight recorder is not configured on this server")
    return rec


def _session_dir(request: Request, name: str) -> Path:
    """The folder of a recorded session; 404 for anything that is not exactly a session name."""
    rec = _recording(request)
    if not SESSION_NAME.fullmatch(name):
        raise HTTPException(404, f"no such log: {name!r}")
    root = rec.log_dir.resolve()
    path = (root / name).resolve()
    if path.parent != root or not path.is_dir() or not telemetry_parts(path):
        raise HTTPException(404, f"no such log: {name!r}")
    return path


def _replay_out(request: Request) -> dict:
    holder = source_holder(request)
    replay = holder.replay
    load = holder.replay_load
    loading = None if load is None else load.status()
    if replay is None:
        return {"active": False, "loading": loading}
    snap = replay.snapshot()
    settings = replay.settings
    return {"active": True, "name": holder.replay_name, "speed": replay.speed, "paused": snap.paused,
            "t_s": snap.t_s, "session_t_s": snap.session_t_s, "start_s": replay.start_s, "end_s": replay.end_s,
            "restarts": replay.restarts, "session_time": "inferred" if replay.session_time_inferred else "recorded",
            "recorded_source": settings.source, "gains_complete": settings.complete, "record_note": settings.note,
            "loading": loading}


# -- logs and recording -------------------------------------------------------------------------------
@router.get("/logs", response_model=LogsOut, summary="Recorded sessions (oldest first) and the recorder's state")
def logs(request: Request) -> dict:
    rec = _recording(request)
    return {"recording": rec.status(), "sessions": list_sessions(rec.log_dir)}


@router.get("/logs/{name}/{file}", summary="Download a session's telemetry.csv, events.jsonl or mavlink.tlog",
            response_class=StreamingResponse, responses={404: {"description": "no such log or file"}})
def log_file(name: str, file: str, request: Request):
    if file not in LOG_FILES:
        raise HTTPException(404, f"a log holds {', '.join(LOG_FILES)}, not {file!r}")
    session = _session_dir(request, name)
    if file == "telemetry.csv":  # the whole session's, across its rotated segments
        return telemetry_download(session, LOG_FILES[file], f"{name}-{file}")
    path = session / file
    if not path.is_file():
        raise HTTPException(404, f"{name} has no {file}")
    return log_download(path, LOG_FILES[file], f"{name}-{file}")  # as it is now: the recorder may be appending


@router.get("/recording", response_model=RecordingOut, summary="Is the flight recorder writing, and where")
def get_recording(request: Request) -> dict:
    return _recording(request).status()


@router.put("/recording", response_model=RecordingOut, summary="Start (a new session) or stop the flight recorder")
def put_recording(body: RecordingIn, request: Request) -> dict:
    rec = _recording(request)
    holder = source_holder(request)
    before = rec.status()["session"]
    if body.enabled:
        rec.start()
        if rec.status()["session"] != before:  # the first event of the new session
            holder.note("recording", before, rec.status()["session"])
    elif before is not None:
        holder.note("recording", before, None)  # the last event of the session being closed
        rec.stop()
    return rec.status()


# -- replay ------------------------------------------------------------------------------------------------
@router.get("/replay", response_model=ReplayOut, summary="Is a recorded flight being replayed, where and how fast")
def get_replay(request: Request) -> dict:
    return _replay_out(request)


@router.post("/replay", response_model=ReplayOut, responses={202: {"description": "loading (wait: false)"}},
             summary="Replay a recorded session in the dashboard (same plots and 3D view; read-only)")
async def start_replay(body: ReplayIn, request: Request):
    path = _session_dir(request, body.name)
    state = request.app.state
    holder = source_holder(request)
    load = holder.replay_load
    if load is not None and load.running:
        raise HTTPException(409, f"{load.name} is being loaded; wait for it (GET /api/replay)")
    load = holder.replay_load = ReplayLoad(body.name, path)
    task = asyncio.create_task(load.run(state, body.speed))
    task.add_done_callback(lambda t: t.cancelled() or t.exception())  # a failure is in the status, not the log
    if not body.wait:
        return JSONResponse(status_code=202, content=_replay_out(request))
    try:
        await asyncio.shield(task)
    except ValueError as exc:  # an empty log
        raise HTTPException(409, str(exc))
    return _replay_out(request)


@router.put("/replay", response_model=ReplayOut, summary="Change the replay speed (409 when no replay runs)")
def replay_speed(body: ReplaySpeedIn, request: Request) -> dict:
    source_holder(request).set_replay_speed(body.speed)  # NotSupported → 409
    return _replay_out(request)


@router.post("/replay/stop", response_model=ReplayOut, summary="Back to the live flight")
def stop_replay(request: Request) -> dict:
    source_holder(request).stop_replay()
    return _replay_out(request)


class ReplayLoad:
    """A recording being loaded for a replay: its telemetry files are read one by one in the
    costly-work process (app/api/costly.py: nothing of it runs in the flight loop's process but
    the hand-over), so the progress is the share of the telemetry's bytes read."""

    def __init__(self, name: str, path: Path) -> None:
        self.name, self.path = name, path
        self.parts = telemetry_parts(path)
        self.sizes = [_file_bytes(p) for p in self.parts]
        self.done_bytes = 0
        self.started = time.monotonic()
        self.running = True
        self.error: Optional[str] = None

    def status(self) -> Optional[dict]:
        if not self.running and self.error is None:
            return None
        total = max(1, sum(self.sizes))
        return {"name": self.name, "progress": min(1.0, self.done_bytes / total),
                "elapsed_s": time.monotonic() - self.started, "error": self.error}

    async def run(self, state, speed: float) -> None:
        try:
            work = state.costly
            parts = []
            for part, size in zip(self.parts, self.sizes):
                if work is not None:
                    parts.append(await work.run(load_part, part, timeout_s=REPLAY_PART_TIMEOUT_S, operator=True,
                                                bulk=True))  # its own worker: margins never wait behind it
                else:
                    parts.append(await run_in_threadpool(load_part, part))
                self.done_bytes += size
            replay = await run_in_threadpool(ReplaySource, self.path, speed, parts)
            replay.start()
            state.source.start_replay(replay, self.name)
        except Exception as exc:
            self.error = f"{type(exc).__name__}: {exc}"
            raise
        finally:
            self.running = False


def _file_bytes(path: Path) -> int:
    try:
        return path.stat().st_size
    except OSError:
        return 0


# -- diagnostics ------------------------------------------------------------------------------------------------
@router.get("/debug/stream", response_model=StreamStats, summary="WebSocket stream: clients, frames, dropped clients")
def stream_stats(request: Request) -> dict:
    hub = request.app.state.hub
    return {"clients": hub.clients, "frames": hub.frames, "dropped": hub.dropped, "disconnects": dict(hub.disconnects),
            "rate_hz": hub.rate_hz}


inject_router = APIRouter(prefix="/api")


@inject_router.post("/debug/inject", summary="Fault drill (serve --fault-injection only): break a sensor reading")
def inject(body: InjectIn, request: Request,
           live: Simulated = Depends(needs(SIMULATED, "take an injected sensor fault"))) -> dict:
    holder = source_holder(request)
    field = SENSOR_ALIASES.get(body.sensor, body.sensor)
    value = float(body.value)  # "nan" / "inf" / "-inf" parse as floats
    live.inject_sensor_fault(field, value, body.duration_s)
    holder.note("fault_injection", None, {"sensor": field, "value": body.value if isinstance(body.value, str)
                                          else value, "duration_s": body.duration_s})
    return {"injected": field, "value": value if math.isfinite(value) else str(body.value),
            "duration_s": body.duration_s}


# -- who am I ----------------------------------------------------------------------------------------------------
class AuthOut(BaseModel):
    auth: bool = Field(description="false only with serve --no-auth (loopback)")
    operator: bool = Field(description="the Authorization: Bearer token of this request is the operator's")


@router.get("/auth", response_model=AuthOut, summary="Does this server need a token, and is the one sent valid")
def auth_status(request: Request) -> dict:
    policy = request.app.state.policy
    return {"auth": policy.enabled,
            "operator": policy.allows(policy.bearer_from(request.headers.get("authorization")))}
