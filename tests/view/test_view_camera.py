"""The 3D view's camera maths and arrow sizes (app/view/camera.py, app/view/scene.py), checked with
an independent pinhole projection of the pose they produce."""
from __future__ import annotations

import math

import numpy as np
import pytest

from app.view.camera import MODES, CameraDirector, chase_offset, map_pose
from app.view.scene import ARROW_MAX_OF_VIEW, WIND_FULL_M_S, arrow_length_m, scaled_arrow


def project(position, look_at, p, fov_rad: float, aspect: float, up=(0.0, 0.0, 1.0)):
    """NDC (x, y) and depth of ``p`` for a camera at ``position`` looking at ``look_at``."""
    f = np.asarray(look_at, float) - np.asarray(position, float)
    f /= np.linalg.norm(f)
    r = np.cross(f, up)
    r /= np.linalg.norm(r)
    u = np.cross(r, f)
    d = np.asarray(p, float) - np.asarray(position, float)
    depth = float(d @ f)
    t = math.tan(fov_rad / 2.0)
    return float(d @ r) / depth / (t * aspect), float(d @ u) / depth / t, depth


def corners(lo, hi):
    return [(x, y, z) for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]


@pytest.mark.parametrize("aspect", [1280 / 800, 1920 / 1080, 0.6])
@pytest.mark.parametrize("box", [((-10.0, -20.0, 0.0), (10.0, 20.0, 30.0)), ((-150.0, 40.0, -5.0), (250.0, 90.0, 60.0))])
def test_map_pose_frames_the_whole_box_from_above_and_fills_the_view(aspect, box):
    fov = math.radians(75.0)
    lo, hi = box
    position, look_at = map_pose(lo, hi, fov, aspect)
    ndc = [project(position, look_at, c, fov, aspect, up=(0.0, 1.0, 0.0)) for c in corners(lo, hi)]
    assert all(d > 0 for _x, _y, d in ndc)
    assert max(max(abs(x), abs(y)) for x, y, _d in ndc) <= 1.0  # all of it inside
    assert max(max(abs(x), abs(y)) for x, y, _d in ndc) > 0.8  # and framed on it, not a speck
    down = (np.asarray(look_at) - position) / np.linalg.norm(np.asarray(look_at) - position)
    assert down[2] < -0.99  # top-down (a slight tilt to the south keeps north up on the screen)
    assert down[1] > 0.0


def test_a_box_twice_as_big_does_not_fit_the_same_map_pose():
    """The check above can fail: the pose is tight to its box."""
    fov, aspect = math.radians(75.0), 1.6
    lo, hi = np.array((-10.0, -20.0, 0.0)), np.array((10.0, 20.0, 30.0))
    position, look_at = map_pose(lo, hi, fov, aspect)
    big = corners(lo * 2.0, hi * 2.0)
    assert max(max(abs(x), abs(y)) for x, y, _d in (project(position, look_at, c, fov, aspect, (0, 1, 0))
                                                    for c in big)) > 1.0


@pytest.mark.parametrize("v", [(5.0, 0.0, 0.0), (0.0, -5.0, 1.0), (-3.0, 4.0, 0.0)])
def test_the_chase_camera_sits_behind_the_flight_direction_and_above(v):
    off = chase_offset(v, 9.0, 30.0)
    assert math.isclose(np.linalg.norm(off), 9.0)
    assert math.isclose(off[2], 4.5)
    h = np.asarray(v[:2]) / np.linalg.norm(v[:2])
    assert np.dot(off[:2], h) < -0.99 * np.linalg.norm(off[:2])


def test_hovering_the_chase_camera_looks_north_east_from_the_south_west():
    off = chase_offset((0.1, 0.0, 0.0))
    assert off[0] < 0 and off[1] < 0 and off[2] > 0


def test_an_unknown_camera_mode_is_refused_and_the_default_is_follow():
    director = CameraDirector()
    assert director.mode(7) == "follow" and set(MODES) == {"follow", "map", "free"}
    with pytest.raises(ValueError, match="follow, map, free"):
        director.set_mode(7, "sideways")
    director.set_mode(7, "map")
    assert director.mode(7) == "map"
    director.forget(7)
    assert director.mode(7) == "follow"


@pytest.mark.parametrize("view_m", [3.0, 9.0, 120.0])
def test_arrows_scale_with_the_view_and_are_clamped(view_m):
    longest = ARROW_MAX_OF_VIEW * view_m
    assert arrow_length_m(WIND_FULL_M_S / 2, WIND_FULL_M_S, view_m) == pytest.approx(longest / 2)
    assert arrow_length_m(5 * WIND_FULL_M_S, WIND_FULL_M_S, view_m) == pytest.approx(longest)  # clamped
    assert arrow_length_m(float("nan"), WIND_FULL_M_S, view_m) == 0.0
    tail, head = scaled_arrow((0.0, 0.0, -10.0), (3.0, 4.0, 0.0), 100.0, WIND_FULL_M_S, view_m)
    assert np.linalg.norm(head - tail) == pytest.approx(longest)
    assert np.allclose((head - tail)[:2] / np.linalg.norm(head - tail), (0.6, 0.8))
