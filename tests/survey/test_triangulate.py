"""Camera projection/rays, ray triangulation and the DEM check-point test."""
import math
from dataclasses import replace

import numpy as np
import pytest

from app.survey.camera import (Camera, Photo, Pose, camera_rotation, euler_to_matrix, pixel_ray,
                               project)
from app.survey.planner import SurveyArea, ideal_photos, plan_survey
from app.survey.triangulate import PixelNoise, check_points, dem_check, triangulate_rays
from sim.terrain import Terrain
from sim.terrain_config import TerrainConfig

CAM = Camera()
NO_NOISE = PixelNoise(base_px=0.0, blur_gain=0.0)


@pytest.fixture(scope="module")
def basin():
    return Terrain(TerrainConfig(seed=7))


@pytest.fixture(scope="module")
def survey(basin):
    plan = plan_survey()
    cps = check_points(basin, plan.area, n=224, seed=5)
    return plan, ideal_photos(plan), cps


# --- camera conventions ----------------------------------------------------

def test_euler_convention():
    R = euler_to_matrix((0.0, 0.0, math.pi / 2))
    assert np.allclose(R @ [1, 0, 0], [0, 1, 0])            # yaw 90: nose east
    R = euler_to_matrix((0.0, 0.1, 0.0))
    assert (R @ [1, 0, 0])[2] < 0                             # pitch up: nose up (-d)
    R = euler_to_matrix((0.1, 0.0, 0.0))
    assert (R @ [0, 1, 0])[2] > 0                             # roll right: right wing down
    phi, th, psi = 0.1, -0.2, 0.7
    Rx = np.array([[1, 0, 0], [0, math.cos(phi), -math.sin(phi)], [0, math.sin(phi), math.cos(phi)]])
    Ry = np.array([[math.cos(th), 0, math.sin(th)], [0, 1, 0], [-math.sin(th), 0, math.cos(th)]])
    Rz = np.array([[math.cos(psi), -math.sin(psi), 0], [math.sin(psi), math.cos(psi), 0], [0, 0, 1]])
    assert np.allclose(euler_to_matrix((phi, th, psi)), Rz @ Ry @ Rx)


def test_nadir_camera_axes():
    pose = Pose((0.0, 0.0, -80.0))
    uv, vis = project([0.0, 0.0, 0.0], pose, CAM)
    assert vis and np.allclose(uv, [2736.0, 1824.0])
    # east of the vehicle -> right of the image; north (forward) -> top of the image
    uv, _ = project([[0.0, 10.0, 0.0], [10.0, 0.0, 0.0]], pose, CAM)
    assert np.allclose(uv[0], [2736.0 + 3648.0 * 10 / 80, 1824.0])
    assert np.allclose(uv[1], [2736.0, 1824.0 - 3648.0 * 10 / 80])
    # yaw 90 deg (nose east): east is now forward, the top of the image
    uv, _ = project([0.0, 10.0, 0.0], Pose((0, 0, -80), (0, 0, math.pi / 2)), CAM)
    assert np.allclose(uv, [2736.0, 1824.0 - 456.0])
    # gimbal ignores roll and pitch, follows yaw
    g = CAM.with_mount("gimbal")
    tilted = Pose((0, 0, -80), (0.2, -0.1, 0.3))
    assert np.allclose(camera_rotation(tilted, g), camera_rotation(Pose((0, 0, -80), (0, 0, 0.3)), g))


def test_project_pixel_ray_round_trip():
    r = np.random.default_rng(0)
    for _ in range(20):
        pose = Pose(r.uniform(-50, 50, 3) + [0, 0, -80], r.uniform(-0.3, 0.3, 3) + [0, 0, r.uniform(-3, 3)])
        u = r.uniform(0, CAM.image_width_px, 50)
        v = r.uniform(0, CAM.image_height_px, 50)
        o, d = pixel_ray(u, v, pose, CAM)
        assert np.allclose(np.linalg.norm(d, axis=1), 1.0)
        pts = o + r.uniform(10, 200, 50)[:, None] * d
        uv, vis = project(pts, pose, CAM)
        assert vis.all()
        assert np.allclose(uv, np.c_[u, v], atol=1e-6)


