"""POST /api/mission's terrain and check points (~1 s of numpy) are built in the costly-work
process, not in a thread of the flight loop's process: ``plan_and_ground`` builds what the
simulator would, and a simulator handed them (``use_mission_ground``) starts the survey without
building anything in the caller's thread (the builder is made to fail there to show it)."""
from __future__ import annotations

import time

import numpy as np
import pytest

import app.survey.config as survey_config
from app.survey.dashboard import config_from_mapping
from app.live.flight import SimFlightLoop
from app.survey.mission_ground import plan_and_ground
from app.survey.config import survey_terrain
from app.survey.triangulate import check_points

SMALL = {"altitude_m": 30.0, "area_north_m": 20.0, "area_east_m": 10.0}


def test_the_worker_builds_the_ground_the_simulator_would():
    config = config_from_mapping(dict(SMALL))
    plan, (terrain, checks) = plan_and_ground(config, True)
    assert plan.area == config.plan().area
    here = survey_terrain(config, plan)
    probe_n, probe_e = np.linspace(-50.0, 50.0, 7), np.linspace(-40.0, 40.0, 7)
    assert np.array_equal(terrain.height_m(probe_n, probe_e), here.height_m(probe_n, probe_e))
    assert np.array_equal(np.asarray(checks), np.asarray(check_points(here, plan.area, n=config.check_points,
                                                                      seed=config.seed)))
    assert plan_and_ground(config, False)[1] is None  # a MAVLink vehicle flies over the real ground


def test_a_simulator_handed_the_ground_builds_none_in_the_callers_thread(monkeypatch):
    config = config_from_mapping(dict(SMALL))
    plan, ground = plan_and_ground(config, True)
    loop = SimFlightLoop()
    loop.start()
    try:
        deadline = time.monotonic() + 120.0
        while not loop.ready and time.monotonic() < deadline:
            time.sleep(0.1)

        def refuse(*_a, **_k):
            raise AssertionError("the terrain was built in the server's process")
        monkeypatch.setattr(survey_config, "survey_terrain", refuse)
        with pytest.raises(AssertionError, match="server's process"):  # the guard bites without the ground
            loop.start_mission(plan, "hold", config)
        loop.use_mission_ground(config, plan, *ground)
        status = loop.start_mission(plan, "hold", config)
        assert status.state == "flying" and status.photos_planned > 0
    finally:
        loop.stop()
