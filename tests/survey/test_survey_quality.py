"""Per-photo quality (tilt, footprint shift, blur) and the survey summary."""
import math
from dataclasses import replace

import numpy as np
import pytest

from app.survey.camera import (Camera, Photo, Pose, footprint_centre, footprint_corners,
                               rotational_blur_px, translational_blur_px)
from app.survey.planner import ideal_photos, plan_survey
from app.survey.quality import (RUN_FIELDS, assess_survey, footprint_shift_m, photo_quality,
                                survey_quality, tilt_deg)
from app.survey.triangulate import PixelNoise, check_points
from sim.terrain import Terrain
from sim.terrain_config import TerrainConfig

CAM = Camera()
FLAT = Terrain.flat(0.0)


@pytest.fixture(scope="module")
def basin():
    return Terrain(TerrainConfig(seed=2))


def test_tilt_off_nadir():
    assert tilt_deg(Pose((0, 0, -80), (0, 0, 1.0)), CAM) == pytest.approx(0.0, abs=1e-6)
    assert tilt_deg(Pose((0, 0, -80), (math.radians(3), 0, 0.4)), CAM) == pytest.approx(3.0)
    phi, th = math.radians(4.0), math.radians(-3.0)
    expect = math.degrees(math.acos(math.cos(phi) * math.cos(th)))
    assert tilt_deg(Pose((0, 0, -80), (phi, th, 2.0)), CAM) == pytest.approx(expect)
    assert tilt_deg(Pose((0, 0, -80), (phi, th, 2.0)), CAM.with_mount("gimbal")) == pytest.approx(0.0, abs=1e-6)


@pytest.mark.parametrize("euler_deg", [(1, 0, 0), (0, 1, 0), (0, -5, 0), (-10, 0, 30),
                                       (3, 4, 120), (0.5, -0.5, -60)])
@pytest.mark.parametrize("height", [80.0, 120.0])
def test_footprint_shift_on_flat_is_h_tan_tilt(euler_deg, height):
    pose = Pose((13.0, -7.0, -height), tuple(math.radians(a) for a in euler_deg))
    a = math.radians(tilt_deg(pose, CAM))
    shift = footprint_shift_m(pose, CAM, FLAT)
    assert shift == pytest.approx(height * math.tan(a), rel=1e-6)
    c = footprint_centre(pose, CAM, FLAT)
    assert c[2] == pytest.approx(0.0, abs=1e-12)
    assert math.hypot(c[0] - 13.0, c[1] + 7.0) == pytest.approx(shift, rel=1e-12)


def test_footprint_shift_direction_and_notes_numbers():
    c = footprint_centre(Pose((0, 0, -80), (math.radians(1), 0, 0)), CAM, FLAT)
    # roll right (right wing down) swings the belly and the camera to the LEFT (west at yaw 0)
    assert c[1] < 0 and abs(c[0]) < 1e-9
    assert math.hypot(c[0], c[1]) == pytest.approx(1.40, abs=0.005)   # notes: 1 deg -> 1.40 m
    c = footprint_centre(Pose((0, 0, -80), (0, math.radians(5), 0)), CAM, FLAT)
    # nose up swings the camera forward; notes: 5 deg -> 7.0 m
    assert c[0] > 0 and c[0] == pytest.approx(7.0, abs=0.01)
    gimbal = CAM.with_mount("gimbal")
    assert footprint_shift_m(Pose((0, 0, -80), (0.1, 0.1, 0)), gimbal, FLAT) == pytest.approx(0.0, abs=1e-12)


def test_footprint_shift_level_on_basin_is_zero(basin):
    assert footprint_shift_m(Pose((10, 40, -80), (0, 0, 0.7)), CAM, basin) == pytest.approx(0.0, abs=1e-9)
    assert footprint_shift_m(Pose((10, 40, -80), (0.02, 0, 0.7)), CAM, basin) > 1.0


def test_footprint_corners_level():
    corners = footprint_corners(Pose((0, 0, -80)), CAM, FLAT)
    # top-left, top-right, bottom-right, bottom-left; top = forward (north at yaw 0)
    assert np.allclose(corners, [[40, -60, 0], [40, 60, 0], [-40, 60, 0], [-40, -60, 0]], atol=1e-9)
    turned = footprint_corners(Pose((0, 0, -80), (0, 0, math.pi / 2)), CAM, FLAT)
    assert np.allclose(turned[0], [60, 40, 0], atol=1e-9)   # forward = east


def test_rotational_blur():
    pose = Pose((0, 0, -80))
    # 0.5 rad/s * 1 ms * 3648 px
    assert rotational_blur_px((0.5, 0, 0), pose, CAM) == pytest.approx(1.824)
    assert rotational_blur_px((0, -0.5, 0), pose, CAM) == pytest.approx(1.824)
    assert rotational_blur_px((0.3, 0.4, 0), pose, CAM) == pytest.approx(1.824)
    assert rotational_blur_px((0, 0, 3.0), pose, CAM) == pytest.approx(0.0)   # about the optical axis
    # notes: 30 deg/s at 1/1000 s -> 1.9 px; 10 deg/s -> 0.64 px
    assert rotational_blur_px((math.radians(30), 0, 0), pose, CAM) == pytest.approx(1.91, abs=0.01)
    assert rotational_blur_px((0, math.radians(10), 0), pose, CAM) == pytest.approx(0.64, abs=0.01)
    slow = replace(CAM, exposure_s=1 / 500)
    assert rotational_blur_px((0.5, 0, 0), pose, slow) == pytest.approx(2 * 1.824)
    assert rotational_blur_px((0.5, 0.5, 0.0), pose, CAM.with_mount("gimbal")) == pytest.approx(0.0)


