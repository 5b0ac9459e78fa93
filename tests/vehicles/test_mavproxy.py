"""Interoperability: MAVProxy (PyPI ``mavproxy``), driven non-interactively through a
pseudo-terminal, connects to ``gustguard vehicle``, sees a PX4 quadrotor, downloads and sets
parameters (a refused value is reported back), arms and takes off.

MAVProxy is a heavy optional test dependency (~1.4 GB with vtk/opencv/matplotlib):
the test skips when it is not installed.
"""
from __future__ import annotations

import importlib.util
import os
import pty
import re
import select
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

from app.control.params import PARAM_SPECS

from app.survey.planner import SurveyArea, plan_survey
from app.vehicles import mission_items as mi
from app.vehicles.mavlink_vehicle.config import HOME_ALT_AMSL_M, HOME_LAT_DEG, HOME_LON_DEG
from tests.support.mavlink_support import VehicleProcess, free_udp_port

MAVPROXY = shutil.which("mavproxy.py") or str(Path(sys.executable).with_name("mavproxy.py"))
pytestmark = [pytest.mark.mavproxy, pytest.mark.slow,
              pytest.mark.skipif(importlib.util.find_spec("MAVProxy") is None or not Path(MAVPROXY).exists(),
                                 reason="MAVProxy is not installed (pip install mavproxy; heavy, optional)")]
ANSI = re.compile(rb"\x1b\[[0-9;?]*[A-Za-z]")


class MavproxyTerminal:
    """mavproxy.py on a pty: send command lines, wait for text in its output."""

    def __init__(self, port: int, workdir: Path, modules: str = "link,param,cmdlong,arm,mode") -> None:
        env = dict(os.environ, HOME=str(workdir), TERM="dumb")
        master, slave = pty.openpty()
        self.master = master
        self.proc = subprocess.Popen(
            [sys.executable, MAVPROXY, f"--master=udpin:127.0.0.1:{port}", f"--state-basedir={workdir}",
             f"--default-modules={modules}"],
            stdin=slave, stdout=slave, stderr=slave, cwd=workdir, env=env, close_fds=True, start_new_session=True)
        os.close(slave)
        self.out = b""

    def read(self, seconds: float) -> None:
        t_end = time.monotonic() + seconds
        while time.monotonic() < t_end:
            r, _, _ = select.select([self.master], [], [], 0.05)
            if r:
                try:
                    self.out += os.read(self.master, 65536)
                except OSError:
                    return

    def text(self) -> str:
        return ANSI.sub(b"", self.out).decode("utf-8", "replace")

    def expect(self, pattern: str, timeout: float, since: int = 0) -> re.Match:
        t_end = time.monotonic() + timeout
        while True:
            m = re.search(pattern, self.text()[since:])
            if m:
                return m
            if time.monotonic() > t_end or self.proc.poll() is not None:
                raise AssertionError(f"MAVProxy did not print {pattern!r}; output:\n{self.text()[-3000:]}")
            self.read(0.1)

    def command(self, line: str, expect: str, timeout: float = 5.0) -> re.Match:
        mark = len(self.text())
        os.write(self.master, line.encode() + b"\n")
        return self.expect(expect, timeout, since=mark)

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout=5)
        os.close(self.master)