def test_visibility_mask():
    pose = Pose((0.0, 0.0, -80.0))
    pts = [[0, 0, -100.0],       # above the camera: behind
           [0, 61.0, 0.0],       # just right of the image (half width 60 m)
           [41.0, 0.0, 0.0],     # just above the top edge (half height 40 m)
           [39.0, -59.0, 0.0]]   # inside, near a corner
    uv, vis = project(pts, pose, CAM)
    assert vis.tolist() == [False, False, False, True]
    assert np.all(np.isnan(uv[0]))


# --- least-squares ray intersection ----------------------------------------

def test_triangulate_intersecting_rays_exact():
    X = np.array([12.0, -7.0, 3.5])
    r = np.random.default_rng(1)
    C = X + r.uniform(-100, 100, (5, 3))
    D = (X - C) * r.uniform(0.1, 3.0, (5, 1))
    res = triangulate_rays(C, D)
    assert res.ok and res.n_rays == 5
    assert np.linalg.norm(res.point_ned - X) < 1e-9
    assert res.residual_rms_m < 1e-9


def test_triangulate_skew_lines_midpoint():
    res = triangulate_rays([[0, 0, 0], [0, 0, 1.0]], [[1, 0, 0], [0, 1, 0]])
    assert res.ok
    assert np.allclose(res.point_ned, [0, 0, 0.5])
    assert res.residual_rms_m == pytest.approx(0.5)
    assert res.max_angle_deg == pytest.approx(90.0)


def test_triangulate_refusals():
    with pytest.raises(ValueError, match="at least 2"):
        triangulate_rays([[0, 0, 0]], [[0, 0, 1]])
    with pytest.raises(ValueError):
        triangulate_rays(np.zeros((0, 3)), np.zeros((0, 3)))
    with pytest.raises(ValueError):
        triangulate_rays([[0, 0, 0], [1, 0, 0]], [[0, 0, 1]])
    with pytest.raises(ValueError):
        triangulate_rays([[0, 0, 0], [1, 0, 0]], [[0, 0, 1], [0, 0, 0]])
    par = triangulate_rays([[0, 0, 0], [1, 0, 0]], [[0, 0, 1], [0, 0, 1]])
    assert not par.ok and par.point_ned is None and "parallel" in par.reason
    # 0.5 deg apart: refused at the 1 deg default, accepted at 0.1 deg
    a = math.radians(0.5)
    C = [[0, 0, 0], [1, 0, 0]]
    D = [[0, 0, 1], [math.sin(a), 0, math.cos(a)]]
    assert not triangulate_rays(C, D).ok
    ok = triangulate_rays(C, D, min_angle_deg=0.1)
    assert ok.ok and np.all(np.isfinite(ok.point_ned))


# --- check points -------------------------------------------------------------

def test_check_points_spread_on_terrain(basin):
    area = SurveyArea()
    p = check_points(basin, area, n=224, seed=3)
    assert p.shape == (224, 3)
    assert np.array_equal(p, check_points(basin, area, n=224, seed=3))
    assert not np.array_equal(p, check_points(basin, area, n=224, seed=4))
    assert np.all(area.contains(p[:, 0], p[:, 1]))
    assert np.allclose(p[:, 2], -basin.height_m(p[:, 0], p[:, 1]))
    cn, ce = area.centre_ne
    quads = [np.sum((np.sign(p[:, 0] - cn) == sn) & (np.sign(p[:, 1] - ce) == se))
             for sn in (-1, 1) for se in (-1, 1)]
    assert min(quads) >= 45
    tri = SurveyArea.from_polygon([(0, 0), (300, 0), (0, 300)])
    q = check_points(basin, tri, n=50, seed=0)
    assert q.shape == (50, 3) and np.all(tri.contains(q[:, 0], q[:, 1]))
    with pytest.raises(ValueError):
        check_points(basin, area, n=0)


# --- DEM check ------------------------------------------------------------------

def test_exact_recovery_with_perfect_poses(basin, survey):
    plan, photos, cps = survey
    res = dem_check(photos, CAM, cps, noise=NO_NOISE)
    assert res.gaps == 0 and res.degenerate == 0 and res.valid.all()
    assert res.rmse_m <= 1e-6
    assert np.max(np.linalg.norm(res.error_ned, axis=1)) <= 1e-6
    assert res.n_views.min() >= 2


