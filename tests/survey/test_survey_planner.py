"""Survey planner: textbook formulas, hand-counted layouts, validation."""
import math

import numpy as np
import pytest

from app.survey.planner import Camera, SurveyArea, ideal_photos, plan_survey


def test_camera_intrinsics_default():
    cam = Camera()
    assert cam.f_px == pytest.approx(3648.0)          # 8.8 / 13.2 * 5472
    assert cam.fy_px == pytest.approx(3648.0)         # square pixels
    assert (cam.cx_px, cam.cy_px) == (2736.0, 1824.0)
    assert cam.exposure_s == pytest.approx(1e-3)


def test_notes_numbers_at_80m():
    """operators.md section 4: GSD 2.19 cm, footprint 120 x 80 m, 20 m trigger, 42 m lines."""
    p = plan_survey(altitude_m=80, front_overlap=0.75, side_overlap=0.65)
    # hand: 13.2 mm * 80 m / (8.8 mm * 5472 px) = 0.021930 m/px
    assert p.gsd_cm_per_px == pytest.approx(100 * 13.2 * 80 / (8.8 * 5472), rel=1e-12)
    assert round(p.gsd_cm_per_px, 2) == 2.19
    assert p.footprint_across_m == pytest.approx(120.0)
    assert p.footprint_along_m == pytest.approx(80.0)
    assert p.trigger_distance_m == pytest.approx(20.0)
    assert p.line_spacing_m == pytest.approx(42.0)


def test_other_altitude_hand_computed():
    # 100 m, 80 / 70 %: GSD = 13.2*100/(8.8*5472) = 2.7412 cm; footprint 150 x 100;
    # trigger 100*0.2 = 20 m; spacing 150*0.3 = 45 m
    p = plan_survey(altitude_m=100, front_overlap=0.8, side_overlap=0.7)
    assert p.gsd_cm_per_px == pytest.approx(2.741228, rel=1e-6)
    assert p.footprint_across_m == pytest.approx(150.0)
    assert p.footprint_along_m == pytest.approx(100.0)
    assert p.trigger_distance_m == pytest.approx(20.0)
    assert p.line_spacing_m == pytest.approx(45.0)


def test_default_area_layout_by_hand():
    """400 m (north) x 300 m (east) at 80 m, 75/65 %, 5 m/s.
    Lines along north; n_lines = ceil(300/42) + 1 = 9, spanning 336 m centred
    -> east = -168, -126, ..., 168.  Per line ceil(400/20) + 1 = 21 photos
    from n = -200 to 200.  189 photos.  Length 9*400 + 8*42 = 3936 m -> 787.2 s."""
    p = plan_survey()
    assert p.line_axis == "north"
    assert p.line_count == 9
    assert p.photo_count == 189
    east = [ln[0][1] for ln in p.lines]
    assert east == pytest.approx([-168 + 42 * k for k in range(9)])
    for k, (s, e) in enumerate(p.lines):
        assert s[2] == e[2] == -80.0
        assert s[1] == pytest.approx(e[1])
        # alternating direction, first towards +north
        assert (e[0] - s[0]) == pytest.approx(400.0 if k % 2 == 0 else -400.0)
    assert p.line_yaws_rad[:2] == (0.0, math.pi)
    assert p.flight_length_m == pytest.approx(3936.0)
    assert p.flight_time_s == pytest.approx(787.2)
    assert len(p.waypoints) == 18
    assert p.waypoints[0] == p.lines[0][0] and p.waypoints[1] == p.lines[0][1]


def test_triggers_ordered_and_spaced_by_trigger_distance():
    p = plan_survey()
    pos = p.trigger_positions_ned()
    li = p.line_indices()
    assert np.all(np.diff(li) >= 0)
    assert [t.index for t in p.triggers] == list(range(p.photo_count))
    for k in range(p.line_count):
        pk = pos[li == k]
        assert len(pk) == 21
        assert pk[0] == pytest.approx(p.lines[k][0]) and pk[-1] == pytest.approx(p.lines[k][1])
        steps = np.linalg.norm(np.diff(pk, axis=0), axis=1)
        assert steps == pytest.approx(np.full(20, p.trigger_distance_m))
        # the front overlap the spacing actually gives
        assert 1 - steps / p.footprint_along_m == pytest.approx(np.full(20, 0.75))
    # side overlap between neighbouring lines
    east = np.array([ln[0][1] for ln in p.lines])
    assert 1 - np.diff(east) / p.footprint_across_m == pytest.approx(np.full(8, 0.65))
    # planned times follow the path at the planned speed
    times = np.array([t.time_s for t in p.triggers])
    assert np.all(np.diff(times) > 0)
    assert times[20] == pytest.approx(400 / 5.0)
    assert times[21] == pytest.approx((400 + 42) / 5.0)
    assert times[-1] == pytest.approx(p.flight_time_s)


