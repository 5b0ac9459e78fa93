"""Helpers for the MAVLink tests and benchmark: free UDP ports, a ``gustguard vehicle``
subprocess, and a small single-threaded pymavlink ground station."""
from __future__ import annotations

import math
import os
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Callable, Optional

from app.vehicles.mavlink_common import mavlink, mavutil

REPO = Path(__file__).resolve().parent.parent


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def gustguard_command() -> list[str]:
    script = Path(sys.executable).with_name("gustguard")
    return [str(script)] if script.exists() else [sys.executable, "-m", "app.cli.main"]


class VehicleProcess:
    """``gustguard vehicle --mavlink udpout:127.0.0.1:PORT ...`` as a subprocess (log in a file)."""

    def __init__(self, port: int, *extra: str, log_dir: Optional[Path] = None) -> None:
        self.port = port
        log_dir = log_dir or Path(os.environ.get("TMPDIR", "/tmp"))
        self.log_path = log_dir / f"gustguard-vehicle-{port}-{time.monotonic_ns()}.log"
        self.args = [*gustguard_command(), "vehicle", "--mavlink", f"udpout:127.0.0.1:{port}", *extra]
        self.proc: Optional[subprocess.Popen] = None

    def start(self) -> "VehicleProcess":
        self._log = open(self.log_path, "w")
        self.proc = subprocess.Popen(self.args, stdout=self._log, stderr=subprocess.STDOUT, cwd=REPO,
                                     stdin=subprocess.DEVNULL)
        return self

    def kill(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(timeout=5)
        if getattr(self, "_log", None) is not None:
            self._log.close()
            self._log = None

    def log(self) -> str:
        try:
            return self.log_path.read_text()
        except OSError:
            return ""


class Gcs:
    """A pymavlink ground station listening on ``udpin:127.0.0.1:PORT`` (sysid 255, GCS heartbeats at 1 Hz)."""

    def __init__(self, port: int, system_id: int = 255, component_id: int = 190) -> None:
        self.conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=system_id,
                                               source_component=component_id)
        self.heartbeats = True
        self.last_heartbeat_sent = 0.0
        self.log: list = []  # every message received, (monotonic time, msg)
        self.keep_log = False
        self.statustexts: list[str] = []  # whole texts (chunks joined)
        self._chunks: dict[int, list[str]] = {}
        self.target = (1, 1)

    def close(self) -> None:
        self.conn.close()

    def send(self, msg) -> None:
        self.conn.mav.send(msg)

    def _beat(self) -> None:
        now = time.monotonic()
        if self.heartbeats and now - self.last_heartbeat_sent >= 1.0:
            self.last_heartbeat_sent = now
            self.conn.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 4)

    def pump(self, seconds: float, until: Optional[Callable] = None):
        """Receive for up to ``seconds`` (sending heartbeats); returns the first msg with until(msg) true."""
        t_end = time.monotonic() + seconds
        while True:
            self._beat()
            remaining = t_end - time.monotonic()
            if remaining <= 0:
                return None
            m = self.conn.recv_match(blocking=True, timeout=min(0.05, remaining))
            if m is None:
                continue
            if m.get_type() == "BAD_DATA":
                continue
            if self.keep_log:
                self.log.append((time.monotonic(), m))
            if m.get_type() == "STATUSTEXT":
                self._statustext(m)
            if until is not None and until(m):
                return m

    def _statustext(self, m) -> None:
        if not m.id:
            self.statustexts.append(m.text)
            return
        parts = self._chunks.setdefault(m.id, [])
        parts.append(m.text)
        if len(m.text) < 50:
            self.statustexts.append("".join(self._chunks.pop(m.id)))

    def wait(self, msg_type: str, cond: Callable = lambda m: True, timeout: float = 5.0):
        return self.pump(timeout, until=lambda m: m.get_type() == msg_type and cond(m))

    def wait_heartbeat(self, timeout: float = 20.0):
        hb = self.wait("HEARTBEAT", lambda m: m.get_srcComponent() == 1 and m.type != mavlink.MAV_TYPE_GCS, timeout)
        if hb is not None:
            self.target = (hb.get_srcSystem(), hb.get_srcComponent())
        return hb

    def command(self, command: int, *params: float, timeout: float = 3.0):
        p = list(params) + [0.0] * (7 - len(params))
        self.conn.mav.command_long_send(self.target[0], self.target[1], command, 0, *p)
        return self.wait("COMMAND_ACK", lambda m: m.command == command, timeout)

    def latest(self, msg_type: str):
        return self.conn.messages.get(msg_type)

    def drain(self) -> None:
        while self.conn.recv_match(blocking=False) is not None:
            pass


NAN = math.nan


def poll(predicate, timeout_s: float, step_s: float = 0.02):
    """Poll ``predicate`` until it returns something truthy or ``timeout_s`` passes; returns its
    last value either way (the caller asserts on it, with its own message)."""
    t_end = time.monotonic() + timeout_s
    while time.monotonic() < t_end:
        value = predicate()
        if value:
            return value
        time.sleep(step_s)
    return predicate()
