"""The ground-side wind estimate of a stock airframe whose drag is not the dashboard's model:
``gustguard vehicle --stock --plant-drag-scale 0.5`` and ``2`` (subprocesses, real UDP on loopback) fly a
two-line survey in a steady 6 m/s wind. Before the second line the drag cannot be told from the wind
(the page says "bearing only; speed not yet calibrated"); after the two opposite lines the drag is
identified jointly with the wind and the estimate is valid, within 15 % in speed and 15° in bearing."""
from __future__ import annotations

import math

import pytest

from app.survey.planner import SurveyArea, plan_survey
from app.vehicles.mavlink_link.source import MavlinkSource
from tests.support.mavlink_support import VehicleProcess, free_udp_port, poll

WIND_M_S, FROM_DEG = 6.0, 60.0
SPEED_TOL, BEARING_TOL_DEG = 0.15, 15.0
# two 80 m lines from home (north, then back south) at 10 m and 5 m/s: ~16 s of steady flight each way; the
# first starts where the vehicle takes off, so nothing but the second line flies the other way
PLAN = plan_survey(SurveyArea(0.0, 80.0, 0.0, 5.0), altitude_m=10.0, speed_m_s=5.0)


def _bearing_error_deg(a: float, b: float) -> float:
    return (a - b + 180.0) % 360.0 - 180.0


@pytest.mark.slow
@pytest.mark.parametrize("drag_scale", ["0.5", "2"])
def test_a_survey_calibrates_the_drag_of_an_airframe_that_is_not_the_model(drag_scale):
    assert PLAN.lines and len(PLAN.lines) == 2
    port = free_udp_port()
    src = MavlinkSource(f"udpin:127.0.0.1:{port}")
    src.start()
    vehicle = VehicleProcess(port, "--stock", "--plant-drag-scale", drag_scale, "--turbulence", "constant",
                             "--wind-speed", str(WIND_M_S), "--gust", "0", "--wind-from", str(FROM_DEG),
                             "--seed", "3").start()
    try:
        assert src.wait_connected(30.0), vehicle.log()
        assert poll(lambda: src.home_from_vehicle and src.snapshot().link["gustguard_onboard"] is False, 20.0)
        st = src.start_mission(PLAN, "hold")
        assert st.state == "flying"
        seen_before = []  # the estimate while line 1 (or the climb before it) is flown

        def second_line_flown():
            s = src.snapshot()
            m, w = s.mission, s.wind_estimate
            if m is not None and m.line <= 1 and m.state == "flying" and w is not None:
                seen_before.append(w)
            return m is not None and m.state == "done" and s
        assert poll(second_line_flown, 150.0, 0.1), (src.snapshot().mission, vehicle.log()[-1500:])
        assert seen_before and all(w.calibrated is False and not w.valid for w in seen_before), seen_before[-3:]
        assert any(w.bearing_valid for w in seen_before)  # the bearing shows meanwhile
        assert seen_before[-1].calibration == "bearing only; speed not yet calibrated"
        s = poll(lambda: (w := src.snapshot().wind_estimate) is not None and w.valid and src.snapshot(), 15.0, 0.1)
        assert s, (src.snapshot().wind_estimate, src.ground_wind.calibration)
        w = s.wind_estimate
        assert w.calibrated and w.calibration.startswith("speed calibrated in flight"), w
        assert abs(w.speed_m_s - WIND_M_S) < SPEED_TOL * WIND_M_S, (w, src.ground_wind.calibration)
        assert abs(_bearing_error_deg(w.from_deg, FROM_DEG)) < BEARING_TOL_DEG, w
        # the drag scale found is this airframe's (per unit mass, against the nominal one)
        scale = src.ground_wind.calibration.scale
        assert abs(math.log(scale / float(drag_scale))) < math.log(1.3), scale
    finally:
        src.stop()
        vehicle.kill()