def test_translational_blur():
    pose = Pose((0, 0, -80))
    # notes: 10 m/s at 1/1000 s, GSD 2.19 cm -> 0.46 px
    gsd = 13.2 * 80 / (8.8 * 5472)
    assert translational_blur_px((10, 0, 0), pose, CAM, 80.0) == pytest.approx(10 * 1e-3 / gsd)
    assert 10 * 1e-3 / gsd == pytest.approx(0.456)
    assert translational_blur_px((0, 0, 3.0), pose, CAM, 80.0) == pytest.approx(0.0)
    q = photo_quality([Photo((0, 0, -80), velocity_ned_m_s=(0, 10, 0))], CAM, FLAT)[0]
    assert q.blur_translational_px == pytest.approx(0.456)
    assert q.range_m == pytest.approx(80.0)
    assert q.blur_px == 0.0


def test_photo_quality_per_photo(basin):
    ph = [Photo((0, 0, -80), (math.radians(2), 0, 0), body_rate_rad_s=(0.1, 0, 0)),
          Photo((0, 0, -80), (0, 0, 0)),
          Photo((0, 0, -80), (0, 0, 0), logged_euler_rad=(0.2, 0.2, 0))]   # logged error: no effect here
    q = photo_quality(ph, CAM, FLAT)
    assert q[0].tilt_deg == pytest.approx(2.0)
    assert q[0].footprint_shift_m == pytest.approx(80 * math.tan(math.radians(2)), rel=1e-6)
    assert q[0].blur_px == pytest.approx(0.3648)
    assert q[1].tilt_deg == q[2].tilt_deg == pytest.approx(0.0, abs=1e-6)
    assert q[2].footprint_shift_m == pytest.approx(0.0, abs=1e-9)


def test_survey_quality_fields_and_values(basin):
    plan = plan_survey()
    cps = check_points(basin, plan.area, n=224, seed=1)
    photos = ideal_photos(plan)
    q = survey_quality(photos, basin, CAM, cps, seed=0, noise=PixelNoise(0.0, 0.0))
    assert tuple(q) == RUN_FIELDS
    assert q["dem_rmse_m"] < 1e-6 and q["gaps"] == 0 and isinstance(q["gaps"], int)
    assert q["photo_tilt_rms_deg"] == pytest.approx(0.0, abs=1e-6)
    assert q["footprint_shift_rms_m"] == pytest.approx(0.0, abs=1e-6)
    assert q["blur_px_p95"] == 0.0

    # wind: true tilt and rates (logged exactly): tilt RMS, shifts and blur rise
    r = np.random.default_rng(0)
    windy = []
    for ph in photos:
        roll, pitch = np.radians(2.0) * r.standard_normal(2)
        windy.append(replace(ph, true_euler_rad=(roll, pitch, ph.true_euler_rad[2]),
                             logged_euler_rad=(roll, pitch, ph.true_euler_rad[2]),
                             body_rate_rad_s=tuple(0.3 * r.standard_normal(3))))
    sq = assess_survey(windy, basin, CAM, cps, seed=0)
    tilts = np.array([p.tilt_deg for p in sq.per_photo])
    assert sq.photo_tilt_rms_deg == pytest.approx(float(np.sqrt(np.mean(tilts ** 2))))
    assert 2.0 < sq.photo_tilt_rms_deg < 3.5                # ~2 deg per axis -> ~2.8 deg
    assert sq.footprint_shift_rms_m == pytest.approx(80 * math.tan(math.radians(sq.photo_tilt_rms_deg)), rel=0.15)
    blur = np.array([p.blur_px for p in sq.per_photo])
    assert sq.blur_px_p95 == pytest.approx(float(np.percentile(blur, 95)))
    assert sq.blur_px_p95 > 1.5
    run = sq.run_fields()
    assert run["dem_rmse_m"] < 0.1                          # exact logs: only pixel noise


def test_survey_quality_counts_gaps(basin):
    plan = plan_survey()
    cps = check_points(basin, plan.area, n=20, seed=1)
    far = np.array([[900.0, 900.0, -basin.height_m(900.0, 900.0)]])
    q = survey_quality(ideal_photos(plan), basin, CAM, np.vstack([cps, far]))
    assert q["gaps"] == 1
    # fly only the first line: points beyond its 120 m wide strip are gaps
    first = [ph for ph in ideal_photos(plan) if ph.line_index == 0]
    q1 = survey_quality(first, basin, CAM, cps)
    outside = np.abs(cps[:, 1] - plan.lines[0][0][1]) > 61.0
    assert q1["gaps"] >= int(outside.sum()) > 0


def test_survey_quality_validation(basin):
    with pytest.raises(ValueError):
        survey_quality([], basin, CAM, np.zeros((1, 3)))
    with pytest.raises(ValueError):
        Photo((0, 0))
    with pytest.raises(ValueError):
        Photo((0, 0, float("nan")))
    p = Photo((1, 2, -80), (0.1, 0, 0))
    assert p.logged_position_ned == (1.0, 2.0, -80.0) and p.logged_euler_rad == (0.1, 0.0, 0.0)