def test_exact_recovery_two_tilted_photos(basin):
    X = np.array([5.0, -3.0, -basin.height_m(5.0, -3.0)])
    photos = [Photo((-10.0, 2.0, -80.0), (0.05, -0.08, 0.3)),
              Photo((12.0, -4.0, -83.0), (-0.1, 0.04, 3.0))]
    res = dem_check(photos, CAM, X[None, :], noise=NO_NOISE)
    assert res.n_views.tolist() == [2]
    assert np.linalg.norm(res.estimated_ned[0] - X) <= 1e-6


def test_error_grows_with_logged_attitude_bias():
    """Three photos along one line, all logged with the same roll error d: the
    ray bundle turns about the flight line, so a point 80 m below it moves by
    2 H sin(d/2) ~ H tan(d)."""
    flat = Terrain.flat(0.0)
    X = np.array([[0.0, 0.0, 0.0]])
    errs = []
    for deg in (0.1, 0.25, 0.5, 1.0, 2.0):
        d = math.radians(deg)
        photos = [Photo((n, 0.0, -80.0), (0.0, 0.0, 0.0), logged_euler_rad=(d, 0.0, 0.0))
                  for n in (-20.0, 0.0, 20.0)]
        res = dem_check(photos, CAM, X, noise=NO_NOISE, terrain=flat)
        err = float(np.linalg.norm(res.error_ned[0]))
        assert err == pytest.approx(80 * math.tan(d), rel=0.02)
        errs.append(err)
    assert np.all(np.diff(errs) > 0)


def test_dem_rmse_grows_with_random_logged_attitude_error(survey):
    plan, photos, cps = survey
    rmse = []
    for deg in (0.0, 0.1, 0.25, 0.5, 1.0):
        r = np.random.default_rng(11)
        noisy = [replace(ph, logged_euler_rad=tuple(np.array(ph.true_euler_rad)
                                                    + math.radians(deg) * r.standard_normal(3)))
                 for ph in photos]
        rmse.append(dem_check(noisy, CAM, cps, seed=0).rmse_m)
    assert np.all(np.diff(rmse) > 0)
    assert rmse[0] < 0.05                                   # pixel noise only
    h_tan = 80 * math.tan(math.radians(0.5))
    assert 0.5 * h_tan < rmse[3] < 2.0 * h_tan              # measured ~1.0x


def test_pixel_noise_and_blur(survey):
    plan, photos, cps = survey
    sharp = dem_check(photos, CAM, cps, seed=0)
    again = dem_check(photos, CAM, cps, seed=0)
    assert sharp.rmse_m == again.rmse_m                     # deterministic
    assert 0.0 < sharp.rmse_m < 0.05
    shaky = [replace(ph, body_rate_rad_s=(0.6, -0.6, 0.0)) for ph in photos]  # ~3 px blur
    blurred = dem_check(shaky, CAM, cps, seed=0)
    assert blurred.rmse_m > 1.5 * sharp.rmse_m
    # rotation about the optical axis does not blur the image centre
    spin = [replace(ph, body_rate_rad_s=(0.0, 0.0, 2.0)) for ph in photos]
    assert dem_check(spin, CAM, cps, seed=0).rmse_m == pytest.approx(sharp.rmse_m)


def test_gaps_counted(basin):
    flat = Terrain.flat(0.0)
    photos = [Photo((0.0, 0.0, -80.0)), Photo((20.0, 0.0, -80.0))]
    pts = np.array([[10.0, 0.0, 0.0],      # seen by both
                    [-30.0, 0.0, 0.0],     # only the first photo (its footprint: n in [-40, 40])
                    [500.0, 500.0, 0.0]])  # outside all footprints
    res = dem_check(photos, CAM, pts, noise=NO_NOISE, terrain=flat)
    assert res.n_views.tolist() == [2, 1, 0]
    assert res.gaps == 2
    assert res.valid.tolist() == [True, False, False]
    assert np.all(np.isnan(res.estimated_ned[1:]))
    assert res.rmse_m < 1e-6                                # only over the valid point
    none = dem_check(photos, CAM, pts[2:], noise=NO_NOISE)
    assert none.gaps == 1 and none.rmse_m is None and none.vertical_rmse_m is None


def test_dem_check_validation(survey):
    plan, photos, cps = survey
    with pytest.raises(ValueError):
        dem_check(photos, CAM, np.zeros((0, 3)))
    with pytest.raises(ValueError):
        dem_check(photos, CAM, cps, min_views=1)
    with pytest.raises(ValueError):
        PixelNoise(base_px=-1)
