"""The structure-from-motion survey pipeline (issue 11): rolling-shutter camera, tie points,
COLMAP's bundle adjustment through pycolmap, the dense DEM.

Small blocks (3 strips, ~21 photos, a few hundred tie points) with ideal flight lines over the
river basin, so every test runs in seconds.
"""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from sim.terrain import Terrain
from sim.terrain_config import TerrainConfig

from tests.support.cli_in_process import run_cli

from app.survey.camera import Camera, Photo
from app.survey.dem import DemConfig, sfm_dem_check
from app.survey.pipeline import photo_motions
from app.survey.planner import SurveyArea, ideal_photos, plan_survey
from app.survey.rolling_shutter import (GimbalModel, constant_rate_motion, project_rolling, rs_distortion_px)
from app.survey.sfm import SfmConfig, adjust_block
from app.survey.tie_points import TiePointConfig, make_tie_points
from app.survey.triangulate import check_points

pytest.importorskip("pycolmap")

AREA = SurveyArea(-60.0, 60.0, -40.0, 40.0)
BOUNDS = (AREA.north_min_m, AREA.north_max_m, AREA.east_min_m, AREA.east_max_m)
NOISE_FREE = TiePointConfig(density_per_m2=0.02, outlier_fraction=0.0, keypoint_sigma_px=0.0, blur_gain=0.0)


@pytest.fixture(scope="module")
def terrain():
    return Terrain(TerrainConfig(seed=0))


@pytest.fixture(scope="module")
def checks(terrain):
    return check_points(terrain, AREA, n=224, seed=0)


def block(camera: Camera, still: bool = True, rates_deg_s: float = 0.0, seed: int = 1) -> list[Photo]:
    """Ideal photos of a small 3-strip block; ``rates_deg_s`` gives every photo a constant
    body rate of that size in a random direction; ``still`` = no velocity."""
    rng = np.random.default_rng(seed)
    out = []
    for p in ideal_photos(plan_survey(AREA, camera, 80.0)):
        w = rng.normal(size=3)
        w = math.radians(rates_deg_s) * w / np.linalg.norm(w)
        out.append(replace(p, body_rate_rad_s=tuple(w), velocity_ned_m_s=(0.0, 0.0, 0.0) if still else p.velocity_ned_m_s))
    return out


def run_block(photos, camera, terrain, checks, ties_cfg=NOISE_FREE, sfm_cfg=SfmConfig(), dem_noise=0.0):
    motions = photo_motions(photos, camera, GimbalModel(residual_deg=0.0))
    ties = make_tie_points(motions, camera, terrain, ties_cfg, seed=3)
    res = adjust_block(photos, camera, ties, sfm_cfg)
    dem = sfm_dem_check(motions, camera, res, terrain, BOUNDS, checks,
                        DemConfig(keypoint_sigma_px=dem_noise, blur_gain=0.0), seed=3)
    return ties, res, dem


def test_still_noise_free_block_recovers_poses_and_dem(terrain, checks):
    cam = Camera(readout_s=0.033)           # rolling shutter, but nothing moves
    gsd = cam.gsd_m(80.0)
    photos = block(cam)
    # logged poses a little off, as a start: the adjustment must pull them back
    rng = np.random.default_rng(0)
    noisy = [replace(p, logged_position_ned=tuple(np.asarray(p.true_position_ned) + rng.normal(0, 0.3, 3)),
                     logged_euler_rad=tuple(np.asarray(p.true_euler_rad) + rng.normal(0, 0.01, 3)))
             for p in photos]
    ties, res, dem = run_block(noisy, cam, terrain, checks, sfm_cfg=SfmConfig(gps_sigma_m=100.0, gps_vertical_sigma_m=100.0))
    assert len(ties.points_ned) > 300
    # the priors are weak (σ 100 m): the block floats; compare its shape after the best-fit similarity
    true_c = np.array([p.true_position_ned for p in photos])
    from app.survey.dem import apply_similarity, similarity_fit
    fit = apply_similarity(similarity_fit(res.centre_ned, true_c), res.centre_ned)
    assert np.max(np.linalg.norm(fit - true_c, axis=1)) < 0.25 * gsd
    assert res.reprojection_px < 0.05
    assert abs(res.focal_px - cam.f_px) / cam.f_px < 1e-3
    assert dem.relative_vertical_rmse_m < 0.25 * gsd
    assert dem.gaps == 0