def test_lines_follow_the_longer_axis_east():
    # 200 m north x 500 m east at 80 m: lines along east; ceil(200/42)+1 = 6 lines
    # (span 210 centred: north = -105..105), ceil(500/20)+1 = 26 photos each.
    area = SurveyArea(-100, 100, -250, 250)
    p = plan_survey(area)
    assert p.line_axis == "east"
    assert p.line_count == 6
    assert p.photo_count == 6 * 26
    assert [ln[0][0] for ln in p.lines] == pytest.approx([-105 + 42 * k for k in range(6)])
    assert p.lines[0][0][1] == pytest.approx(-250) and p.lines[0][1][1] == pytest.approx(250)
    assert p.lines[1][0][1] == pytest.approx(250)
    assert p.line_yaws_rad[0] == pytest.approx(math.pi / 2)
    assert p.line_yaws_rad[1] == pytest.approx(-math.pi / 2)


def test_non_divisible_length_is_centred():
    # 90 m x 50 m, at 80 m: width 50 -> ceil(50/42)+1 = 3 lines (span 84);
    # length 90 -> ceil(90/20)+1 = 6 triggers spanning 100 m, centred: -50..50
    area = SurveyArea(-45, 45, -25, 25)
    p = plan_survey(area)
    assert p.line_count == 3 and p.photo_count == 18
    assert p.lines[0][0][0] == pytest.approx(-50) and p.lines[0][1][0] == pytest.approx(50)
    assert [ln[0][1] for ln in p.lines] == pytest.approx([-42, 0, 42])


def test_polygon_area_clips_lines():
    # right triangle: (0,0), (400,0), (0,300) in (north, east); lines along north.
    area = SurveyArea.from_polygon([(0, 0), (400, 0), (0, 300)])
    p = plan_survey(area)
    rect = plan_survey(SurveyArea(0, 400, 0, 300))
    assert p.line_count == rect.line_count == 9
    assert p.photo_count < rect.photo_count
    for (s, e) in p.lines:
        c = min(max(s[1], 0.0), 300.0)
        length_inside = 400 * (1 - c / 300)
        assert abs(e[0] - s[0]) >= length_inside - 1e-9
        assert abs(e[0] - s[0]) < length_inside + p.trigger_distance_m
    assert area.contains(100, 100) and not area.contains(350, 250)


def test_ideal_photos_follow_plan():
    p = plan_survey()
    ph = ideal_photos(p)
    assert len(ph) == p.photo_count
    assert ph[0].true_position_ned == p.triggers[0].position_ned
    assert ph[0].logged_euler_rad == ph[0].true_euler_rad == (0.0, 0.0, 0.0)
    assert ph[21].true_euler_rad[2] == pytest.approx(math.pi)
    assert ph[21].velocity_ned_m_s[0] == pytest.approx(-5.0)
    assert ph[21].line_index == 1


@pytest.mark.parametrize("kwargs", [
    dict(front_overlap=0.96), dict(front_overlap=-0.1), dict(side_overlap=1.0),
    dict(altitude_m=0), dict(altitude_m=-80), dict(speed_m_s=0), dict(altitude_m=float("nan")),
])
def test_bad_plan_inputs_raise(kwargs):
    with pytest.raises(ValueError):
        plan_survey(**kwargs)


@pytest.mark.parametrize("kwargs", [
    dict(sensor_width_mm=0), dict(focal_mm=-1), dict(image_width_px=0), dict(image_height_px=10.5),
    dict(exposure_s=0), dict(mount="handheld"),
])
def test_bad_camera_raises(kwargs):
    with pytest.raises(ValueError):
        Camera(**kwargs)


def test_bad_area_raises():
    with pytest.raises(ValueError):
        SurveyArea(10, 10, 0, 100)
    with pytest.raises(ValueError):
        SurveyArea(0, 100, 50, -50)
    with pytest.raises(ValueError):
        SurveyArea(0, 100, 0, 100, polygon_ne=((0, 0), (200, 0), (0, 50)))   # outside rectangle
    with pytest.raises(ValueError):
        SurveyArea.from_polygon([(0, 0), (1, 1)])


def test_overlap_edges_accepted():
    assert plan_survey(front_overlap=0.0, side_overlap=0.95).line_spacing_m == pytest.approx(6.0)
