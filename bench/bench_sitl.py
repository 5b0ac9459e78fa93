"""The dashboard's MAVLink side against real firmware: a real ArduCopter SITL and a real PX4 SITL (SIH quad),
built once outside the project (../shared/notes/ardupilot-sitl.md, px4-sih.md). Not part of CI: it is
skipped (a line saying why, exit 0) when a SITL binary is not there.

For each firmware (ArduCopter with and without a camera, PX4 with and without one), through the very
code the dashboard's routes call (``MavlinkSource`` and its ``actions``):

1. an early mission upload, repeated every 2 s: what the vehicle answers after boot (NO_SPACE, silence)
   and when it first accepts one;
2. the vehicle actions: GUIDED (ArduPilot), arm (retried while the vehicle refuses, with its reasons),
   takeoff to 10 m and the time to get there, whether each answer was acknowledged and confirmed;
3. the camera check (CAM1_TYPE / TRIG_MODE), then a small live survey (two 80 m lines from home, 5 m/s):
   refused without a camera until confirmed; the start (with PX4's mission-mode retries), the mission
   followed to "done", the photos counted against the plan;
4. the ground-side wind estimate after each line (ArduCopter's SITL wind: ``--wind-speed`` from
   ``--wind-from``; PX4's SIH has no wind model): calibrated or not, its error, and ArduPilot's own WIND.

    python bench/bench_sitl.py [--only ardupilot|px4] [--arducopter BIN] [--px4-build DIR]
                               [--wind-speed 6] [--wind-from 60]

Paths default to the environment (GG_ARDUCOPTER, GG_PX4_BUILD), else /work/sitl/...; every SITL started
is stopped by its process group id.
"""
from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
from app.live.source import SourceUnavailable  # noqa: E402
from app.survey.planner import SurveyArea, plan_survey  # noqa: E402
from app.vehicles import mission_items as mi  # noqa: E402
from app.vehicles.mavlink_link import actions  # noqa: E402
from app.vehicles.mavlink_link.camera import CameraNotConfirmed  # noqa: E402
from app.vehicles.mavlink_link.mission_transfer import NotReady  # noqa: E402
from app.vehicles.mavlink_link.source import MavlinkSource  # noqa: E402

DEFAULT_ARDUCOPTER = "/work/sitl/ardupilot/build/sitl/bin/arducopter"
DEFAULT_PX4_BUILD = "/work/sitl/px4/build/px4_sitl_default"
PLAN = plan_survey(SurveyArea(0.0, 80.0, 0.0, 5.0), altitude_m=10.0, speed_m_s=5.0)
TAKEOFF_M = 10.0


def say(text: str) -> None:
    print(text, flush=True)


def poll(pred, timeout_s: float, step_s: float = 0.2):
    t_end = time.monotonic() + timeout_s
    while time.monotonic() < t_end:
        v = pred()
        if v:
            return v
        time.sleep(step_s)
    return pred()


class Sitl:
    """A SITL process in its own process group (stopped by that id)."""

    def __init__(self, args: list[str], cwd: str, env: dict | None = None, log_name: str = "sitl.log") -> None:
        self.log = open(Path(cwd) / log_name, "w")
        self.proc = subprocess.Popen(args, cwd=cwd, env=env, stdout=self.log, stderr=subprocess.STDOUT,
                                     stdin=subprocess.DEVNULL, start_new_session=True)
        self.t0 = time.monotonic()

    def stop(self) -> None:
        if self.proc.poll() is None:
            os.killpg(self.proc.pid, signal.SIGTERM)
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait(timeout=5)
        self.log.close()


def probe_early_upload(src: MavlinkSource, kind: str, sitl: Sitl, limit_s: float = 60.0) -> None:
    """A two-item mission uploaded at once and every 2 s until accepted: what the firmware answers after boot."""
    home = src.home_latlon or (0.0, 0.0, 0.0)
    h = mi.Home(*home)
    items = mi.survey_mission(PLAN, "hold", h, kind)[:3]
    items = mi.with_seq(items)
    answers = []
    t_end = time.monotonic() + limit_s
    while time.monotonic() < t_end:
        boot = (src.last_boot_ms or 0) * 1e-3
        try:
            src.mission.upload(items)
            answers.append(f"accepted at {boot:.1f} s after boot")
            break
        except NotReady as exc:
            answers.append(f"not ready at {boot:.1f} s ({exc})")
        except SourceUnavailable as exc:
            answers.append(f"refused at {boot:.1f} s ({exc})")
        time.sleep(2.0)
    say(f"  early uploads: {len(answers)} tries; first: {answers[0]}; last: {answers[-1]}")


