"""The shared flight options: one declaration behind fly, survey and their command lines."""
import dataclasses

import pytest

from app.cli.main import build_parser
from app.flight_options import FlightOptions, flight_options_from
from app.headless.fly import FlyConfig
from app.survey.config import SurveyConfig

BAD = [({"h": float("nan")}, "h must be finite"), ({"c": 9.0}, "obs_c"), ({"observer": "kalman"}, "unknown observer"),
       ({"compensation": "maybe"}, "on, off or both"), ({"seed": -1}, "seed"), ({"seed": True}, "seed"),
       ({"turbulence": "storm"}, "turbulence"), ({"wind_speed_m_s": "6"}, "must be a number"),
       ({"gust_m_s": -1.0}, "gust")]


@pytest.mark.parametrize("config", [FlyConfig, SurveyConfig], ids=lambda c: c.__name__)
@pytest.mark.parametrize(("bad", "reason"), BAD, ids=[next(iter(b)) + "-" + r for b, r in BAD])
def test_both_configs_refuse_the_same_bad_options(config, bad, reason):
    with pytest.raises(ValueError, match=reason):
        config(**bad)


@pytest.mark.parametrize(("command", "config"), [("fly", FlyConfig), ("survey", SurveyConfig)])
def test_the_command_line_fills_every_shared_option(command, config):
    args = build_parser().parse_args([command, "--wind-speed", "3", "--gust", "2", "--wind-from", "90",
                                      "--turbulence", "dryden", "--observer", "eso", "--h", "20", "--c", "0.5",
                                      "--compensation", "on", "--seed", "7"])
    options = flight_options_from(args)
    assert set(options) == {f.name for f in dataclasses.fields(FlightOptions)}
    made = config(**options)
    assert (made.wind().model, made.wind().speed_m_s, made.wind().from_deg) == ("dryden", 3.0, 90.0)
    assert made.runs() == (True,)
    fc = made.flight_controller(True)
    assert fc.gains["obs_h"] == 20.0 and fc.gains["obs_c"] == 0.5 and fc.gains["comp_en"] == 1.0


def test_both_is_the_baseline_first():
    assert FlyConfig(compensation="both").runs() == (False, True)
    assert FlyConfig(compensation="off").flight_controller(False).gains["comp_en"] == 0.0