def test_still_block_with_exact_priors_places_the_dem(terrain, checks):
    cam = Camera(readout_s=0.033)
    gsd = cam.gsd_m(80.0)
    _ties, res, dem = run_block(block(cam), cam, terrain, checks)
    true_c = np.array([p.true_position_ned for p in block(cam)])
    assert np.max(np.linalg.norm(res.centre_ned - true_c, axis=1)) < 0.5 * gsd
    assert dem.vertical_rmse_m < 0.25 * gsd
    assert dem.horizontal_rmse_m < 0.25 * gsd


@pytest.mark.parametrize("readout_s", [0.033, 0.074])
@pytest.mark.parametrize("axis", [0, 1])
def test_constant_body_rate_gives_f_omega_tau(readout_s, axis):
    cam = Camera(readout_s=readout_s)
    omega = math.radians(3.0)
    w = [0.0, 0.0, 0.0]
    w[axis] = omega
    ph = Photo(true_position_ned=(0.0, 0.0, -80.0), body_rate_rad_s=tuple(w), velocity_ned_m_s=(0.0, 0.0, 0.0))
    m = constant_rate_motion(ph, cam, readout_s + cam.exposure_s)
    expected = cam.f_px * omega * readout_s
    assert rs_distortion_px(m, cam, 80.0) == pytest.approx(expected, rel=0.05)
    # and in the image: a ground point on the last row, centre column, moved by f·ω·τ against
    # the global-shutter image of the first row (roll moves it across, pitch along the columns:
    # there the edge's sec² of the view angle adds to the shift, so the point is taken near the centre)
    v_frac = 0.999 if axis == 0 else 0.55
    x_cam = np.array([0.0, (v_frac * cam.image_height_px - cam.cy_px) / cam.fy_px, 1.0]) * 80.0
    from app.survey.camera import R_BODY_CAM
    X = R_BODY_CAM @ x_cam + np.array([0.0, 0.0, -80.0])
    pr = project_rolling(X[None, :], m, cam)
    still = constant_rate_motion(replace(ph, body_rate_rad_s=(0.0, 0.0, 0.0)), cam, readout_s + cam.exposure_s)
    pr0 = project_rolling(X[None, :], still, cam)
    moved = np.linalg.norm(pr.uv[0] - pr0.uv[0])
    assert moved == pytest.approx(cam.f_px * omega * (cam.exposure_s / 2 + readout_s * pr.uv[0, 1] / cam.image_height_px),
                                  rel=0.05)
    if axis == 0:
        assert moved == pytest.approx(expected, rel=0.05)


def test_global_shutter_shows_no_rate_dependence(terrain, checks):
    gs, rs = Camera(readout_s=0.0), Camera(readout_s=0.033)
    gsd = gs.gsd_m(80.0)
    fixed = SfmConfig(fixed_camera_params=True)
    rel = {}
    for name, cam in (("gs", gs), ("rs", rs)):
        for rate in (0.0, 5.0):
            ties, _res, dem = run_block(block(cam, rates_deg_s=rate), cam, terrain, checks, sfm_cfg=fixed)
            rel[name, rate] = dem.relative_vertical_rmse_m
            if name == "gs":
                assert np.max(ties.rs_shift_px) == 0.0
    assert rel["gs", 0.0] < 0.25 * gsd
    assert rel["gs", 5.0] < 0.25 * gsd                 # the rate does not matter with a global shutter
    assert rel["rs", 5.0] > 3.0 * max(rel["gs", 5.0], 0.1 * gsd)   # ... and does with a rolling one


def test_independent_gnss_noise_averages_common_bias_passes_through(terrain, checks):
    """Per-photo GNSS height noise σ 1.5 m: the DEM's offset is the block's mean of it (about
    σ/√21 here), not σ.  A common bias of all priors moves the whole DEM with it."""
    cam = Camera(readout_s=0.0)
    photos = block(cam)
    sigma_h, sigma_v = 0.3, 1.5
    # fixed camera parameters: a nadir block cannot tell its focal length from its height
    cfg = SfmConfig(fixed_camera_params=True, gps_sigma_m=sigma_h, gps_vertical_sigma_m=sigma_v)
    for seed in (5, 6):
        rng = np.random.default_rng(seed)
        err = rng.normal(0, 1, (len(photos), 3)) * (sigma_h, sigma_h, sigma_v)
        noisy = [replace(p, logged_position_ned=tuple(np.asarray(p.true_position_ned) + e))
                 for p, e in zip(photos, err)]
        _t, _r, dem = run_block(noisy, cam, terrain, checks, sfm_cfg=cfg)
        assert abs(dem.vertical_bias_m) < 0.35 * sigma_v
        assert abs(dem.vertical_bias_m + np.mean(err[:, 2])) < 0.2 * sigma_v   # the mean of the noise (d is down)
    bias = np.array([1.0, -1.0, 2.0])          # NED: 2 m down
    biased = [replace(p, logged_position_ned=tuple(np.asarray(p.true_position_ned) + bias)) for p in photos]
    _t, _r, dem_b = run_block(biased, cam, terrain, checks, sfm_cfg=cfg)
    # (the 1.4 m horizontal shift moves the sloping DEM a few cm vertically too)
    assert dem_b.vertical_bias_m == pytest.approx(-2.0, abs=0.15)
    assert dem_b.horizontal_rmse_m == pytest.approx(math.sqrt(2.0), abs=0.05)


