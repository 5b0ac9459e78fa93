"""sim.terrain: the synthetic river basin, bilinear heights, ray casting, mesh."""
import time

import numpy as np
import pytest

from sim.terrain import Terrain
from sim.terrain_config import TerrainConfig


@pytest.fixture(scope="module")
def basin():
    return Terrain(TerrainConfig(seed=3))


def test_reproducible_by_seed(basin):
    again = Terrain(TerrainConfig(seed=3))
    other = Terrain(TerrainConfig(seed=4))
    assert np.array_equal(basin.heights, again.heights)
    assert not np.allclose(basin.heights, other.heights)
    assert basin.river_centre_east_m(100.0) == again.river_centre_east_m(100.0)


def test_home_is_at_ground_level(basin):
    assert basin.height_m(0.0, 0.0) == pytest.approx(0.0, abs=1e-9)
    off = Terrain(TerrainConfig(seed=3, zero_at_home=False))
    assert off.height_m(0.0, 0.0) != pytest.approx(0.0, abs=1e-3)


def test_river_channel_lower_than_banks(basin):
    cfg = basin.config
    hw = 0.5 * cfg.channel_width_m
    n = np.linspace(-400, 400, 81)
    c = basin.river_centre_east_m(n)
    bed = basin.height_m(n, c)
    for side in (-1.0, 1.0):
        bank = basin.height_m(n, c + side * 1.6 * hw)
        assert np.all(bank - bed > 0.6 * cfg.channel_depth_m)
    # and the valley sides rise well above the floor
    assert np.all(basin.height_m(n, cfg.river_east_m + 400) > bed + 10)
    assert np.all(basin.height_m(n, cfg.river_east_m - 400) > bed + 10)


def test_relief_amplitude_scales_the_relief():
    plain = Terrain(TerrainConfig(seed=1, relief_amplitude_m=0.0))
    rough = Terrain(TerrainConfig(seed=1, relief_amplitude_m=4.0))
    d = rough.heights - plain.heights
    d -= d.mean()
    assert 2.0 < d.std() < 5.0


def test_bilinear_at_nodes_and_between(basin):
    i, j = 137, 221
    n = basin.north0_m + i * basin.cell_m
    e = basin.east0_m + j * basin.cell_m
    assert basin.height_m(n, e) == pytest.approx(basin.heights[i, j], abs=1e-12)
    H = basin.heights
    mid = 0.25 * (H[i, j] + H[i + 1, j] + H[i, j + 1] + H[i + 1, j + 1])
    assert basin.height_m(n + 0.5 * basin.cell_m, e + 0.5 * basin.cell_m) == pytest.approx(mid, abs=1e-12)
    assert isinstance(basin.height_m(1.0, 2.0), float)
    pts_n = np.array([[1.0, 2.0], [3.0, -4.0]])
    out = basin.height_m(pts_n, 5.0)
    assert out.shape == (2, 2)
    assert out[1, 0] == pytest.approx(basin.height_m(3.0, 5.0))
    # outside the grid: clamped to the edge
    assert basin.height_m(1e6, 0.0) == pytest.approx(basin.height_m(basin.north_max_m, 0.0))


def _random_rays(n, seed, max_off_nadir_deg=50.0):
    r = np.random.default_rng(seed)
    O = np.c_[r.uniform(-300, 300, n), r.uniform(-300, 300, n), r.uniform(-120, -60, n)]
    a = np.radians(r.uniform(0, max_off_nadir_deg, n))
    az = r.uniform(0, 2 * np.pi, n)
    D = np.c_[np.sin(a) * np.cos(az), np.sin(a) * np.sin(az), np.cos(a)]
    return O, D


def test_ray_hits_at_the_ground(basin):
    O, D = _random_rays(3000, 0)
    P, hit = basin.ray_intersect_many(O, D)
    assert hit.all()
    assert np.max(np.abs(P[:, 2] + basin.height_m(P[:, 0], P[:, 1]))) < 0.01
    # the hit is on the ray, in front of the origin
    t = np.einsum("ij,ij->i", P - O, D)
    assert np.all(t > 0)
    assert np.allclose(O + t[:, None] * D, P, atol=1e-9)
    # and it is the FIRST crossing: densely sampled points before it are above ground
    for k in range(0, 3000, 150):
        s = np.linspace(0, t[k] - 0.05, 400)
        q = O[k] + s[:, None] * D[k]
        assert np.all(q[:, 2] + basin.height_m(q[:, 0], q[:, 1]) < 0)


def test_scalar_ray_intersect_matches_batch(basin):
    O, D = _random_rays(5, 1)
    P, _ = basin.ray_intersect_many(O, D)
    for k in range(5):
        p = basin.ray_intersect(O[k], D[k] * 7.0)      # direction need not be unit
        assert p.shape == (3,)
        assert np.allclose(p, P[k], atol=1e-7)


