"""The one place pymavlink is imported, and the link I/O thread both MAVLink ends share.

MAVLink 2 is forced (``MAVLINK20`` must be set before mavutil picks its dialect; if
another import got there first, the dialect is reloaded as v2).

``MavlinkIO`` owns a pymavlink connection in ONE thread: it reads and parses every
incoming message, and writes what other threads queued with ``send()`` (a bounded queue
plus a wake-up pipe, so a sender never blocks and never touches the socket). pymavlink's
connection objects are not thread-safe (``mavudp.write`` iterates a set that ``recv``
grows), so nothing else may use ``io.conn``.
"""
from __future__ import annotations

import os
import queue
import select
import struct
import threading
import time
from typing import Callable, Optional, Sequence

from app.vehicles.mavlink_address import check_connection_string  # noqa: F401 (re-exported: its old home)

os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil  # noqa: E402

if getattr(mavutil.mavlink, "WIRE_PROTOCOL_VERSION", "1.0") != "2.0":
    mavutil.set_dialect(mavutil.current_dialect)
mavlink = mavutil.mavlink

OUTBOUND_QUEUE = 4096
SELECT_TIMEOUT_S = 0.02
TLOG_FLUSH_S = 0.25


class MavlinkIO:
    """One thread that reads and writes one MAVLink connection.

    ``on_messages(batch, now)`` is called in the I/O thread with every message parsed in
    one wake-up (never empty); ``on_tick(now)`` after each wake-up or timeout (~50 Hz at
    least). Both must return quickly. If the connection cannot be opened or fails, it is
    reopened every ``reopen_s``; ``on_status(text)`` reports that.
    """

    def __init__(self, connection: str, source_system: int, source_component: int,
                 on_messages: Callable[[list, float], None], on_tick: Optional[Callable[[float], None]] = None,
                 on_status: Optional[Callable[[str], None]] = None, name: str = "mavlink-io",
                 reopen_s: float = 1.0, udp_timeout_s: float = 0.0, signing_key: Optional[bytes] = None,
                 allow_unsigned: Optional[Callable] = None) -> None:
        self.connection = check_connection_string(connection)
        self.source_system = source_system
        self.source_component = source_component
        self._on_messages = on_messages
        self._on_tick = on_tick
        self._on_status = on_status
        self._name = name
        self._reopen_s = reopen_s
        self._udp_timeout_s = udp_timeout_s
        self._out: queue.Queue = queue.Queue(maxsize=OUTBOUND_QUEUE)
        self._wake_r, self._wake_w = os.pipe()
        os.set_blocking(self._wake_r, False)
        os.set_blocking(self._wake_w, False)
        self._stop = threading.Event()
        self._thread: Optional[threading.Thread] = None
        self.conn = None
        self.rx_messages = 0
        self.rx_bad = 0
        self.tx_messages = 0
        self.tx_dropped = 0
        self.tx_errors = 0
        self.open_error: Optional[str] = None
        self.opened = threading.Event()
        self._tlog = None  # a MAVLink .tlog of every message received and sent (see set_tlog)
        self._tlog_lock = threading.Lock()
        self._tlog_flushed = 0.0
        self.signing_key = signing_key  # MAVLink 2 signing (mavlink_signing): every message signed with it
        self._allow_unsigned = allow_unsigned
        self._new_signing_key: Optional[bytes] = None  # set_signing_key, applied on the I/O thread

    # -- lifecycle ------------------------------------------------------------
    def start(self) -> None:
        if self._thread is not None:
            return
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name=self._name, daemon=True)
        self._thread.start()

    def close(self) -> None:
        self._stop.set()
        self._wake()
        if self._thread is not None:
            self._thread.join(timeout=3.0)
            self._thread = None
        self._close_conn()
        for fd in (self._wake_r, self._wake_w):
            try:
                os.close(fd)
            except OSError:
                pass
        self._wake_r = self._wake_w = -1
        self.set_tlog(None)

    # -- any thread -----------------------------------------------------------
    def set_tlog(self, path: Optional[str]) -> None:
        """Write every message received and sent to ``path`` as a MAVLink telemetry log (.tlog: each
        message's bytes after a big-endian uint64 of Unix time in µs, as MAVProxy and QGC
        write it; readable with ``mavutil.mavlink_connection(path)``); None stops it. Flushed
        to the OS at least every TLOG_FLUSH_S."""
        new = open(path, "ab") if path is not None else None
        with self._tlog_lock:
            old, self._tlog = self._tlog, new
        if old is not None:
            old.close()

    def _write_tlog(self, batch: Sequence, now: float) -> None:
        with self._tlog_lock:
            f = self._tlog
            if f is None:
                return
            usec = int(time.time() * 1.0e6) & ~3
            stamp = struct.pack(">Q", usec)
            for m in batch:
                f.write(stamp + m.get_msgbuf())
            if now - self._tlog_flushed >= TLOG_FLUSH_S:
                f.flush()
                self._tlog_flushed = now

    def send(self, msg) -> bool:
        """Queue one message for sending; False (and counted) if the queue is full."""
        try:
            self._out.put_nowait(msg)
        except queue.Full:
            self.tx_dropped += 1
            return False
        self._wake()
        return True

    def send_many(self, msgs: Sequence) -> None:
        if not msgs:
            return
        for msg in msgs:
            try:
                self._out.put_nowait(msg)
            except queue.Full:
                self.tx_dropped += 1
        self._wake()

    def _wake(self) -> None:
        try:
            os.write(self._wake_w, b"x")
        except (BlockingIOError, OSError):
            pass

    # -- the I/O thread -------------------------------------------------------
    def _open(self) -> bool:
        try:
            kwargs = {"source_system": self.source_system, "source_component": self.source_component,
                      "autoreconnect": True}
            if self.connection.startswith("udpin:"):
                kwargs["udp_timeout"] = self._udp_timeout_s
            self.conn = mavutil.mavlink_connection(self.connection, **kwargs)
            self.conn.mav.robust_parsing = True
            self._sign()
            self.open_error = None
            self.opened.set()
            return True
        except Exception as exc:  # bad device, port in use, ...
            self.conn = None
            msg = f"cannot open MAVLink connection {self.connection}: {exc}"
            if msg != self.open_error and self._on_status is not None:
                self._on_status(msg)
            self.open_error = msg
            return False

    def _sign(self) -> None:
        """Sign every message (and check incoming signatures) with ``signing_key``, if there is one."""
        if self.signing_key is not None and self.conn is not None and self.conn.mav.signing.secret_key is None:
            self.conn.setup_signing(self.signing_key, sign_outgoing=True, allow_unsigned_callback=self._allow_unsigned)

    def set_signing_key(self, key: bytes) -> None:
        """Start signing with ``key`` (thread-safe; applied by the I/O thread before it next sends)."""
        self._new_signing_key = bytes(key)
        self._wake()

    def signing_mav(self):
        """The parser whose signing counters the link shows (None while closed)."""
        return None if self.conn is None else self.conn.mav

    def _close_conn(self) -> None:
        conn, self.conn = self.conn, None
        if conn is not None:
            try:
                conn.close()
            except Exception:
                pass

    def _run(self) -> None:
        while not self._stop.is_set():
            if self.conn is None and not self._open():
                if self._on_tick is not None:
                    self._on_tick(time.monotonic())
                self._stop.wait(self._reopen_s)
                continue
            try:
                self._service()
            except Exception as exc:  # link failure: report, reopen
                if self._on_status is not None:
                    self._on_status(f"MAVLink connection {self.connection} failed: {exc!r}; reopening")
                self._close_conn()
                self._stop.wait(self._reopen_s)

    def _service(self) -> None:
        conn = self.conn
        fd = getattr(conn, "fd", None)
        while not self._stop.is_set():
            self._flush()
            if fd is not None:
                try:
                    ready, _, _ = select.select([fd, self._wake_r], [], [], SELECT_TIMEOUT_S)
                except (ValueError, OSError):
                    raise
                if self._wake_r in ready:
                    try:
                        while os.read(self._wake_r, 4096):
                            pass
                    except (BlockingIOError, OSError):
                        pass
            else:
                time.sleep(0.002)
            batch = self._read_datagrams(conn) if isinstance(conn, mavutil.mavudp) else self._read_stream(conn)
            now = time.monotonic()
            if batch:
                self.rx_messages += len(batch)
                self._write_tlog(batch, now)
                self._on_messages(batch, now)
            if self._on_tick is not None:
                self._on_tick(now)

    def _read_stream(self, conn) -> list:
        batch = []
        while len(batch) < 500:
            m = conn.recv_msg()
            self._sign()  # (recv_msg may switch the protocol version, replacing the parser)
            if m is None:
                break
            if m.get_type() == "BAD_DATA":
                self.rx_bad += 1
                continue
            batch.append(m)
        return batch

    def _read_datagrams(self, conn) -> list:
        """UDP: parse each datagram on its own. pymavlink treats UDP as a byte stream, so a
        truncated or bogus frame would swallow the frames of the next datagrams; a datagram
        carries whole frames, so whatever is left over at its end is dropped."""
        batch = []
        mav = conn.mav
        for _ in range(500):
            data = conn.recv()
            if not data:
                break
            if conn.first_byte:
                conn.auto_mavlink_version(data)
                mav = conn.mav
                self._sign()  # a switch of protocol version replaces the parser (and its signing)
            msgs = mav.parse_buffer(data) or []
            if mav.buf_len():
                self.rx_bad += 1
                mav.buf = bytearray()
                mav.buf_index = 0
                mav.expected_length = mavlink.HEADER_LEN_V1 + 2
            for m in msgs:
                if m.get_type() == "BAD_DATA":
                    self.rx_bad += 1
                    continue
                conn.post_message(m)
                batch.append(m)
        return batch

    def _flush(self) -> None:
        conn = self.conn
        if self._new_signing_key is not None:
            self.signing_key, self._new_signing_key = self._new_signing_key, None
            conn.mav.signing.secret_key = None
            self._sign()
        sent = []
        while True:
            try:
                msg = self._out.get_nowait()
            except queue.Empty:
                break
            try:
                conn.mav.send(msg)  # packs it: msg.get_msgbuf() is now the bytes on the wire
                self.tx_messages += 1
                sent.append(msg)
            except Exception:  # a message that will not pack (bad field) must not kill the link
                self.tx_errors += 1
        if sent:
            self._write_tlog(sent, time.monotonic())