def test_self_calibration_turns_rolling_shutter_into_a_height_error(terrain, checks):
    """The doming mechanism: with focal length free, the readout's systematic distortion is
    absorbed by the focal length, which scales the heights (fixed parameters do not)."""
    cam = Camera(readout_s=0.033)
    photos = block(cam, still=False)      # flying at 5 m/s: the readout's translation
    _t, free, dem_free = run_block(photos, cam, terrain, checks)
    _t, fixed, dem_fixed = run_block(photos, cam, terrain, checks, sfm_cfg=SfmConfig(fixed_camera_params=True))
    assert fixed.focal_px == cam.f_px
    assert abs(free.focal_px - cam.f_px) > 0.001 * cam.f_px
    assert abs(dem_free.vertical_bias_m) > 3.0 * abs(dem_fixed.vertical_bias_m)


def test_translation_correction_removes_the_translational_distortion(terrain, checks):
    cam = Camera(readout_s=0.033)
    photos = block(cam, still=False)
    fixed = SfmConfig(fixed_camera_params=True)
    _t, _r, plain = run_block(photos, cam, terrain, checks, sfm_cfg=fixed)
    _t, _r, corr = run_block(photos, cam, terrain, checks, sfm_cfg=replace(fixed, rs_correction="translation"))
    assert corr.relative_vertical_rmse_m < 0.5 * plain.relative_vertical_rmse_m


def test_bad_sfm_options_are_refused():
    with pytest.raises(ValueError, match="rs correction"):
        SfmConfig(rs_correction="rotation")
    with pytest.raises(ValueError, match="readout"):
        Camera(readout_s=-0.001)
    with pytest.raises(ValueError, match="tie-point density"):
        TiePointConfig(density_per_m2=0.0)


# --- the CLI ---------------------------------------------------------------------------------

@pytest.mark.parametrize("args", [
    ["--readout-ms", "-1"], ["--readout-ms", "nan"], ["--pipeline", "odm"], ["--rs-correction", "rotation"],
    ["--overlap", "0.75/0.65"], ["--overlap", "75/0.65"], ["--tie-points-per-m2", "0"],
])
def test_cli_bad_sfm_options_one_line(args, capsys):
    from app.cli.main import main
    try:
        rc = main(["survey", *args, "--plan-only", "--json"])
    except SystemExit as exc:      # argparse's refusals
        rc = exc.code
    out, err = capsys.readouterr()
    assert rc != 0 and out == ""
    assert len(err.strip().splitlines()) == 1, err
    assert "Traceback" not in err


def test_cli_overlap_in_percent_is_planned_as_percent(capsys):
    import json
    r = run_cli(capsys, "survey", "--overlap", "80/70", "--plan-only", "--json")
    assert r.returncode == 0, r.stderr
    cfg = json.loads(r.stdout)["config"]
    assert cfg["front_overlap"] == pytest.approx(0.80) and cfg["side_overlap"] == pytest.approx(0.70)


def test_cli_sfm_run_reports_the_issue_keys(capsys):
    import json
    r = run_cli(capsys, "survey", "--area", "60x40", "--altitude", "60", "--check-points", "40", "--seed", "1",
                "--compensation", "on", "--json")
    assert r.returncode == 0, r.stderr
    run = json.loads(r.stdout)["runs"][0]
    assert run["pipeline"] == "sfm"
    for key in ("dem_vertical_rmse_m", "dem_rmse_m", "dem_relative_vertical_rmse_m", "reprojection_px",
                "camera_rate_rms_deg_s", "rs_distortion_px_p95", "focal_error_pct", "photo_tilt_rms_deg", "gaps"):
        assert run[key] is not None, key
    assert 0.0 < run["reprojection_px"] < 3.0           # 0.5 px keypoint noise, a few outliers dropped
    assert run["rs_distortion_px_p95"] > 1.0             # 33 ms readout while flying at 5 m/s
    assert run["dem_relative_vertical_rmse_m"] <= run["dem_vertical_rmse_m"] + 1e-9
    assert run["tie_points"] > 50