def vehicle_actions(src: MavlinkSource, kind: str) -> bool:
    t0 = time.monotonic()
    reasons = []
    armed = None
    while time.monotonic() - t0 < 120.0:
        try:
            if kind == "ardupilot" and actions._mode_now(src) != "GUIDED":
                r = src.set_mode("GUIDED")
                say(f"  mode GUIDED: acknowledged {r.acknowledged}, confirmed {r.confirmed} {r.note}")
            armed = src.arm()
            break
        except actions.Refused as exc:
            if str(exc) not in reasons:
                reasons.append(str(exc))
            time.sleep(3.0)
        except SourceUnavailable as exc:
            reasons.append(f"unavailable: {exc}")
            time.sleep(3.0)
    boot = (src.last_boot_ms or 0) * 1e-3
    if armed is None:
        say(f"  arm: never accepted in 120 s; reasons: {reasons}")
        return False
    say(f"  arm: acknowledged {armed.acknowledged}, confirmed {armed.confirmed} at {boot:.0f} s after boot, "
        f"after {len(reasons)} refusals: {reasons[:3]}")
    t1 = time.monotonic()
    try:
        r = src.takeoff(TAKEOFF_M)
    except (actions.Refused, SourceUnavailable) as exc:
        say(f"  takeoff: refused: {exc}")
        return False
    up = poll(lambda: (src.altitude_m() or 0.0) > TAKEOFF_M - 0.5, 60.0)
    say(f"  takeoff {TAKEOFF_M:g} m: acknowledged {r.acknowledged}, confirmed (climbing) {r.confirmed} {r.note}; "
        f"{'reached' if up else 'NOT reached'} {src.altitude_m() or 0:.1f} m after {time.monotonic() - t1:.1f} s")
    return bool(up)


def _wind_line(src: MavlinkSource, truth) -> str:
    s = src.snapshot()
    w, v = s.wind_estimate, s.vehicle_wind
    parts = []
    if w is not None:
        err = ""
        if truth is not None:
            err = (f" (speed {100 * (w.speed_m_s - truth[0]) / truth[0]:+.0f} %, bearing "
                   f"{(w.from_deg - truth[1] + 180) % 360 - 180:+.0f}°)")
        parts.append(f"ours {w.speed_m_s:.1f} m/s from {w.from_deg:.0f}°{err} valid {w.valid}, {w.calibration}")
    if v is not None:
        parts.append(f"the autopilot's own {v.speed_m_s:.1f} m/s from {v.from_deg:.0f}°")
    return "; ".join(parts) or "no wind estimate"


def survey(src: MavlinkSource, camera: bool, truth) -> None:
    cam = src.camera_state()
    say(f"  camera check: present {cam.present} — {cam.text}")
    t0 = time.monotonic()
    try:
        st = src.start_mission(PLAN, "hold")
    except CameraNotConfirmed as exc:
        say(f"  survey refused until confirmed: {exc}")
        st = src.start_mission(PLAN, "hold", without_photos=True)
    except SourceUnavailable as exc:
        say(f"  survey NOT started: {exc}")
        return
    alerts = [a for a in src.alerts if "mission" in a or "Mission" in a or "not available" in a]
    say(f"  survey started in {time.monotonic() - t0:.1f} s: {st.state}, {st.lines} lines; {alerts[-4:]}")
    back = src.mission.download()
    frames = sorted({(b.command in mi.NAV_COMMANDS, b.frame) for b in back[mi.first_item(src.autopilot_kind):]})
    say(f"  read back {len(back)} items, (nav?, frame) {frames}; item 0 {back[0].command}/{back[0].frame}")
    line = -1
    t_end = time.monotonic() + 400.0
    while time.monotonic() < t_end:
        m = src.snapshot().mission
        if m is not None and m.line != line:
            line = m.line
            say(f"  line {m.line} of {m.lines} at {time.monotonic() - t0:.0f} s, photos {m.photos_taken}: "
                f"{_wind_line(src, truth)}")
        if m is not None and m.state in ("done", "aborted"):
            break
        time.sleep(0.5)
    m = src.snapshot().mission
    time.sleep(3.0)
    say(f"  survey {m.state} after {time.monotonic() - t0:.0f} s: photos {m.photos_taken} of {m.photos_planned} "
        f"planned ({'camera' if camera else 'no camera'}); {_wind_line(src, truth)}; "
        f"calibration {src.ground_wind.calibration.to_api()}")


