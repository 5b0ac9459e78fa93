"""The compiled hover loop and ``fly_hover_batch`` fly exactly the per-tick flights.

``fly_hover`` runs a hover in one compiled loop (app/headless/hover_loop.py) with the wind and the noise
drawn beforehand; ``per_tick=True`` flies the same flight tick by tick from Python
(``SimVehicle.tick``). Both call the same kernels, so every metric must be equal, not close.
"""
from __future__ import annotations

import pytest

from sim.plant_mismatch import PlantMismatch

from app.headless.fly import FlyConfig, fly_hover, fly_hover_batch


def _same(a: dict, b: dict) -> None:
    a, b = dict(a), dict(b)
    a.pop("wall_seconds"), b.pop("wall_seconds")
    assert a == b


@pytest.mark.parametrize("kw", [{}, {"observer": "eso", "turbulence": "dryden"},
                                {"observer": "dhgo-lag", "turbulence": "gust", "seed": 3},
                                {"observer": "indi", "turbulence": "dryden", "seed": 5}])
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


@pytest.mark.parametrize("model", ["sines", "gust", "constant"])
def test_the_wind_series_is_the_models_own_steps(model):
    """The compiled wind series (sines) gives what the model's step gives, step for step."""
    import numpy as np

    from sim import wind_series
    from sim.wind import WindConfig, make_wind

    cfg = WindConfig(model=model, speed_m_s=6.1, gust_m_s=5.6, seed=4)
    got = wind_series.series(make_wind(cfg), 0.001, 25000, (0.0, 0.0, -10.0))
    want = wind_series._stepped(make_wind(cfg), 0.001, 25000, (0.0, 0.0, -10.0))
    np.testing.assert_array_equal(got, want)
    assert np.std(got[:, 0]) > 0.1 or model == "constant"  # a live wind, not zeros


def test_the_dryden_filter_handed_over_steps_as_the_model_through_climbs_and_retunes():
    """dryden_hand_over + sim.dryden.advance (what the compiled loops step) give the model's own
    steps at every altitude flown, across noise blocks and the retunes a climb and descent cause."""
    import math

    import numpy as np

    from sim import dryden, wind_series
    from sim.wind import WindConfig, make_wind

    cfg = WindConfig(model="dryden", speed_m_s=9.0, seed=6)
    steps, dt = 25000, 0.001  # > one noise block of the model's (4096 steps)
    heights = [10.0 + 25.0 * math.sin(k / 4000.0) + 0.02 * (k % 11) for k in range(steps)]
    first, dw, noise = wind_series.dryden_hand_over(make_wind(cfg), dt, steps, (0.0, 0.0, -10.0))
    got = [tuple(first[0])] + [dryden.advance(dw, noise, 5 * k, h) for k, h in enumerate(heights)]
    model = make_wind(cfg)
    want = [model.step(0.0, 0.0, (0.0, 0.0, -10.0))]
    t = 0.0
    for h in heights:
        t += dt
        want.append(model.step(t, dt, (0.0, 0.0, -h)))
    np.testing.assert_array_equal(np.array(got), np.array(want))
    assert abs(dw[dryden.DW_H] - heights[-1]) <= 1.0 and dw[dryden.DW_H] != 10.0  # it retuned on the way
    assert np.std(np.array(got)[:, 2]) > 0.1


def test_a_dryden_hover_that_leaves_the_winds_tuning_band_flies_compiled_as_per_tick():
    """At 12 m/s the PID's hover moves more than the Dryden tuning's tolerance (min(1 m, 5 % of h)):
    the compiled loop retunes the filter in flight, as the per-tick Simulator does."""
    from sim.dryden import DW_H

    from app.headless import hover_loop
    from app.headless.fly import SETTLE_S, _start

    cfg = FlyConfig(duration_s=8.0, turbulence="dryden", wind_speed_m_s=12.0, seed=3)
    f = _start(cfg, False, False, lean=True)
    inputs = hover_loop.prepare(f.vehicle.sim, int(round(cfg.duration_s * cfg.rate_hz)))
    tuned_at = inputs.dryden[DW_H]
    hover_loop.fly(inputs, f.vehicle.fc.x.copy(), f.vehicle.fc.p, f.vehicle.fc.s, int(SETTLE_S * cfg.rate_hz),
                   len(f.rec), 100, f.rec, f.truth, f.wind, True)
    assert inputs.dryden[DW_H] != tuned_at  # the flight left the band and the loop retuned
    _same(fly_hover(cfg, False, False, with_margins=False),
          fly_hover(cfg, False, False, with_margins=False, per_tick=True))