def _survey_to_interrupt():
    """``gustguard survey`` of two runs (off, on: two worker processes) in a session of its own, with
    SIGINT's default action as from a terminal, even where this test runs in a background job that
    ignores SIGINT (an ignored signal stays ignored across exec, and Python then never raises it)."""
    import signal
    import subprocess
    import sys
    return subprocess.Popen([sys.executable, "-m", "app.cli.main", "survey", "--area", "200x100", "--json"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))


def _sig_bits(pid: int, tid: int, field: str) -> int:
    with open(f"/proc/{pid}/task/{tid}/status") as f:
        return int(next(line.split()[1] for line in f if line.startswith(field + ":")), 16)


def _children(pid: int) -> dict[str, str]:
    """pid -> command line of each child process of ``pid`` (the worker pool and the resource tracker)."""
    out = {}
    try:
        with open(f"/proc/{pid}/task/{pid}/children") as f:
            kids = f.read().split()
    except OSError:
        return out
    for c in kids:
        try:
            with open(f"/proc/{c}/cmdline") as f:
                out[c] = f.read().replace("\0", " ")
        except OSError:
            pass
    return out


def _has_pycolmap(pid: str) -> bool:
    with open(f"/proc/{pid}/maps") as f:
        return "pycolmap" in f.read()


def _catches_sigterm(pid: str) -> bool:
    """Whether the process's main thread would run a handler (glog's) on a SIGTERM now: it catches the
    signal and does not block it. (A worker's initializer imports pycolmap, which installs glog's
    handler, with SIGTERM blocked, and restores the default before it unblocks it: caught while blocked
    is that moment, and a SIGTERM then waits for the default.) One read of the status, both fields."""
    import signal
    bit = 1 << (signal.SIGTERM - 1)
    try:
        with open(f"/proc/{int(pid)}/task/{int(pid)}/status") as f:
            fields = dict(line.split(":", 1) for line in f if line.startswith(("SigCgt:", "SigBlk:")))
        return bool(int(fields["SigCgt"], 16) & bit) and not int(fields["SigBlk"], 16) & bit
    except (OSError, KeyError, ValueError):
        return False


def _assert_interrupted_cleanly(p, children) -> None:
    """Exit status 130, one line on stderr (no traceback from the survey or a worker), and no worker left."""
    import time
    out, err = p.communicate(timeout=120)
    assert p.returncode == 130, err
    assert "Traceback" not in err and err.strip().splitlines() == ["gustguard survey: interrupted"], err
    assert out == ""
    def gone(pid: str) -> bool:
        try:
            with open(f"/proc/{pid}/stat") as f:
                return f.read().split()[2] == "Z"
        except OSError:
            return True
    # the pool's workers are joined before exit; multiprocessing's resource tracker leaves a moment
    # after the parent, when it reads the end of its pipe
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline and not all(gone(c) for c in children):
        time.sleep(0.1)
    assert all(gone(c) for c in children), [c for c in children if not gone(c)]


@pytest.mark.slow
def test_ctrl_c_during_survey_exits_cleanly():
    """SIGINT to the process group (what a terminal's Ctrl-C does) while the two runs fly in
    their worker processes: exit status 130, one line on stderr, no traceback, no workers left."""
    import os
    import signal
    import time
    p = _survey_to_interrupt()
    children: dict[str, str] = {}
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and p.poll() is None:      # wait until the workers fly
        children = _children(p.pid)
        try:
            flying = (sum("spawn_main" in c for c in children.values()) >= 2
                      and not _sig_bits(p.pid, p.pid, "SigBlk") & (1 << (signal.SIGINT - 1)))
        except (OSError, StopIteration):
            flying = False
        if flying:
            break
        time.sleep(0.05)
    assert sum("spawn_main" in c for c in children.values()) >= 2, "the survey's worker processes never started"
    os.killpg(p.pid, signal.SIGINT)
    _assert_interrupted_cleanly(p, children)


