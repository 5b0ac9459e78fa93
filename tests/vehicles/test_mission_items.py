"""A survey plan as MAVLink mission items (app/vehicles/mission_items.py): the items and their order,
positions back in NED, ArduPilot's home item 0, the path the layout measures against the planner's
flight length, and the QGC WPL file as pymavlink's own loader reads it."""
from __future__ import annotations

import math

import pytest
from pymavlink import mavwp

from app.survey.planner import SurveyArea, plan_survey
from app.vehicles import mission_items as mi
from app.vehicles.mavlink_vehicle.config import HOME_ALT_AMSL_M, HOME_LAT_DEG, HOME_LON_DEG

HOME = mi.Home(HOME_LAT_DEG, HOME_LON_DEG, HOME_ALT_AMSL_M)
PLAN = plan_survey(SurveyArea(-60.0, 60.0, -40.0, 40.0), altitude_m=40.0, speed_m_s=6.0)


def test_px4_mission_is_takeoff_speed_then_lines_with_the_camera_on_only_along_them():
    items = mi.survey_mission(PLAN, "hold", HOME, "px4")
    n = PLAN.line_count
    assert n >= 3 and len(items) == 2 + 4 * n + 1
    assert [it.seq for it in items] == list(range(len(items)))
    assert items[0].command == mi.NAV_TAKEOFF and items[0].z == PLAN.altitude_m
    assert items[1].command == mi.DO_CHANGE_SPEED and items[1].param2 == PLAN.speed_m_s
    for k, (start, end) in enumerate(PLAN.lines):
        wp0, cam_on, wp1, cam_off = items[2 + 4 * k: 6 + 4 * k]
        assert (wp0.command, cam_on.command, wp1.command, cam_off.command) == (
            mi.NAV_WAYPOINT, mi.DO_SET_CAM_TRIGG_DIST, mi.NAV_WAYPOINT, mi.DO_SET_CAM_TRIGG_DIST)
        assert cam_on.param1 == PLAN.trigger_distance_m and cam_on.param3 == 1.0 and cam_off.param1 == 0.0
        for wp, p in ((wp0, start), (wp1, end)):
            assert wp.frame == mi.FRAME_GLOBAL_RELATIVE_ALT_INT
            back = mi.item_ned(wp, HOME)
            assert math.dist(back, p) < 0.02, (back, p)  # degE7 is about 1 cm
    last = items[-1]
    assert last.command == mi.NAV_LOITER_UNLIM and math.dist(mi.item_ned(last, HOME), PLAN.lines[-1][1]) < 0.02
    assert not any(it.command == mi.NAV_RETURN_TO_LAUNCH for it in items)  # RTL-free: it stays up


def test_return_ends_at_the_first_line_start_and_ardupilot_has_home_at_item_0():
    px4_items = mi.survey_mission(PLAN, "return", HOME, "px4")
    assert [it.command for it in px4_items[-2:]] == [mi.NAV_WAYPOINT, mi.NAV_LOITER_UNLIM]
    for it in px4_items[-2:]:
        assert math.dist(mi.item_ned(it, HOME), PLAN.lines[0][0]) < 0.02
    ap = mi.survey_mission(PLAN, "return", HOME, "ardupilot")
    assert len(ap) == len(px4_items) + 1
    home = ap[0]
    assert home.frame == mi.FRAME_GLOBAL and home.z == HOME_ALT_AMSL_M
    assert (home.lat_deg, home.lon_deg) == pytest.approx((HOME_LAT_DEG, HOME_LON_DEG), abs=1e-7)
    assert [it.fields()[1:] for it in ap[1:]] == [it.fields()[1:] for it in px4_items]
    assert mi.first_item("ardupilot") == 1 and mi.first_item("px4") == 0


def test_layout_measures_the_planned_path_and_names_the_line_being_flown():
    items = mi.survey_mission(PLAN, "hold", HOME, "ardupilot")
    lay = mi.mission_layout(items, HOME, PLAN.speed_m_s)
    assert lay.lines == PLAN.line_count and lay.speed_m_s == PLAN.speed_m_s
    assert lay.path_length_m == pytest.approx(PLAN.flight_length_m, abs=0.1)
    ends = [s for s, it in enumerate(items) if it.command == mi.NAV_WAYPOINT and s > 0][1::2]  # each line's end
    assert [lay.line_of_item[s] for s in ends] == list(range(1, PLAN.line_count + 1))
    first_start = 3  # after home, takeoff and speed: line 1's start
    assert lay.line_of_item[first_start] == 0 and lay.line_of_item[1] == 0
    start = PLAN.lines[0][0]
    assert lay.remaining_m(first_start, start) == pytest.approx(lay.path_length_m, abs=0.02)  # degE7 rounding
    assert lay.remaining_m(lay.final_seq, PLAN.lines[-1][1]) == pytest.approx(0.0, abs=0.05)
    half = lay.remaining_m(ends[0], PLAN.lines[0][1])  # at the end of line 1
    assert half == pytest.approx(PLAN.flight_length_m - math.dist(*PLAN.lines[0]), abs=0.1)
    ret = mi.mission_layout(mi.survey_mission(PLAN, "return", HOME, "px4"), HOME)
    assert ret.path_length_m == pytest.approx(PLAN.flight_length_m + math.dist(PLAN.lines[-1][1], PLAN.lines[0][0]),
                                              abs=0.1)


def test_qgc_wpl_file_reads_back_through_pymavlink(tmp_path):
    items = mi.survey_mission(PLAN, "hold", HOME, "ardupilot")
    path = tmp_path / "survey.txt"
    path.write_text(mi.to_qgc_wpl(items))
    loader = mavwp.MAVWPLoader()
    assert loader.load(str(path)) == len(items)
    for it in items:
        w = loader.wp(it.seq)
        assert (w.seq, w.command) == (it.seq, it.command)
        assert w.frame == {mi.FRAME_GLOBAL_RELATIVE_ALT_INT: mi.FRAME_GLOBAL_RELATIVE_ALT}.get(it.frame, it.frame)
        assert (w.x, w.y, w.z) == pytest.approx((it.lat_deg, it.lon_deg, it.z), abs=1e-7)
        assert w.param1 == pytest.approx(it.param1)


def test_bad_requests_are_refused_with_the_reason():
    with pytest.raises(ValueError, match="end_action"):
        mi.survey_mission(PLAN, "land", HOME)
    with pytest.raises(ValueError, match="autopilot"):
        mi.survey_mission(PLAN, "hold", HOME, "inav")
    with pytest.raises(ValueError, match="no lines"):
        mi.survey_mission(object(), "hold", HOME)
    with pytest.raises(ValueError, match="home"):
        mi.survey_mission(PLAN, "hold", mi.Home(math.nan, 0.0))
