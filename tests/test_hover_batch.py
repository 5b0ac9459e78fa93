"""The compiled hover loop and ``fly_hover_batch`` fly exactly the per-tick flights.

``fly_hover`` runs a hover in one compiled loop (app/hover_loop.py) with the wind and the noise
drawn beforehand; ``per_tick=True`` flies the same flight tick by tick from Python
(``SimVehicle.tick``). Both call the same kernels, so every metric must be equal, not close.
"""
from __future__ import annotations

import pytest

from sim.plant_mismatch import PlantMismatch

from app.headless import FlyConfig, fly_hover, fly_hover_batch


def _same(a: dict, b: dict) -> None:
    a, b = dict(a), dict(b)
    a.pop("wall_seconds"), b.pop("wall_seconds")
    assert a == b


@pytest.mark.parametrize("kw", [{}, {"observer": "eso", "turbulence": "dryden"},
                                {"observer": "dhgo-lag", "turbulence": "gust", "seed": 3}])
def test_the_compiled_hover_equals_the_per_tick_hover(kw):
    cfg = FlyConfig(duration_s=6.5, **kw)
    for comp, pos in ((False, False), (True, True)):
        _same(fly_hover(cfg, comp, pos, with_margins=False), fly_hover(cfg, comp, pos, with_margins=False,
                                                                            per_tick=True))


def test_the_batch_equals_one_flight_after_the_other():
    runs = [(FlyConfig(duration_s=6.0, seed=s, wind_speed_m_s=w), comp, pos)
            for s, w, comp, pos in ((0, 6.1, True, False), (1, 2.0, False, False), (2, 9.0, True, True),
                                    (0, 6.1, False, True))]
    # a sensor delay is flown per tick inside the batch too
    runs.append((FlyConfig(duration_s=6.0, plant=PlantMismatch(sensor_delay_s=0.004)), True, False))
    batch = fly_hover_batch(runs, workers=2, with_margins=False)
    assert len(batch) == len(runs)
    for (cfg, comp, pos), got in zip(runs, batch):
        _same(got, fly_hover(cfg, comp, pos, with_margins=False))
    # and the runs differ from each other (the batch did not fly one case five times)
    assert len({round(r["attitude_rms_deg"], 9) for r in batch}) == len(batch)


def test_a_batch_with_margins_matches_fly():
    cfg = FlyConfig(duration_s=5.5)
    (got,) = fly_hover_batch([(cfg, True, False)])
    _same(got, fly_hover(cfg, True, False))


@pytest.mark.parametrize("model", ["sines", "dryden", "gust", "constant"])
def test_the_wind_series_is_the_models_own_steps(model):
    """The compiled wind series (sines, Dryden) gives what the model's step gives, step for step."""
    import numpy as np

    from sim import wind_series
    from sim.wind import WindConfig, make_wind

    cfg = WindConfig(model=model, speed_m_s=6.1, gust_m_s=5.6, seed=4)
    got = wind_series.series(make_wind(cfg), 0.001, 25000, (0.0, 0.0, -10.0))  # > one Dryden noise block
    want = wind_series._stepped(make_wind(cfg), 0.001, 25000, (0.0, 0.0, -10.0))
    np.testing.assert_array_equal(got, want)
    assert np.std(got[:, 0]) > 0.1 or model == "constant"  # a live wind, not zeros