def test_mavproxy_connects_reads_parameters_and_arms(tmp_path):
    port = free_udp_port()
    vehicle = VehicleProcess(port, "--seed", "4", log_dir=tmp_path).start()
    mp = MavproxyTerminal(port, tmp_path)
    try:
        mp.expect(r"Detected vehicle 1:1", 30.0)
        # the MAVFTP NAK makes MAVProxy fall back to PARAM_REQUEST_LIST at once
        t0 = time.monotonic()
        mp.expect(rf"Received {len(PARAM_SPECS)} parameters", 15.0)  # the GG_* parameters of the one spec
        assert time.monotonic() - t0 < 8.0
        mp.command("status HEARTBEAT", r"HEARTBEAT \{type : 2, autopilot : 12")  # a PX4 quadrotor
        mp.command("param show GG_COMP_EN", r"GG_COMP_EN\s+1\.0")
        os.write(mp.master, b"param set GG_OBS_H 25\n")  # MAVProxy prints nothing when it is accepted
        mp.read(1.0)
        mp.command("param show GG_OBS_H", r"GG_OBS_H\s+25\.0")
        mp.command("param set GG_OBS_C 9", r"GG_OBS_C refused")  # out of range: the vehicle says why
        mp.command("param show GG_OBS_C", r"GG_OBS_C\s+1\.0")
        mp.command("arm throttle", r"COMPONENT_ARM_DISARM: ACCEPTED")
        mp.expect(r"ARMED", 5.0)
        # takeoff (PX4 semantics: param7 is AMSL; home is 55 m AMSL, so 60 = 5 m up)
        mp.command("long NAV_TAKEOFF 0 0 0 0 0 0 60", r"NAV_TAKEOFF: ACCEPTED")
        mp.expect(r"takeoff complete", 15.0)
        assert "param GG_OBS_H = 25" in vehicle.log() and "armed" in vehicle.log()
    finally:
        mp.close()
        vehicle.kill()


def test_mavproxy_uploads_a_mission_file_and_flies_it(tmp_path):
    """``wp load`` of a QGC WPL 110 file (a small survey, ArduPilot numbering: item 0 = home), ``wp list``
    reads it back, ``mode auto`` + ``arm throttle`` fly it; the camera's CAMERA_FEEDBACK counts the photos."""
    plan = plan_survey(SurveyArea(-10.0, 10.0, -2.5, 2.5), altitude_m=10.0, speed_m_s=4.0)
    items = mi.survey_mission(plan, "hold", mi.Home(HOME_LAT_DEG, HOME_LON_DEG, HOME_ALT_AMSL_M), "ardupilot")
    wpl = tmp_path / "survey.txt"
    wpl.write_text(mi.to_qgc_wpl(items))
    port = free_udp_port()
    # ready for missions at once: the NO_SPACE a real ArduCopter answers in its first seconds (emulated, 2 s by
    # default) is the dashboard's to retry (tests/vehicles/test_mavlink_link_firmware.py), not MAVProxy's `wp load`
    vehicle = VehicleProcess(port, "--autopilot", "ardupilot", "--prearm-delay", "0", "--mission-ready-delay", "0",
                             "--seed", "6", log_dir=tmp_path).start()
    mp = MavproxyTerminal(port, tmp_path, modules="link,param,cmdlong,arm,mode,wp")
    try:
        mp.expect(r"Detected vehicle 1:1", 30.0)
        mp.read(2.0)  # let it learn the vehicle type before mode names are used
        mp.command(f"wp load {wpl}", rf"Sent all {len(items)} waypoints", 20.0)
        assert "mission of %d items accepted" % len(items) in _wait_log(vehicle, "items accepted")
        mp.command("wp list", rf"Saved {len(items)} waypoints", 20.0)  # downloaded (and written to way.txt)
        mp.command("mode auto", r"AUTO>", 10.0)
        mp.command("arm throttle", r"ARMED", 10.0)
        mp.expect(r"Mission: \d+ LoitUnlim", 90.0)  # the last item (a real ArduCopter never calls a loiter done)
        m = mp.command("status CAMERA_FEEDBACK", r"img_idx : (\d+)", 5.0)
        assert abs(int(m.group(1)) - plan.photo_count) <= 1, (m.group(0), plan.photo_count)
    finally:
        mp.close()
        vehicle.kill()


def _wait_log(vehicle: VehicleProcess, text: str, timeout_s: float = 5.0) -> str:
    t_end = time.monotonic() + timeout_s
    while text not in vehicle.log() and time.monotonic() < t_end:
        time.sleep(0.1)
    return vehicle.log()
