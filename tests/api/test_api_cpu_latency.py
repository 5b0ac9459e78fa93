"""The server keeps idle CPUs quick to wake while the simulator flies (app/live/cpu_latency.py): a PM QoS
request on /dev/cpu_dma_latency held from the loop's start to the server's stop, its value from
GUSTGUARD_CPU_LATENCY_US ("off": none), a bad value a warning and the default, no permission a
line and no request. Whether the request lowers the loop's lateness is a benchmark's question
(bench/bench_load.py), not a test's."""
from __future__ import annotations

import logging
import os
import struct
from pathlib import Path

import pytest

from app.live.cpu_latency import (CPU_LATENCY_PATH, DEFAULT_CPU_LATENCY_US, current_cpu_latency_us, hold_cpu_latency,
                                  requested_latency_us)
from tests.support.dashboard_in_process import in_process_dashboard
from tests.support.dashboard_proc import ServerProcess


def _node_writable() -> bool:
    return os.path.exists(CPU_LATENCY_PATH) and os.access(CPU_LATENCY_PATH, os.W_OK)


def _holds_node(pid: int | str) -> bool:
    """Process ``pid`` has /dev/cpu_dma_latency open (the kernel keeps its request while it does)."""
    fd_dir = Path(f"/proc/{pid}/fd")
    for fd in fd_dir.iterdir():
        try:
            if os.readlink(fd) == CPU_LATENCY_PATH:
                return True
        except OSError:  # closed while we looked
            continue
    return False


@pytest.mark.parametrize("setting, expected", [(None, DEFAULT_CPU_LATENCY_US), ("", DEFAULT_CPU_LATENCY_US),
                                               ("off", None), (" OFF ", None), ("0", 0), ("50", 50)])
def test_the_setting_reads_as_microseconds_or_off(setting, expected):
    assert requested_latency_us(setting) == expected


@pytest.mark.parametrize("setting", ["fast", "-1", "1.5", "3000000000"])
def test_a_bad_setting_names_the_variable(setting):
    with pytest.raises(ValueError, match="GUSTGUARD_CPU_LATENCY_US"):
        requested_latency_us(setting)


def test_the_request_is_the_value_written_and_held_until_released(tmp_path):
    node = tmp_path / "cpu_dma_latency"
    node.write_bytes(b"")
    request, line = hold_cpu_latency("25", path=str(node))
    assert request is not None and request.latency_us == 25 and "25 µs" in line
    assert _holds_node_path(str(node))
    assert struct.unpack("i", node.read_bytes()) == (25,)  # a 32-bit integer, as the kernel reads it
    request.release()
    request.release()  # twice is harmless
    assert not _holds_node_path(str(node))


def _holds_node_path(path: str) -> bool:
    return any(os.readlink(fd) == path for fd in Path("/proc/self/fd").iterdir() if fd.is_symlink()
               and os.path.exists(fd))


def test_without_the_node_the_reason_is_said_and_nothing_is_held(tmp_path, caplog):
    caplog.set_level(logging.INFO, logger="app.live.cpu_latency")
    request, line = hold_cpu_latency("0", path=str(tmp_path / "absent"))
    assert request is None
    assert "not requested" in line and "No such file" in line
    assert line in caplog.text


def test_a_bad_setting_is_a_warning_and_the_default(tmp_path, caplog):
    node = tmp_path / "node"
    node.write_bytes(b"")
    request, _line = hold_cpu_latency("soon", path=str(node))
    try:
        assert request is not None and request.latency_us == DEFAULT_CPU_LATENCY_US
        assert "neither an integer" in caplog.text
    finally:
        request.release()


def test_off_asks_for_nothing(tmp_path):
    node = tmp_path / "node"
    node.write_bytes(b"")
    request, line = hold_cpu_latency("off", path=str(node))
    assert request is None and "off" in line and node.read_bytes() == b""


needs_node = pytest.mark.skipif(not _node_writable(), reason=f"{CPU_LATENCY_PATH} is not writable here (needs root)")


@needs_node
def test_the_kernel_takes_the_request_while_it_is_held():
    request, _line = hold_cpu_latency("0")
    try:
        assert request is not None
        assert current_cpu_latency_us() == 0  # the strictest request held: ours (or another's 0)
    finally:
        request.release()


@needs_node
def test_the_app_holds_the_request_from_start_to_stop():
    with in_process_dashboard() as client:
        assert client.get("/api/health").status_code == 200
        assert _holds_node("self")
    assert not _holds_node("self")


@needs_node
@pytest.mark.parametrize("setting, held", [(None, True), ("off", False)])
def test_a_real_server_on_the_simulator_holds_it_unless_turned_off(setting, held):
    env = {} if setting is None else {"GUSTGUARD_CPU_LATENCY_US": setting}
    srv = ServerProcess(env=env).start(timeout_s=240)
    try:
        assert _holds_node(srv.proc.pid) is held
        if held:
            assert current_cpu_latency_us() == 0
        scheduling = srv.get("/api/debug/loop")["scheduling"]  # what the server says it did
        assert any(("at most 0 µs" if held else "not requested") in line for line in scheduling), scheduling
    finally:
        srv.stop()
