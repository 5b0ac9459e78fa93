"""What the dashboard asks a vehicle to stream, per autopilot, and how it reads ArduPilot's WIND, as the real
firmware answered (bench/bench_sitl.py against ArduCopter 4.7 and PX4 SITLs):

- MISSION_CURRENT at 1 Hz from every vehicle: a real ArduCopter sends none unasked, and the live survey
  could not follow (or finish) its mission without it;
- the wind estimate each one has: WIND_COV from PX4 and from gustguard on board, WIND from a stock
  ArduPilot (which has no WIND_COV: asked, it answered DENIED and a STATUSTEXT at every request);
- an all-zero WIND (an ArduCopter that does not estimate the wind: all a real one sent in a 6 m/s SITL
  wind) is no reading; a real estimate is one.
"""
from __future__ import annotations

import pytest

from app.vehicles.mavlink_common import mavlink
from app.vehicles.mavlink_link.link_budget import LINK_BUDGET_B_S, TELEMETRY_SHARE, fitted_intervals, telemetry_b_s
from app.vehicles.mavlink_link.telemetry import ardupilot_wind_reading

M = mavlink


@pytest.mark.parametrize("kind", ["network", "radio"])
@pytest.mark.parametrize("autopilot, onboard, wind", [
    ("ardupilot", False, M.MAVLINK_MSG_ID_WIND), ("ardupilot", True, M.MAVLINK_MSG_ID_WIND_COV),
    ("px4", False, M.MAVLINK_MSG_ID_WIND_COV), ("px4", True, M.MAVLINK_MSG_ID_WIND_COV),
    (None, False, M.MAVLINK_MSG_ID_WIND_COV)])
def test_each_autopilot_is_asked_for_its_own_wind_and_the_mission_progress(kind, autopilot, onboard, wind):
    asked = fitted_intervals(kind, signed=False, onboard_debug=onboard, autopilot=autopilot)
    other = ({M.MAVLINK_MSG_ID_WIND, M.MAVLINK_MSG_ID_WIND_COV} - {wind}).pop()
    assert wind in asked and other not in asked
    assert asked[M.MAVLINK_MSG_ID_MISSION_CURRENT] == 1_000_000
    budget = LINK_BUDGET_B_S[kind]
    if budget is not None:  # a stock vehicle's within the radio's share (gustguard's GG_ streams: their floor)
        assert telemetry_b_s(asked) <= (TELEMETRY_SHARE if not onboard else 0.7) * budget * 1.001  # (µs rounding)


def test_an_all_zero_wind_is_no_reading_and_an_estimate_is_one():
    def reading(direction, speed, speed_z, age_s=0.0):
        msg = M.MAVLink_wind_message(direction, speed, speed_z)
        return ardupilot_wind_reading({"WIND": msg}, {"WIND": 100.0 - age_s}, 100.0)

    assert reading(-180.0, 0.0, 0.0) is None  # what a real stock ArduCopter sends
    speed, from_deg, valid = reading(-120.0, 5.5, 0.1)
    assert valid and speed == pytest.approx(5.5) and from_deg == pytest.approx(240.0)
    assert reading(60.0, 5.5, 0.0, age_s=10.0) is None  # stale
    assert reading(float("nan"), 5.5, 0.0)[2] is False
