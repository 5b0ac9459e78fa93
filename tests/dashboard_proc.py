"""Start a real ``gustguard serve`` process on free ports for the dashboard tests and benchmark."""
from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def gustguard_command() -> list[str]:
    script = Path(sys.executable).with_name("gustguard")
    return [str(script)] if script.exists() else [sys.executable, "-m", "app.cli"]


class ServerProcess:
    """``gustguard serve --port P --viser-port V`` as a subprocess; ``stop()`` sends SIGTERM."""

    def __init__(self, *extra_args: str, log_path: Path | None = None) -> None:
        self.port = free_port()
        self.viser_port = free_port()
        self.base = f"http://127.0.0.1:{self.port}"
        self.ws_base = f"ws://127.0.0.1:{self.port}"
        self.viser_url = f"http://127.0.0.1:{self.viser_port}/"
        self.log_path = log_path or Path(os.environ.get("TMPDIR", "/tmp")) / f"gustguard-serve-{self.port}.log"
        self.args = [*gustguard_command(), "serve", "--port", str(self.port), "--viser-port", str(self.viser_port),
                     *extra_args]
        self.proc: subprocess.Popen | None = None

    def start(self, timeout_s: float = 60.0) -> "ServerProcess":
        self._log = open(self.log_path, "w")
        self.proc = subprocess.Popen(self.args, cwd=REPO, stdout=self._log, stderr=subprocess.STDOUT)
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                raise RuntimeError(f"gustguard serve exited with {self.proc.returncode}:\n{self.log()}")
            try:
                health = self.get("/api/health")
                if health.get("loop_hz", 0) > 0:
                    return self
            except OSError:
                pass
            time.sleep(0.2)
        self.stop()
        raise RuntimeError(f"gustguard serve did not answer within {timeout_s} s:\n{self.log()}")

    def get(self, path: str, timeout_s: float = 10.0):
        with urllib.request.urlopen(self.base + path, timeout=timeout_s) as r:
            return json.loads(r.read())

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
        return self.proc.returncode
