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
   ``--wind-from``; PX4's SIH has no wind model): calibrated or not, its error, and ArduPilot's own WIND;
5. (ArduCopter's first run, unless ``--no-signing``) MAVLink 2 signing as ``serve --mavlink-signing-key K
   --mavlink-signing-setup`` does it: the key given by SETUP_SIGNING over the trusted link (SERIAL0), the
   dashboard on the telemetry link (SERIAL1) signed throughout (its arm, PARAM_SET and the whole survey), a
   stranger without the key on SERIAL2 trying to arm and set a parameter, and SETUP_SIGNING once more while
   armed.

A RESULT line per run sums it up (mission state, photos taken / planned, the wind error after the two
lines, what signing showed).

    python bench/bench_sitl.py [--only ardupilot|px4] [--arducopter BIN] [--px4-build DIR]
                               [--wind-speed 6] [--wind-from 60] [--camera both|with|without]
                               [--no-signing] [--tlog-dir DIR]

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
from app.vehicles.mavlink_common import mavlink  # noqa: E402
from app.vehicles.mavlink_link.source import MavlinkSource  # noqa: E402
from app.vehicles.mavlink_link.telemetry import mavlink_text  # noqa: E402
from app.vehicles.mavlink_signing import setup_signing_message  # noqa: E402
from tests.support.mavlink_support import poll  # noqa: E402

DEFAULT_ARDUCOPTER = "/work/sitl/ardupilot/build/sitl/bin/arducopter"
DEFAULT_PX4_BUILD = "/work/sitl/px4/build/px4_sitl_default"
PLAN = plan_survey(SurveyArea(0.0, 80.0, 0.0, 5.0), altitude_m=10.0, speed_m_s=5.0)
TAKEOFF_M = 10.0


def say(text: str) -> None:
    print(text, flush=True)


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


def survey(src: MavlinkSource, camera: bool, truth) -> dict:
    """The camera check and the live two-line survey; what it ended with (mission state, photos, wind error)."""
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
        return {"mission": f"not started: {exc}"}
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
    w = src.snapshot().wind_estimate
    out = {"mission": m.state, "photos": f"{m.photos_taken}/{m.photos_planned}"}
    if w is not None and truth is not None:
        out["wind"] = (f"{100 * (w.speed_m_s - truth[0]) / truth[0]:+.0f} % speed, "
                       f"{(w.from_deg - truth[1] + 180) % 360 - 180:+.0f}° bearing, "
                       f"{'calibrated' if w.calibrated else 'NOT calibrated'}")
    return out


def _param_value(src: MavlinkSource, name: str, timeout_s: float = 5.0):
    """Ask ``src``'s vehicle for parameter ``name``; its PARAM_VALUE value, None without an answer."""
    sys_, comp = src.link.target
    t_asked = time.monotonic()
    src.io.send(mavlink.MAVLink_param_request_read_message(sys_, comp, name.encode(), -1))

    def answered():
        m = src.msg.get("PARAM_VALUE")
        return m is not None and src.msg_time["PARAM_VALUE"] >= t_asked and mavlink_text(m.param_id) == name
    return src.msg["PARAM_VALUE"].param_value if poll(answered, timeout_s, 0.05) else None


def _param_set(src: MavlinkSource, name: str, value: float) -> None:
    sys_, comp = src.link.target
    src.io.send(mavlink.MAVLink_param_set_message(sys_, comp, name.encode(), value, mavlink.MAV_PARAM_TYPE_REAL32))


def signing_check(src: MavlinkSource, stranger: MavlinkSource) -> dict:
    """With the key given over the trusted link: the vehicle signs on the telemetry link; a stranger without
    the key (another link) can neither arm nor set a parameter; the dashboard's signed PARAM_SET is taken."""
    out = {}
    signed = poll(lambda: src.snapshot().link["signing"].get("signed_in", 0) > 10, 10.0)
    sig = src.snapshot().link["signing"]
    out["vehicle signs"] = bool(signed)
    say(f"  signing on the telemetry link: {sig}")
    before = _param_value(src, "RTL_ALT")
    try:
        result = stranger.command_long(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (1.0,), timeout_s=4.0)
        out["stranger arm"] = f"ANSWERED (result {result}): signing not enforced"
    except actions.NotAcknowledged:
        out["stranger arm"] = "dropped (no COMMAND_ACK)"
    _param_set(stranger, "RTL_ALT", (before or 1500.0) + 700.0)
    time.sleep(1.5)
    after_stranger = _param_value(src, "RTL_ALT")
    out["stranger param"] = "dropped" if after_stranger == before else f"TAKEN ({before} -> {after_stranger})"
    _param_set(src, "RTL_ALT", (before or 1500.0) + 100.0)
    time.sleep(1.0)
    after_ours = _param_value(src, "RTL_ALT")
    out["signed param"] = (f"taken ({before:g} -> {after_ours:g})" if after_ours == (before or 1500.0) + 100.0
                           else f"NOT taken ({before} -> {after_ours})")
    say(f"  stranger (no key, another link): arm {out['stranger arm']}, PARAM_SET {out['stranger param']}; "
        f"the dashboard's signed PARAM_SET RTL_ALT: {out['signed param']}; stranger's link: "
        f"{stranger.snapshot().link['signing']}")
    return out


def setup_signing_when_armed(trusted: MavlinkSource, src: MavlinkSource) -> str:
    """SETUP_SIGNING with another key over the trusted link while armed: what the vehicle says there, and
    whether the dashboard's old key still works on the telemetry link."""
    marks = (trusted.alert_mark(), src.alert_mark())
    trusted.io.send(setup_signing_message(src.link.target, os.urandom(32)))

    def said():
        return [a for s, mark in zip((trusted, src), marks) for a in s.alerts_since(mark) if "signing" in a.lower()]
    texts = poll(said, 5.0)
    try:
        ack = src.command_long(mavlink.MAV_CMD_REQUEST_MESSAGE, (float(mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION),),
                               timeout_s=4.0)
        old_key = f"the old key still works (REQUEST_MESSAGE answered {ack})"
    except actions.NotAcknowledged:
        old_key = "the old key no longer works (no answer)"
    return f"{'; '.join(texts) if texts else 'nothing said'}; {old_key}"


def run_ardupilot(binary: Path, camera: bool, args, signing: bool = False) -> dict:
    """One ArduCopter SITL run. ``signing``: the key is given over the trusted link (SERIAL0, a USB cable on
    a real board, which ArduPilot always takes unsigned messages on) by the dashboard's
    ``--mavlink-signing-setup``, and the dashboard flies over SERIAL1 (the telemetry radio), signed; a
    stranger without the key listens on SERIAL2."""
    tree = binary.parents[3]
    defaults = tree / "Tools/autotest/default_params/copter.parm"
    say(f"ArduCopter SITL ({binary}), camera {'CAM1_TYPE 1 (servo)' if camera else 'none (CAM1_TYPE 0)'}, "
        f"wind {args.wind_speed:g} m/s from {args.wind_from:g}°{', signed link' if signing else ''}")
    result = {"firmware": "ArduCopter", "camera": camera, "signing": signing}
    with tempfile.TemporaryDirectory(prefix="gg-arducopter-") as tmp:
        extra = Path(tmp) / "extra.parm"
        # SIM_WIND_T 1: the same wind at every height (SITL's default square law gives 6 m/s only at 60 m:
        # 6·sqrt(10/60) = 2.4 m/s at the survey's 10 m, which the first run here measured, calibrated)
        lines = [f"SIM_WIND_SPD {args.wind_speed:g}", f"SIM_WIND_DIR {args.wind_from:g}", "SIM_WIND_TURB 0",
                 "SIM_WIND_T 1", f"CAM1_TYPE {1 if camera else 0}"]
        if camera:
            lines.append("SERVO9_FUNCTION 10")
        extra.write_text("\n".join(lines) + "\n")
        inst = 3
        port0 = 5760 + 10 * inst  # SERIAL0; SERIAL1 = +2, SERIAL2 = +3
        sitl = Sitl([str(binary), "--model", "quad", "--speedup", "1", "-I", str(inst),
                     "--defaults", f"{defaults},{extra}"], tmp)
        key = os.urandom(32) if signing else None
        trusted = MavlinkSource(f"tcp:127.0.0.1:{port0}", signing_key=key, signing_setup=True,
                                request_rates=False) if signing else None
        src = MavlinkSource(f"tcp:127.0.0.1:{port0 + 2 if signing else port0}", signing_key=key)
        stranger = MavlinkSource(f"tcp:127.0.0.1:{port0 + 3}", request_rates=False) if signing else None
        sources = [s for s in (trusted, src, stranger) if s is not None]
        try:
            time.sleep(1.0)
            if args.tlog_dir:
                src.set_tlog(Path(args.tlog_dir) / f"arducopter-{'cam' if camera else 'nocam'}.tlog")
            for s in sources:
                s.start()
                time.sleep(1.0)
            if not all(s.wait_connected(60.0) for s in sources):
                say(f"  no link in 60 s: {[s.link.state for s in sources]}")
                return result
            say(f"  connected {time.monotonic() - sitl.t0:.1f} s after start, boot {src.last_boot_ms} ms")
            if signing:
                result.update(signing_check(src, stranger))
            probe_early_upload(src, "ardupilot", sitl)
            if vehicle_actions(src, "ardupilot"):
                result["arm"] = "accepted" + (" (signed, on the telemetry link)" if signing else "")
                result.update(survey(src, camera, (args.wind_speed, args.wind_from)))
                if signing:
                    result["setup signing when armed"] = setup_signing_when_armed(trusted, src)
                    say(f"  SETUP_SIGNING while armed: {result['setup signing when armed']}")
                r = src.set_mode("LAND")
                say(f"  LAND: acknowledged {r.acknowledged}, confirmed {r.confirmed}")
            else:
                result["arm"] = "not armed"
        finally:
            for s in sources:
                s.stop()
            sitl.stop()
    return result


def run_px4(build: Path, camera: bool, args) -> dict:
    say(f"PX4 SITL SIH quad ({build}), camera {'TRIG_MODE 4' if camera else 'none (TRIG_MODE 0)'}; SIH has no wind")
    result = {"firmware": "PX4", "camera": camera}
    with tempfile.TemporaryDirectory(prefix="gg-px4-") as tmp:
        inst = 2
        env = {**os.environ, "PX4_SIM_MODEL": "sihsim_quadx", "PX4_SIMULATOR": "sihsim",
               "PX4_PARAM_TRIG_MODE": "4" if camera else "0", "PX4_PARAM_TRIG_INTERFACE": "3"}
        sitl = Sitl([str(build / "bin/px4"), "-d", "-i", str(inst), "-w", tmp, str(build / "etc")], tmp, env,
                    "px4-out.txt")
        src = MavlinkSource("udpin:127.0.0.1:14550")
        if args.tlog_dir:
            src.set_tlog(Path(args.tlog_dir) / f"px4-{'cam' if camera else 'nocam'}.tlog")
        try:
            src.start()
            if not src.wait_connected(90.0):
                say("  no link in 90 s")
                return result
            say(f"  connected {time.monotonic() - sitl.t0:.1f} s after start, system {src.link.target}")
            poll(lambda: src.home_from_vehicle, 60.0)
            probe_early_upload(src, "px4", sitl)
            if not vehicle_actions(src, "px4"):
                say("  (the survey starts from wherever the vehicle is: PX4 takes off with the mission's NAV_TAKEOFF)")
            result.update(survey(src, camera, None))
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
    return result


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--only", choices=("ardupilot", "px4"))
    p.add_argument("--arducopter", default=os.environ.get("GG_ARDUCOPTER", DEFAULT_ARDUCOPTER))
    p.add_argument("--px4-build", default=os.environ.get("GG_PX4_BUILD", DEFAULT_PX4_BUILD))
    p.add_argument("--camera", choices=("both", "with", "without"), default="both")
    p.add_argument("--wind-speed", type=float, default=6.0)
    p.add_argument("--wind-from", type=float, default=60.0)
    p.add_argument("--no-signing", dest="signing", action="store_false",
                   help="ArduCopter's first run without MAVLink signing (by default it is flown signed)")
    p.add_argument("--tlog-dir", help="keep the dashboard's MAVLink log of each SITL run here")
    args = p.parse_args()
    cams = {"both": (True, False), "with": (True,), "without": (False,)}[args.camera]
    ran = 0
    results = []
    if args.only in (None, "ardupilot"):
        binary = Path(args.arducopter)
        if binary.exists():
            for i, cam in enumerate(cams):
                results.append(run_ardupilot(binary, cam, args, signing=args.signing and i == 0))
                ran += 1
        else:
            say(f"ArduCopter SITL skipped: no {binary} (--arducopter or GG_ARDUCOPTER)")
    if args.only in (None, "px4"):
        build = Path(args.px4_build)
        if (build / "bin/px4").exists():
            for cam in cams:
                results.append(run_px4(build, cam, args))
                ran += 1
        else:
            say(f"PX4 SITL skipped: no {build}/bin/px4 (--px4-build or GG_PX4_BUILD)")
    for r in results:
        say("RESULT " + "; ".join(f"{k}: {v}" for k, v in r.items()))
    say(f"{ran} SITL runs; load {os.getloadavg()[0]:.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
