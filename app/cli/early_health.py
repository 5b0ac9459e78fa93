"""``gustguard serve``'s first seconds: the HTTP port answers while the server is still loading.

Importing the flight code, the API and the 3D view takes seconds (tens on a loaded machine)
before uvicorn can answer. ``EarlyAnswers`` answers on the already-bound listening socket
meanwhile, from a plain thread with only the standard library: ``GET /api/health`` says
``{"status": "starting", "starting_reason": ...}``, ``GET /`` is a small page that says so and
reloads itself, anything else is 503 with the reason. ``stop()`` hands the socket over: the
thread stops accepting, and the connections that arrive after it wait in the socket's backlog
for uvicorn. Each answer closes its connection (no keep-alive to carry over).

The console script starts it for ``gustguard serve`` before it imports the rest of the CLI
(``answer_before_import``: only the standard library is loaded by then), and ``serve`` takes it
over (``take_early``) once its options are checked.
"""
from __future__ import annotations

import argparse
import errno
import json
import select
import socket
import threading

LOADING_REASON = "loading the flight code and the dashboard"
PAGE = ("<!doctype html><html lang=en><meta charset=utf-8><meta http-equiv=refresh content=2>"
        "<title>gustguard: starting</title><body style='font:16px sans-serif;margin:3em'>"
        "<h1>gustguard is starting</h1><p>{reason}. This page reloads by itself.</p></body></html>")
READ_TIMEOUT_S = 2.0


def bind_http_socket(host: str, port: int) -> socket.socket:
    """The HTTP listening socket, bound before anything else starts (uvicorn would run the
    start-up — a recorder session, the 3D view — before finding the port busy);
    ConnectionError (one line, exit 1) when it cannot be had."""
    try:
        family, kind, proto, _, address = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM,
                                                             flags=socket.AI_PASSIVE)[0]
    except socket.gaierror as exc:
        raise ValueError(f"--host {host}: {exc.strerror}") from None
    sock = socket.socket(family, kind, proto)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # as uvicorn: TIME_WAIT leftovers are fine
    try:
        sock.bind(address)
    except OSError as exc:
        sock.close()
        raise ConnectionError(f"--port {port}: cannot listen on {host}:{port}: {exc.strerror or exc}"
                              f"{' (busy: another server is on it)' if exc.errno == errno.EADDRINUSE else ''}") from None
    return sock


_early: "EarlyAnswers | None" = None


def answer_before_import(argv: list[str]) -> None:
    """For ``gustguard serve ...``: bind its --port and answer "starting" at once. Anything it
    cannot read or bind is left to serve's own checks (which then report it)."""
    global _early
    if not argv or argv[0] != "serve" or "-h" in argv or "--help" in argv:
        return
    p = argparse.ArgumentParser(add_help=False)
    for name, default in (("--host", "127.0.0.1"), ("--port", "8000"), ("--source", "sim"), ("--speedup", "1")):
        p.add_argument(name, default=default)
    try:
        ns, _ = p.parse_known_args(argv[1:])
        port, speedup = int(ns.port), float(ns.speedup)
    except (SystemExit, ValueError):
        return
    if not 1 <= port <= 65535:
        return
    try:
        sock = bind_http_socket(ns.host, port)
    except (ConnectionError, ValueError, OSError):
        return
    _early = EarlyAnswers(sock, source=ns.source, speedup=speedup, address=(ns.host, port)).start()


def take_early(host: str, port: int) -> "EarlyAnswers | None":
    """The answers ``answer_before_import`` started for this host and port (None: none)."""
    global _early
    early, _early = _early, None
    if early is not None and early.address != (host, port):
        early.stop()
        early.sock.close()
        return None
    return early


class EarlyAnswers:
    """Answer "starting" on ``sock`` (bound, listening) until ``stop()``."""

    def __init__(self, sock: socket.socket, *, source: str = "sim", speedup: float = 1.0,
                 reason: str = LOADING_REASON, address: tuple[str, int] | None = None) -> None:
        self.sock = sock
        self.address = address
        self.reason = reason
        self.health = {"status": "starting", "starting_reason": reason, "source": source, "loop_hz": 0.0,
                       "viser_port": None, "speedup": speedup}
        self.answered = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="gustguard-early-answers", daemon=True)

    def start(self) -> "EarlyAnswers":
        self.sock.listen(128)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5.0)

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                ready, _, _ = select.select([self.sock], [], [], 0.05)
            except (OSError, ValueError):  # the socket was closed under us
                return
            if not ready or self._stop.is_set():
                continue
            try:
                conn, _addr = self.sock.accept()
            except (BlockingIOError, OSError):
                continue
            try:
                self._answer(conn)
            except OSError:
                pass
            finally:
                conn.close()

    def _answer(self, conn: socket.socket) -> None:
        conn.settimeout(READ_TIMEOUT_S)
        head = b""
        while b"\r\n\r\n" not in head and len(head) < 16384:
            chunk = conn.recv(4096)
            if not chunk:
                break
            head += chunk
        parts = head.split(b"\r\n", 1)[0].split()
        method = parts[0].decode("latin-1") if parts else ""
        path = parts[1].decode("latin-1").split("?", 1)[0] if len(parts) > 1 else ""
        if method in ("GET", "HEAD") and path == "/api/health":
            status, kind, body = "200 OK", "application/json", json.dumps(self.health).encode()
        elif method in ("GET", "HEAD") and path in ("/", "/index.html"):
            status, kind, body = "200 OK", "text/html; charset=utf-8", PAGE.format(reason=self.reason).encode()
        else:
            status, kind = "503 Service Unavailable", "application/json"
            body = json.dumps({"detail": f"the server is starting: {self.reason}; try again in a few seconds"}).encode()
        conn.sendall((f"HTTP/1.1 {status}\r\nContent-Type: {kind}\r\nContent-Length: {len(body)}\r\n"
                      f"Cache-Control: no-store\r\nRetry-After: 2\r\nConnection: close\r\n\r\n").encode()
                     + (b"" if method == "HEAD" else body))
        self.answered += 1