def run_ardupilot(binary: Path, camera: bool, args) -> None:
    tree = binary.parents[3]
    defaults = tree / "Tools/autotest/default_params/copter.parm"
    say(f"ArduCopter SITL ({binary}), camera {'CAM1_TYPE 1 (servo)' if camera else 'none (CAM1_TYPE 0)'}, "
        f"wind {args.wind_speed:g} m/s from {args.wind_from:g}°")
    with tempfile.TemporaryDirectory(prefix="gg-arducopter-") as tmp:
        extra = Path(tmp) / "extra.parm"
        lines = [f"SIM_WIND_SPD {args.wind_speed:g}", f"SIM_WIND_DIR {args.wind_from:g}", "SIM_WIND_TURB 0",
                 f"CAM1_TYPE {1 if camera else 0}"]
        if camera:
            lines.append("SERVO9_FUNCTION 10")
        extra.write_text("\n".join(lines) + "\n")
        inst = 3
        sitl = Sitl([str(binary), "--model", "quad", "--speedup", "1", "-I", str(inst),
                     "--defaults", f"{defaults},{extra}"], tmp)
        src = MavlinkSource(f"tcp:127.0.0.1:{5760 + 10 * inst}")
        try:
            time.sleep(1.0)
            src.start()
            if not src.wait_connected(60.0):
                say("  no link in 60 s")
                return
            say(f"  connected {time.monotonic() - sitl.t0:.1f} s after start, boot {src.last_boot_ms} ms")
            probe_early_upload(src, "ardupilot", sitl)
            if vehicle_actions(src, "ardupilot"):
                survey(src, camera, (args.wind_speed, args.wind_from))
                r = src.set_mode("LAND")
                say(f"  LAND: acknowledged {r.acknowledged}, confirmed {r.confirmed}")
        finally:
            src.stop()
            sitl.stop()


def run_px4(build: Path, camera: bool, args) -> None:
    say(f"PX4 SITL SIH quad ({build}), camera {'TRIG_MODE 4' if camera else 'none (TRIG_MODE 0)'}; SIH has no wind")
    with tempfile.TemporaryDirectory(prefix="gg-px4-") as tmp:
        inst = 2
        env = {**os.environ, "PX4_SIM_MODEL": "sihsim_quadx", "PX4_SIMULATOR": "sihsim",
               "PX4_PARAM_TRIG_MODE": "4" if camera else "0", "PX4_PARAM_TRIG_INTERFACE": "3"}
        sitl = Sitl([str(build / "bin/px4"), "-d", "-i", str(inst), "-w", tmp, str(build / "etc")], tmp, env,
                    "px4-out.txt")
        src = MavlinkSource("udpin:127.0.0.1:14550")
        try:
            src.start()
            if not src.wait_connected(90.0):
                say("  no link in 90 s")
                return
            say(f"  connected {time.monotonic() - sitl.t0:.1f} s after start, system {src.link.target}")
            poll(lambda: src.home_from_vehicle, 60.0)
            probe_early_upload(src, "px4", sitl)
            if not vehicle_actions(src, "px4"):
                say("  (the survey starts from wherever the vehicle is: PX4 takes off with the mission's NAV_TAKEOFF)")
            survey(src, camera, None)
            r = src.land()
            say(f"  land: acknowledged {r.acknowledged}, confirmed {r.confirmed}")
        finally:
            src.stop()
            sitl.stop()
            for leftover in (f"/tmp/px4_lock-{inst}", f"/tmp/px4-sock-{inst}"):
                try:
                    os.unlink(leftover)
                except OSError:
                    pass


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--only", choices=("ardupilot", "px4"))
    p.add_argument("--arducopter", default=os.environ.get("GG_ARDUCOPTER", DEFAULT_ARDUCOPTER))
    p.add_argument("--px4-build", default=os.environ.get("GG_PX4_BUILD", DEFAULT_PX4_BUILD))
    p.add_argument("--camera", choices=("both", "with", "without"), default="both")
    p.add_argument("--wind-speed", type=float, default=6.0)
    p.add_argument("--wind-from", type=float, default=60.0)
    args = p.parse_args()
    cams = {"both": (True, False), "with": (True,), "without": (False,)}[args.camera]
    ran = 0
    if args.only in (None, "ardupilot"):
        binary = Path(args.arducopter)
        if binary.exists():
            for cam in cams:
                run_ardupilot(binary, cam, args)
                ran += 1
        else:
            say(f"ArduCopter SITL skipped: no {binary} (--arducopter or GG_ARDUCOPTER)")
    if args.only in (None, "px4"):
        build = Path(args.px4_build)
        if (build / "bin/px4").exists():
            for cam in cams:
                run_px4(build, cam, args)
                ran += 1
        else:
            say(f"PX4 SITL skipped: no {build}/bin/px4 (--px4-build or GG_PX4_BUILD)")
    say(f"{ran} SITL runs; load {os.getloadavg()[0]:.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
