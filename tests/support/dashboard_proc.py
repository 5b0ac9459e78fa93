"""Start a real ``gustguard serve`` process on free ports for the dashboard tests and benchmark."""
from __future__ import annotations

import json
import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
import urllib.request
from contextlib import contextmanager
from pathlib import Path

import httpx

REPO = Path(__file__).resolve().parents[2]
GENERATE = object()  # ServerProcess(token=GENERATE): give --token a fresh random one (the default)


# Debian chromium as the project starts it: without the background-networking flags it keeps
# trying the closed network, which slows every page on this machine
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync", "--no-first-run"]


CHROMIUM = Path("/usr/bin/chromium")  # Debian's package (never a browser a tool downloads)


@contextmanager
def launched_chromium():
    """Debian's Chromium, headless, driven through playwright (the test is skipped where
    playwright is not installed)."""
    import pytest

    sync_api = pytest.importorskip("playwright.sync_api")
    with sync_api.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_ARGS)
        try:
            yield browser
        finally:
            browser.close()


def free_port() -> int:
    return free_ports(1)[0]


def free_ports(n: int) -> list[int]:
    """n different free TCP ports on 127.0.0.1. The sockets are held open until all n are bound: two
    free_port() calls in a row may get the same port back (CI once gave --port and --viser-port one)."""
    sockets = [socket.socket() for _ in range(n)]
    try:
        for s in sockets:
            s.bind(("127.0.0.1", 0))
        return [s.getsockname()[1] for s in sockets]
    finally:
        for s in sockets:
            s.close()


def gustguard_command() -> list[str]:
    script = Path(sys.executable).with_name("gustguard")
    return [str(script)] if script.exists() else [sys.executable, "-m", "app.cli.console"]


class ServerProcess:
    """``gustguard serve --port P --viser-port V --token T --log-dir D`` as a subprocess;
    ``stop()`` sends SIGTERM, ``kill()`` SIGKILL. ``token=None``: no --token (the server makes
    one, or none with --no-auth); ``log_dir=None``: a fresh temporary folder."""

    def __init__(self, *extra_args: str, log_path: Path | None = None, token=GENERATE,
                 log_dir: Path | None = None, env: dict[str, str] | None = None) -> None:
        self.extra_env = dict(env or {})
        self.token = secrets.token_urlsafe(24) if token is GENERATE else token
        self._own_log_dir = log_dir is None  # a temporary one, removed by stop()
        self.log_dir = Path(log_dir) if log_dir is not None else Path(tempfile.mkdtemp(prefix="gustguard-logs-"))
        self.port, self.viser_port = free_ports(2)
        self.base = f"http://127.0.0.1:{self.port}"
        self.ws_base = f"ws://127.0.0.1:{self.port}"
        self.viser_url = f"http://127.0.0.1:{self.viser_port}/"
        self.log_path = log_path or Path(os.environ.get("TMPDIR", "/tmp")) / f"gustguard-serve-{self.port}.log"
        self.args = [*gustguard_command(), "serve", "--port", str(self.port), "--viser-port", str(self.viser_port),
                     "--log-dir", str(self.log_dir), *([f"--token={self.token}"] if self.token else []), *extra_args]
        # (--token=T, not --token T: a random token may begin with "-", which argparse reads as an option)
        self.proc: subprocess.Popen | None = None

    def start(self, timeout_s: float = 60.0, ready=lambda health: health.get("loop_hz", 0) > 0) -> "ServerProcess":
        """Run it and wait until ``ready(GET /api/health)`` (default: the flight loop runs)."""
        self._log = open(self.log_path, "w")
        env = {k: v for k, v in os.environ.items() if k not in ("GUSTGUARD_TOKEN", "GUSTGUARD_LOG_DIR")}
        env.update(self.extra_env)
        self.proc = subprocess.Popen(self.args, cwd=REPO, stdout=self._log, stderr=subprocess.STDOUT, env=env)
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                raise RuntimeError(f"gustguard serve exited with {self.proc.returncode}:\n{self.log()}")
            try:
                health = self.get("/api/health")
                if ready(health):
                    return self
            except OSError:
                pass
            time.sleep(0.2)
        self.stop()
        raise RuntimeError(f"gustguard serve did not answer within {timeout_s} s:\n{self.log()}")

    @property
    def auth(self) -> dict[str, str]:
        """The operator's request headers."""
        return {"Authorization": f"Bearer {self.token}"} if self.token else {}

    def get(self, path: str, timeout_s: float = 10.0):
        with urllib.request.urlopen(self.base + path, timeout=timeout_s) as r:
            return json.loads(r.read())

    def kill(self) -> int | None:
        """SIGKILL: no shutdown code runs (what a crash or the OOM killer does)."""
        if self.proc is None:
            return None
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(10)
        self._log.close()
        return self.proc.returncode

    def log(self) -> str:
        try:
            return self.log_path.read_text()
        except OSError:
            return ""

    def stop(self, timeout_s: float = 20.0) -> int | None:
        if self.proc is None:
            return None
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(timeout_s)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(5)
        self._log.close()
        if self._own_log_dir:
            shutil.rmtree(self.log_dir, ignore_errors=True)
        return self.proc.returncode


def state(server: "ServerProcess") -> dict:
    """The server's GET /api/state, as anyone sees it."""
    return httpx.get(server.base + "/api/state", timeout=10).json()


def wait_state(server: "ServerProcess", pred, timeout_s: float) -> dict:
    """GET /api/state every 0.2 s until ``pred(state)`` holds or ``timeout_s`` passes; the last state."""
    deadline = time.monotonic() + timeout_s
    s = state(server)
    while time.monotonic() < deadline and not pred(s):
        time.sleep(0.2)
        s = state(server)
    return s


def wait_for(predicate, timeout_s: float = 10.0, interval_s: float = 0.05):
    """Poll ``predicate`` until it returns something truthy (returned) or ``timeout_s`` passes (AssertionError)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(interval_s)
    raise AssertionError("condition not met in time")


def api_state(server) -> dict:
    """``GET /api/state`` of a ServerProcess (no login: what any viewer sees)."""
    return httpx.get(server.base + "/api/state", timeout=10).json()


def wait_api(server, pred, timeout_s: float) -> dict:
    """Poll ``/api/state`` until ``pred(state)`` holds or ``timeout_s`` passes; the last state either way
    (the caller asserts on it, so a failure shows what the state was)."""
    deadline = time.monotonic() + timeout_s
    s = api_state(server)
    while time.monotonic() < deadline and not pred(s):
        time.sleep(0.25)
        s = api_state(server)
    return s
