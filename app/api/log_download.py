"""A log file as it is at the moment of the request, for download while the recorder appends to it.

Starlette's FileResponse declares the size it sees when the response starts and then reads to
the end of the file: bytes the recorder appends meanwhile go out beyond the declared
Content-Length, the server aborts the connection and the client gets a broken download. Here
the size is fixed once, when the file is opened, and (for the text logs) cut after the last
complete line, so a download is always a consistent prefix of the log.
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import Iterator

from fastapi.responses import StreamingResponse

CHUNK_BYTES = 64 * 1024


def log_snapshot(path: Path, whole_lines: bool) -> tuple[int, Iterator[bytes]]:
    """(size in bytes, chunks): the file's bytes up to its size now — up to its last newline
    when ``whole_lines`` (and there is one) — however much is appended while they are read."""
    f = path.open("rb")
    try:
        size = os.fstat(f.fileno()).st_size
        if whole_lines and size:
            f.seek(max(0, size - CHUNK_BYTES))
            tail = f.read(size - f.tell())
            cut = tail.rfind(b"\n")
            if cut >= 0:
                size -= len(tail) - cut - 1
        f.seek(0)
    except BaseException:
        f.close()
        raise

    def chunks() -> Iterator[bytes]:
        with f:
            left = size
            while left > 0:
                chunk = f.read(min(CHUNK_BYTES, left))
                if not chunk:
                    return
                left -= len(chunk)
                yield chunk
    return size, chunks()


def log_download(path: Path, media_type: str, filename: str) -> StreamingResponse:
    size, chunks = log_snapshot(path, whole_lines=media_type.startswith(("text/", "application/x-ndjson")))
    return StreamingResponse(chunks, media_type=media_type,
                             headers={"Content-Length": str(size),
                                      "Content-Disposition": f'attachment; filename="{filename}"'})


# -- a session's telemetry across its rotated segments -------------------------------------------------
def _gzip_size(f) -> int:
    """The uncompressed size of a one-member gzip file (its trailer's ISIZE: segments are < 4 GiB)."""
    f.seek(-4, os.SEEK_END)
    size = int.from_bytes(f.read(4), "little")
    f.seek(0)
    return size


def _open_parts(session_dir: Path) -> list[tuple[Path, object]]:
    """Every telemetry part opened (an open file survives the recorder renaming or removing it);
    listed again until the listing did not change while they were opened (a rotation meanwhile)."""
    from app.recording.reader import telemetry_parts

    for _ in range(10):
        parts = telemetry_parts(session_dir)
        opened: list[tuple[Path, object]] = []
        try:
            for p in parts:
                opened.append((p, p.open("rb")))
        except FileNotFoundError:
            for _, f in opened:
                f.close()
            continue
        if telemetry_parts(session_dir) == parts:
            return opened
        for _, f in opened:
            f.close()
    raise FileNotFoundError(f"{session_dir.name}: the telemetry kept changing while it was opened")


def telemetry_snapshot(session_dir: Path) -> tuple[int, Iterator[bytes]]:
    """(size, chunks) of the session's telemetry as ONE CSV (the first header only): the closed
    segments decompressed, then the live ``telemetry.csv`` up to its last whole line now."""
    import gzip

    opened = _open_parts(session_dir)
    pieces: list[tuple[object, int, int]] = []  # (binary stream, bytes to skip: a later header, bytes to send)
    header_len = None
    try:
        for path, f in opened:
            if path.name.endswith(".gz"):
                size = _gzip_size(f)
                stream = gzip.GzipFile(fileobj=f, mode="rb")
            else:
                size = os.fstat(f.fileno()).st_size
                if path.name == "telemetry.csv" and size:  # the live part: whole lines only
                    f.seek(max(0, size - CHUNK_BYTES))
                    tail = f.read(size - f.tell())
                    cut = tail.rfind(b"\n")
                    size = size - (len(tail) - cut - 1) if cut >= 0 else 0
                    f.seek(0)
                stream = f
            if header_len is None:
                first = stream.readline()
                header_len = len(first)
                stream.seek(0)
                pieces.append((stream, 0, size))
            else:
                pieces.append((stream, header_len, max(0, size - header_len)))
    except BaseException:
        for _, f in opened:
            f.close()
        raise

    def chunks() -> Iterator[bytes]:
        try:
            for stream, skip, left in pieces:
                if skip:
                    stream.read(skip)
                while left > 0:
                    chunk = stream.read(min(CHUNK_BYTES, left))
                    if not chunk:
                        break
                    left -= len(chunk)
                    yield chunk
        finally:
            for _, f in opened:
                f.close()
    return sum(n for _, _, n in pieces), chunks()


def telemetry_download(session_dir: Path, media_type: str, filename: str) -> StreamingResponse:
    size, chunks = telemetry_snapshot(session_dir)
    return StreamingResponse(chunks, media_type=media_type,
                             headers={"Content-Length": str(size),
                                      "Content-Disposition": f'attachment; filename="{filename}"'})
