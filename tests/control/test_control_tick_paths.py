"""Every Python flight path flies the one tick driver (app/control/tick_driver.py): the same start and
the same reference give the same flight to the bit, through the dashboard's loop (with and without
an injected sensor fault, with a survey), the live survey, the batch survey tick by tick and the
compiled survey loop."""
from __future__ import annotations

import math

import numpy as np

from app.control.firmware import FlightController
from app.live.flight import LoopConfig, SimFlightLoop
from app.survey.mission import fly_mission
from app.survey.config import SurveyConfig
from app.vehicles.sim_vehicle import SimVehicle


def _twin(loop: SimFlightLoop) -> SimVehicle:
    """A vehicle built as the loop builds its own (same simulator configuration, gains, setpoint)."""
    fc = FlightController(gains=loop.gains, observer=loop.config.observer)
    fc.setpoint = loop.vehicle.fc.setpoint
    return SimVehicle(loop.vehicle.sim.config, fc)


def test_the_dashboard_loop_flies_the_driver_tick_with_its_sensor_fault_as_the_override():
    loop = SimFlightLoop(LoopConfig(seed=5))  # not started: its ticks are flown here, one by one
    twin = _twin(loop)
    nan_roll = lambda m: m._replace(roll_rad=math.nan)  # noqa: E731
    for k in range(1500):
        if k == 1000:
            loop.inject_sensor_fault("roll_rad", math.nan, duration_s=0.02)
            twin.fc.wind_estimate()  # the loop's answer to the command is a snapshot: it reads the wind estimate
        loop._tick()
        loop._collect_alerts()
        twin.tick(override=nan_roll if 1000 <= k < 1020 else None)
    np.testing.assert_array_equal(loop.vehicle.sim.state, twin.sim.state)
    np.testing.assert_array_equal(loop.vehicle.fc.x, twin.fc.x)
    assert loop.gains == twin.fc.gains and not loop.gains["comp_en"]  # the fault turned it off in both
    alerts = loop._make_snapshot(0.0).alerts
    assert len(alerts) == 1 and alerts[0].endswith(twin.alert_texts()[0]) and alerts[0].startswith("t=1.00 s: ")


def test_a_survey_flies_the_same_through_the_dashboard_loop_the_batch_loop_and_the_compiled_loop():
    """The live survey's trajectory (approach from where the vehicle hovers, settle, lines, turns) flown
    by the dashboard's loop, and by ``fly_mission`` per tick and compiled: the same photos, to the bit."""
    loop = SimFlightLoop(LoopConfig(seed=2, hover_altitude_m=30.0))
    plan_config = SurveyConfig(area_north_m=20.0, area_east_m=10.0, altitude_m=30.0, pipeline="direct")
    plan = plan_config.plan()  # 2 lines, a few photos
    twins = [_twin(loop), _twin(loop)]
    loop.start_mission(plan, "hold", plan_config)
    live = loop.live_mission
    while live.state == "flying":
        loop._tick()
    assert live.state == "done" and len(live.photos) >= 3
    for twin, per_tick in zip(twins, (True, False)):
        flown = fly_mission(plan, twin, live.mission_config, live.trajectory, per_tick=per_tick)
        assert flown.photos == live.photos, f"per_tick={per_tick}"
        assert flown.missed_triggers == live.missed_triggers
