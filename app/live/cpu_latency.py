"""Keep the CPUs out of their deep idle states while the simulator's loop flies (Linux PM QoS).

A CPU that idles between two ticks goes into an idle state it takes time to leave. On a virtual
machine that state is a halted vCPU which the host has to schedule again: the loop's thread,
woken on time by the kernel's timer, then starts its tick milliseconds late. Measured on this
project's 2-core Firecracker VM (``haltpoll`` idle driver): a lone simulator loop under SCHED_FIFO
had 1-second windows with a tick lateness p99 of 2–3.6 ms on an idle box, and 0.10–0.13 ms with a
request held; ``bench/bench_load.py`` with 20 hostile clients: worst 10 s window 2.2–4.0 ms without,
1.2–1.7 ms with (bench/RESULTS.md).

The request is the kernel's CPU latency QoS (Documentation/power/pm_qos_interface.rst): open
``/dev/cpu_dma_latency``, write the longest wake-up latency allowed (µs, a 32-bit integer), keep the
file open; closing it removes the request. 0 keeps idle CPUs polling: the loop's core answers at once,
at the cost of the power an idle core would have saved. Writing needs root (the node is root's, mode
0600); without it, or without the node (a container), the server says why in one line and flies on.
``GUSTGUARD_CPU_LATENCY_US`` sets the value (an integer ≥ 0) or ``off``.
"""
from __future__ import annotations

import dataclasses
import logging
import os
import struct

log = logging.getLogger(__name__)

CPU_LATENCY_PATH = "/dev/cpu_dma_latency"
CPU_LATENCY_ENV = "GUSTGUARD_CPU_LATENCY_US"
DEFAULT_CPU_LATENCY_US = 0  # idle CPUs poll: a woken loop thread runs at once
MAX_CPU_LATENCY_US = 2_000_000_000  # the kernel's "no constraint" default (a signed 32-bit value)


@dataclasses.dataclass
class CpuLatencyRequest:
    """A held request: the kernel keeps it while ``fd`` is open."""

    latency_us: int
    fd: int | None

    def release(self) -> None:
        if self.fd is not None:
            os.close(self.fd)
            self.fd = None


def requested_latency_us(setting: str | None) -> int | None:
    """The latency asked for by ``setting`` (the environment's, None: the default); None for "off".
    ValueError naming the problem for anything else."""
    if setting is None or setting.strip() == "":
        return DEFAULT_CPU_LATENCY_US
    text = setting.strip().lower()
    if text == "off":
        return None
    try:
        value = int(text)
    except ValueError:
        raise ValueError(f"${CPU_LATENCY_ENV}={setting!r} is neither an integer (µs) nor 'off'") from None
    if not 0 <= value <= MAX_CPU_LATENCY_US:
        raise ValueError(f"${CPU_LATENCY_ENV}={setting!r} is outside [0, {MAX_CPU_LATENCY_US}] µs")
    return value


def hold_cpu_latency(setting: str | None = None, path: str = CPU_LATENCY_PATH) -> tuple[CpuLatencyRequest | None, str]:
    """Ask the kernel to keep wake-ups under the latency ``setting`` asks for (default: the
    environment's ``GUSTGUARD_CPU_LATENCY_US``, else 0 µs) and keep the request until
    ``release()``. Returns (the request or None, the line said in the log): a bad setting is a
    warning and the default; no permission or no node, the reason and no request."""
    if setting is None:
        setting = os.environ.get(CPU_LATENCY_ENV)
    try:
        latency_us = requested_latency_us(setting)
    except ValueError as exc:
        log.warning("%s: using %d µs", exc, DEFAULT_CPU_LATENCY_US)
        latency_us = DEFAULT_CPU_LATENCY_US
    if latency_us is None:
        line = f"CPU wake-up latency: not requested (${CPU_LATENCY_ENV}=off)"
        log.info(line)
        return None, line
    try:
        fd = os.open(path, os.O_WRONLY)
    except OSError as exc:
        line = (f"CPU wake-up latency: not requested ({path}: {exc.strerror}; needs root and the node); "
                "idle CPUs may wake the loop late")
        log.info(line)
        return None, line
    try:
        os.write(fd, struct.pack("i", latency_us))
    except OSError as exc:
        os.close(fd)
        line = f"CPU wake-up latency: not requested (writing {path}: {exc.strerror})"
        log.info(line)
        return None, line
    line = f"CPU wake-up latency: at most {latency_us} µs while the loop flies ({path})"
    log.info(line)
    return CpuLatencyRequest(latency_us, fd), line


def current_cpu_latency_us(path: str = CPU_LATENCY_PATH) -> int | None:
    """The kernel's CPU latency target now (the strictest request held; MAX_CPU_LATENCY_US: none),
    or None when it cannot be read here."""
    try:
        with open(path, "rb") as f:
            return struct.unpack("i", f.read(4))[0]
    except (OSError, struct.error):
        return None
