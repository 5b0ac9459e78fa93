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
