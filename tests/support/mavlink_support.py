"""Helpers for the MAVLink tests and benchmark: free UDP ports, a ``gustguard vehicle``
subprocess, and a small single-threaded pymavlink ground station."""
from __future__ import annotations

import heapq
import math
import os
import random
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Callable, Optional

from app.vehicles.mavlink_common import mavlink, mavutil

REPO = Path(__file__).resolve().parents[2]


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

    def discard(self) -> None:
        """Drop what has arrived unread, unparsed (a backlog a loaded machine's parser would take seconds
        to get through: a command's answer is then read as it comes)."""
        try:
            while self.conn.port.recv(65536):
                pass
        except (BlockingIOError, OSError):
            pass


def item_msg(it, target=(1, 1)):
    """MISSION_ITEM_INT of a ``mission_items.MissionItem``."""
    return mavlink.MAVLink_mission_item_int_message(target[0], target[1], it.seq, it.frame, it.command, 0,
                                                    it.autocontinue, it.param1, it.param2, it.param3, it.param4,
                                                    it.x, it.y, it.z, 0)


def upload(gcs: Gcs, items, timeout_s: float = 10.0):
    """The ground side of an upload: MISSION_COUNT, then each requested item; the vehicle's MISSION_ACK."""
    items = list(items)
    gcs.send(mavlink.MAVLink_mission_count_message(1, 1, len(items), 0))
    t_end = time.monotonic() + timeout_s
    while time.monotonic() < t_end:
        m = gcs.pump(t_end - time.monotonic(), until=lambda m: m.get_type() in ("MISSION_REQUEST_INT", "MISSION_ACK"))
        if m is None:
            break
        if m.get_type() == "MISSION_ACK":
            return m
        gcs.send(item_msg(items[m.seq]))
    return None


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


class RadioRelay:
    """A telemetry radio between a vehicle (udpout to ``port``) and a ground station listening on ``to_port``:
    each direction carries at most ``rate_b_s`` bytes a second (a queue of ``queue_b`` bytes before it, the
    rest dropped, as a SiK radio's buffer), loses ``loss`` of the datagrams at random and delivers them
    ``latency_s`` late; every second it tells the ground its RADIO_STATUS (system 51, as a SiK radio)."""

    def __init__(self, to_port: int, rate_b_s: float = 5000.0, loss: float = 0.05, latency_s: float = 0.1,
                 queue_b: int = 4096, seed: int = 1) -> None:
        self._rng = random.Random(seed)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.005)
        self.port = self.sock.getsockname()[1]
        self.ground = ("127.0.0.1", to_port)
        self.vehicle_addr = None
        self.rate_b_s, self.loss, self.latency_s, self.queue_b = rate_b_s, loss, latency_s, queue_b
        self._free_at = {"down": 0.0, "up": 0.0}  # when each direction's air time is free again
        self._due: list = []  # (delivery time, n, data, address)
        self._n = 0
        self.offered_b = {"down": 0, "up": 0}  # what came in to be carried (down: vehicle → ground)
        self.delivered_b = {"down": 0, "up": 0}
        self.dropped = {"down": 0, "up": 0}
        self._enc = mavlink.MAVLink(None, srcSystem=51, srcComponent=68)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _carry(self, way: str, data: bytes, to) -> None:
        now = time.monotonic()
        self.offered_b[way] += len(data)
        backlog_b = max(0.0, self._free_at[way] - now) * self.rate_b_s
        if backlog_b + len(data) > self.queue_b or self._rng.random() < self.loss:
            self.dropped[way] += 1
            return
        self._free_at[way] = max(now, self._free_at[way]) + len(data) / self.rate_b_s
        self._n += 1
        heapq.heappush(self._due, (self._free_at[way] + self.latency_s, self._n, data, to, way))

    def _run(self) -> None:
        status_at = 0.0
        while not self._stop.is_set():
            try:
                data, addr = self.sock.recvfrom(65536)
                if addr == self.ground:
                    if self.vehicle_addr is not None:
                        self._carry("up", data, self.vehicle_addr)
                else:
                    self.vehicle_addr = addr
                    self._carry("down", data, self.ground)
            except (socket.timeout, OSError):
                pass
            now = time.monotonic()
            while self._due and self._due[0][0] <= now:
                _, _, data, to, way = heapq.heappop(self._due)
                self.delivered_b[way] += len(data)
                self.sock.sendto(data, to)
            if now - status_at >= 1.0:
                status_at = now
                msg = mavlink.MAVLink_radio_status_message(180, 170, 50, 40, 35, sum(self.dropped.values()) % 65535, 0)
                self.sock.sendto(msg.pack(self._enc), self.ground)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        self.sock.close()