@pytest.mark.slow
@pytest.mark.parametrize("when, delay_s", [
    ("tracker", 0.0),   # just before the pool: its resource tracker has started
    ("held", 0.0),      # while the parent spawns the workers (the tracker runs and its main thread blocks SIGINT:
                        # pool.py _sigint_held)
    ("worker", 0.0),    # as soon as the first worker exists
    ("worker", 0.1),    # ... and while the workers start (imports, unpickling) before their initializer
    ("worker", 0.5),
    ("worker", 1.5),
    ("pycolmap", 2.0),  # 2 s after a started worker loads pycolmap, whose import installs glog's SIGTERM handler
])
def test_ctrl_c_while_the_pool_starts_exits_cleanly(when, delay_s):
    """A Ctrl-C at any moment of the pool's start-up ends the survey as one while it flies does:
    never lost (the parent never ignores SIGINT; CI once saw a survey run on to exit 0), never a
    worker's traceback. The survey is watched without sleeping so that the moment is not missed;
    the parent's spawning lasts milliseconds, so where a loaded machine lets it pass unseen, the
    Ctrl-C still goes (after it) and a new survey is tried."""
    import os
    import signal
    import time
    sigint = 1 << (signal.SIGINT - 1)
    for _attempt in range(5):
        p = _survey_to_interrupt()
        children: dict[str, str] = {}
        ignored = hit = missed = False
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and p.poll() is None and not (hit or missed):
            try:
                ignored |= bool(_sig_bits(p.pid, p.pid, "SigIgn") & sigint)
                children = _children(p.pid)
                tracker = any("resource_tracker" in c for c in children.values())
                worker = any("spawn_main" in c for c in children.values())
                if when == "held":      # (glibc's pthread_create blocks every signal a moment too, as at import)
                    held = tracker and bool(_sig_bits(p.pid, p.pid, "SigBlk") & sigint)
                    hit, missed = held, worker and not held
                elif when == "pycolmap":
                    time.sleep(0.01)
                    hit = any(_has_pycolmap(c) and _sig_bits(int(c), int(c), "SigIgn") & sigint
                              for c, cmd in children.items() if "spawn_main" in cmd)
                else:
                    hit = worker if when == "worker" else tracker
            except (OSError, StopIteration):
                pass
        time.sleep(delay_s)
        glog = [c for c, cmd in _children(p.pid).items() if "spawn_main" in cmd and _catches_sigterm(c)]
        os.killpg(p.pid, signal.SIGINT)
        children.update(_children(p.pid))
        assert p.poll() is None or p.returncode == 130, "the survey ended before the Ctrl-C"
        _assert_interrupted_cleanly(p, children)
        assert not ignored, "the survey ignored SIGINT for a while: a Ctrl-C then is lost"
        assert not glog, "a worker catches SIGTERM (glog's stack trace when the pool is terminated)"
        if hit:
            return
    pytest.fail(f"the moment '{when}' was never seen in 5 surveys")


def test_flight_records_the_readout_motion_and_the_gimbal_attenuates_it():
    """A short survey flight in the seed's wind records the true motion over each readout;
    the gimbal's camera tilts (turns about axes across its optical axis) much less than the
    hard-mounted one, but not zero (finite bandwidth), and a stiffer gimbal less still.
    (It follows yaw, so rotation about the optical axis passes: not compared here.)"""
    from app.survey.mission import build_trajectory, fly_mission
    from app.survey.rolling_shutter import MOTION_COLUMNS
    from app.survey.config import SurveyConfig
    from app.survey.fly import build_vehicle

    def tilt_rate_rms(photos, cam, gimbal):
        w = np.array([m.mean_rate_rad_s(cam.readout_s + cam.exposure_s) for m in photo_motions(photos, cam, gimbal)])
        return float(np.degrees(np.sqrt(np.mean(w[:, 0] ** 2 + w[:, 1] ** 2))))

    rates = {}
    for bw in (5.0, 40.0):
        cfg = SurveyConfig(area_north_m=60, area_east_m=20, altitude_m=40, check_points=20, seed=2,
                           gimbal_bandwidth_hz=bw, readout_ms=33.0)
        plan = cfg.plan()
        mcfg = cfg.mission()
        traj = build_trajectory(plan, mcfg)
        mission = fly_mission(plan, build_vehicle(cfg, False, traj.start_ned), mcfg, traj)
        photos = mission.photos
        assert photos and all(p.motion is not None for p in photos)
        m = photos[0].motion
        assert m.shape[1] == len(MOTION_COLUMNS)
        assert m[0, 0] == pytest.approx(photos[0].time_s)
        assert m[-1, 0] - m[0, 0] >= 0.033 + cfg.exposure_s
        for mount in ("fixed", "gimbal"):
            rates[bw, mount] = tilt_rate_rms(photos, replace(cfg.camera(), mount=mount), GimbalModel(bw, 0.0))
    for bw in (5.0, 40.0):
        assert rates[bw, "fixed"] > 1.0                      # PID in the seed's wind: degrees per second
        assert 0.0 < rates[bw, "gimbal"] < 0.5 * rates[bw, "fixed"]
    assert rates[40.0, "gimbal"] < 0.5 * rates[5.0, "gimbal"]