def test_ray_misses(basin):
    up = basin.ray_intersect([0, 0, -80], [0, 0, -1])
    assert up is None
    level_high = basin.ray_intersect([0, 0, -basin.h_max_m - 10], [1, 0, 0])
    assert level_high is None
    underground = basin.ray_intersect([0, 0, 5.0], [0, 0, 1])
    assert underground is None
    outside = basin.ray_intersect([0, 0, -80], [1, 0, 1e-4])      # leaves the grid first
    assert outside is None
    P, hit = basin.ray_intersect_many([[0, 0, -80], [0, 0, -80]], [[0, 0, 1], [0, 0, -1]])
    assert hit.tolist() == [True, False]
    assert np.all(np.isnan(P[1]))
    with pytest.raises(ValueError):
        basin.ray_intersect([0, 0, -80], [0, 0, 0])


def test_grazing_ray_hits_hillside(basin):
    # a nearly horizontal ray towards the rising valley side (east) must hit it
    cfg = basin.config
    o = np.array([0.0, cfg.river_east_m, -basin.height_m(0.0, cfg.river_east_m) - 5.0])
    p = basin.ray_intersect(o, [0.0, 1.0, -0.01])
    assert p is not None
    assert p[1] > cfg.river_east_m + 0.5 * cfg.valley_floor_width_m
    assert abs(p[2] + basin.height_m(p[0], p[1])) < 0.01


def test_thin_ridge_is_not_skipped():
    # flat plain with a 10 m high, 4 m wide (one-cell tent) ridge along east = 0
    h = np.zeros((101, 201))
    h[:, 100] = 10.0
    t = Terrain.from_grid(h, -100.0, -200.0, 2.0)
    o = np.array([0.0, -50.0, -5.0])
    d = np.array([0.0, 1.0, 0.02])          # passes the ridge line at 4 m height, lands at e = 200
    p = t.ray_intersect(o, d)
    assert p is not None
    assert -2.0 < p[1] < 0.0                 # on the ridge's west face, not beyond it
    assert abs(p[2] + t.height_m(p[0], p[1])) < 0.01


def test_flat_terrain_intersection_is_exact():
    flat = Terrain.flat(height_m=3.0)
    o = np.array([1.0, 2.0, -83.0])
    d = np.array([0.3, -0.2, 1.0])
    p = flat.ray_intersect(o, d)
    assert np.allclose(p, o + 80.0 * d, rtol=0, atol=1e-12)
    assert p[2] == -3.0
    assert flat.height_m(123.4, -56.7) == 3.0


def test_thousands_of_rays_are_fast(basin):
    O, D = _random_rays(3000, 2, 45.0)
    basin.ray_intersect_many(O[:10], D[:10])
    t0 = time.perf_counter()
    _, hit = basin.ray_intersect_many(O, D)
    dt = time.perf_counter() - t0
    assert hit.all()
    assert dt < 0.5, f"3000 ray casts took {dt:.3f} s"


def test_mesh(basin):
    V, F = basin.mesh()
    assert V.shape == (basin.rows * basin.cols, 3)
    assert F.shape == (2 * (basin.rows - 1) * (basin.cols - 1), 3)
    assert F.min() == 0 and F.max() == V.shape[0] - 1
    k = 12345
    assert V[k, 2] == pytest.approx(-basin.height_m(V[k, 0], V[k, 1]), abs=1e-9)
    # normals point up (towards -d)
    nrm = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    assert np.all(nrm[:, 2] < 0)
    Vs, Fs = basin.mesh(stride=10)
    assert Vs.shape[0] == 51 * 51 and Fs.shape[0] == 2 * 50 * 50
    with pytest.raises(ValueError):
        basin.mesh(stride=0)


@pytest.mark.parametrize("kwargs", [
    dict(cell_m=0), dict(north_max_m=-600), dict(channel_width_m=-1), dict(relief_amplitude_m=-1),
    dict(cell_m=5000), dict(relief_waves=-2),
])
def test_bad_config_raises(kwargs):
    with pytest.raises(ValueError):
        TerrainConfig(**kwargs)


def test_from_grid_validation():
    with pytest.raises(ValueError):
        Terrain.from_grid(np.zeros((1, 5)), 0, 0, 1)
    with pytest.raises(ValueError):
        Terrain.from_grid(np.full((3, 3), np.nan), 0, 0, 1)
    t = Terrain.from_grid(np.array([[0.0, 1.0], [2.0, 3.0]]), 10.0, 20.0, 5.0)
    assert t.height_m(12.5, 22.5) == pytest.approx(1.5)