def test_a_diverging_flight_with_thousands_of_alerts_flies_compiled_as_per_tick():
    """An observer far past its stable gains diverges again and again: one alert event a tick, far more
    than the loop's first room (MAX_ALERT_EVENTS); the compiled flight keeps every one, in order."""
    from app.headless import hover_loop
    from app.sweep.grid import StudyFlyConfig

    cfg = StudyFlyConfig(duration_s=8.0, h=600.0, c=3.0, turbulence="dryden", wind_speed_m_s=10.0)
    fast = fly_hover(cfg, True, False, with_margins=False)
    assert len(fast["alerts"]) > 4 * hover_loop.MAX_ALERT_EVENTS
    _same(fast, fly_hover(cfg, True, False, with_margins=False, per_tick=True))


def _summary_keys(d: dict) -> dict:
    return {k: d[k] for k in ("attitude_rms_deg", "position_rms_m", "alerts")}


def test_runs_that_share_a_seed_share_its_draws_and_fly_as_each_alone():
    """A batch draws the noise once per seed and the wind once per wind (hover_loop.InputCache); each
    run's summary is still what it flies alone, from inputs drawn for it alone (fly_hover: no cache).
    One worker: a run that wrote into what it shares would change the next one's flight."""
    from app.headless import hover_loop

    runs = [(FlyConfig(duration_s=6.0, seed=2), False, False),
            (FlyConfig(duration_s=6.0, seed=2), True, False),
            (FlyConfig(duration_s=6.0, seed=2, h=60.0, c=1.5), True, True),
            (FlyConfig(duration_s=6.0, seed=2, wind_speed_m_s=3.0), True, False),  # the seed's noise, another wind
            (FlyConfig(duration_s=6.0, seed=5), True, False),
            (FlyConfig(duration_s=6.0, seed=2, turbulence="dryden"), True, False),
            (FlyConfig(duration_s=6.0, seed=2, turbulence="dryden"), False, True)]
    cache = hover_loop.InputCache()
    batch = fly_hover_batch(runs, workers=1, with_margins=False, summary_only=True, cache=cache)
    assert cache.drawn == {"noise": 2, "wind": 4}  # seeds 2 and 5; sines 6.1 and 3 m/s for seed 2, 5's, Dryden
    for (cfg, comp, pos), got in zip(runs, batch):
        assert _summary_keys(got) == _summary_keys(fly_hover(cfg, comp, pos, with_margins=False))
    assert len({r["attitude_rms_deg"] for r in batch}) == len(batch)  # seven flights, not one flown seven times


def test_equal_keys_share_read_only_inputs_that_a_flight_leaves_as_drawn():
    import numpy as np

    from app.headless import hover_loop
    from app.headless.fly import _start

    cfg = FlyConfig(duration_s=6.0, turbulence="dryden", seed=1)
    steps = int(round(cfg.duration_s * cfg.rate_hz))
    cache = hover_loop.InputCache()
    a = hover_loop.prepare(_start(cfg, False, False, lean=True).vehicle.sim, steps, cache)
    b = hover_loop.prepare(_start(cfg, True, True, lean=True).vehicle.sim, steps, cache)
    shared = ("nav_noise", "meas_noise", "wind")
    for name in shared:
        assert getattr(a, name) is getattr(b, name) and not getattr(a, name).flags.writeable
    for name in ("state", "motors", "sensor_state", "airframe", "sensor_config"):  # each flight's own
        assert getattr(a, name) is not getattr(b, name)
    np.testing.assert_array_equal(a.sensor_state, b.sensor_state)
    before = {name: getattr(a, name).copy() for name in shared}
    fly_hover_batch([(cfg, True, True), (cfg, False, False)], workers=2, with_margins=False, summary_only=True,
                    cache=cache)
    assert cache.drawn == {"noise": 1, "wind": 1}  # the two flights flew the very arrays above
    for name in shared:
        np.testing.assert_array_equal(getattr(a, name), before[name])


def test_the_cache_keys_on_everything_the_draws_depend_on():
    import dataclasses

    from app.headless.fly import input_keys

    base = FlyConfig(duration_s=6.0)

    def keys(**kw):
        return input_keys(dataclasses.replace(base, **kw))

    noise, wind = keys()
    # the controller does not enter the draws: the same keys
    assert keys(h=60.0, c=1.5, observer="eso", position_compensation="on") == (noise, wind)
    assert keys(wind_speed_m_s=3.0)[0] == noise and keys(wind_speed_m_s=3.0)[1] != wind
    assert keys(turbulence="dryden")[0] == noise and keys(turbulence="dryden")[1] != wind
    assert keys(wind_from_deg=-0.0)[1] != wind  # floats by their bits: -0.0 is not 0.0 here
    for kw in ({"seed": 1}, {"rate_hz": 500.0}, {"duration_s": 7.0}):
        n, w = keys(**kw)
        assert n != noise and w != wind, kw
