"""INDI in the sweep's lanes (app/headless/lanes_loop.py, kernels/tick_lanes.py): four INDI flights of
other cutoffs, seeds and winds in one group are each its own scalar flight to the bit, and their
firmware ticks in lanes."""
from __future__ import annotations

import numpy as np

from app.control.kernels.layout import I_ACCEL_F, I_U_F, INDI_SLOTS, O_EST, OBS_N, P_OBS_KIND, X_OBS
from app.control.kernels.tick_lanes import _observer_slots
from app.headless.fly import fly_hover, fly_hover_batch
from app.sweep.grid import StudyFlyConfig
from app.vehicles.sim_vehicle import SimVehicle

from tests.support.lanes_support import ticks_apart  # noqa: F401  (a fixture)


def _summary(d: dict) -> dict:
    return {k: d[k] for k in ("attitude_rms_deg", "position_rms_m", "alerts")}


def test_indi_flights_in_lanes_are_each_its_own_flight(ticks_apart):
    """Cutoffs 10..60 Hz and synchronisation lags 0..30 ms (the operator's ranges and within), the PID
    switch off on one, position compensation on another, two turbulence models: every summary is
    the scalar flight's."""
    runs = [(StudyFlyConfig(observer="indi", duration_s=6.0, seed=s, turbulence=t,
                            gain_changes=(("indi_fc_hz", fc), ("indi_sync_ms", sync))), comp, pos)
            for s, t, fc, sync, comp, pos in ((0, "sines", 10.0, 0.0, True, False),
                                              (1, "dryden", 60.0, 30.0, True, False),
                                              (2, "sines", 30.0, 20.0, False, False),
                                              (3, "dryden", 22.5, 5.0, True, True))]
    batch = fly_hover_batch(runs, workers=1, with_margins=False, summary_only=True)
    for (config, comp, pos), got in zip(runs, batch):
        assert _summary(got) == _summary(fly_hover(config, comp, pos, with_margins=False))
    assert len(ticks_apart) == 1 and 0 < ticks_apart[0] < 20, ticks_apart
    assert len({g["attitude_rms_deg"] for g in batch}) == 4  # four flights, not one four times


def test_the_indi_state_lives_in_the_observer_slots_the_lanes_save():
    """tick_lanes puts back the slots a tick changes when a lane's estimate diverges: INDI's filters
    are among them (layout INDI_SLOTS), and δ̂ in flight is η̈_f − u_f."""
    cfg = StudyFlyConfig(observer="indi", duration_s=6.0)
    fc = cfg.flight_controller(True)
    assert _observer_slots(int(fc.p[P_OBS_KIND])) == INDI_SLOTS
    assert max(I_ACCEL_F, I_U_F, O_EST) < INDI_SLOTS
    v = SimVehicle(cfg.sim_config(), fc)
    for _ in range(500):
        v.tick()
    for axis in range(3):
        o = fc.x[X_OBS + axis * OBS_N:X_OBS + axis * OBS_N + INDI_SLOTS]
        assert o[O_EST] == o[I_ACCEL_F] - o[I_U_F]
    assert np.abs(fc.estimate).max() > 0.01
