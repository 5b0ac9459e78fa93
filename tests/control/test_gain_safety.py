"""Gain changes are safe by construction (issue 9): no in-range gain, stepped from any in-range
gain at any moment, takes the closed loop out of its envelope.

Envelope (what every test here asserts): |roll|, |pitch| < 30° (the default tilt limit), no
fault or fallback alert from the firmware, the altitude within 3 m of the hover setpoint.
"""
import math
import time

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from app.control.firmware import FlightController, Setpoint
from app.control.gain_change import CONTROLLER_SLEW_S, CompensationBlend, GainSlew, settling_time_s
from app.control.kernels import layout as L
from app.control.params import PARAM_SPECS, default_gains, updated_gains
from app.headless.fly import FlyConfig
from app.vehicles.sim_vehicle import SimVehicle

RATE_HZ = 1000
HOVER_ALT_M = 10.0
TILT_BOUND_DEG = 30.0
ALTITUDE_BOUND_M = 3.0


def vehicle(gains=None, seed=0, wind_from_deg=0.0, observer="dhgo") -> SimVehicle:
    """Hover at 10 m in the demo wind (22 km/h mean, 20 km/h gusts)."""
    cfg = FlyConfig(seed=seed, wind_from_deg=wind_from_deg, observer=observer)
    fc = FlightController(gains=gains or default_gains(), observer=observer)
    fc.setpoint = Setpoint(position_ned_m=(0.0, 0.0, -HOVER_ALT_M))
    return SimVehicle(cfg.sim_config(), fc)


class Envelope:
    """The worst attitude, altitude error and |δ̂| seen over the ticks flown through ``fly``."""

    def __init__(self) -> None:
        self.tilt_deg = 0.0
        self.altitude_error_m = 0.0
        self.estimate_rad_s2 = 0.0

    def fly(self, v: SimVehicle, seconds: float) -> None:
        for _ in range(int(round(seconds * RATE_HZ))):
            v.tick()
            r, p, _ = v.sim.truth.euler_rad
            self.tilt_deg = max(self.tilt_deg, math.degrees(max(abs(r), abs(p))))
            self.altitude_error_m = max(self.altitude_error_m, abs(v.sim.state[2] + HOVER_ALT_M))
            self.estimate_rad_s2 = max(self.estimate_rad_s2, max(abs(x) for x in v.fc.estimate))
            if self.tilt_deg > 85.0:  # flipped: no use flying on
                return

    def check(self, v: SimVehicle, what: str) -> None:
        assert v.alert_texts() == [], f"{what}: {v.alert_texts()}"
        assert self.tilt_deg < TILT_BOUND_DEG, f"{what}: tilt reached {self.tilt_deg:.1f}°"
        assert self.altitude_error_m < ALTITUDE_BOUND_M, f"{what}: altitude off by {self.altitude_error_m:.2f} m"


def set_gains(v: SimVehicle, **changes) -> None:
    v.fc.set_gains(updated_gains(v.fc.gains, changes))


# -- the steps of the issue --------------------------------------------------------------------

@pytest.mark.parametrize("h_from, h_to", [(1.0, 30.0), (2.0, 30.0), (30.0, 60.0), (1.0, 60.0), (60.0, 1.0)])
def test_an_observer_gain_step_keeps_the_vehicle_in_its_envelope(h_from, h_to):
    v = vehicle(updated_gains(default_gains(), {"obs_h": h_from}))
    Envelope().fly(v, 5.0)  # the observer's state is shaped by the old gain
    env = Envelope()
    set_gains(v, obs_h=h_to)
    env.fly(v, 3.0)
    env.check(v, f"obs_h {h_from:g} → {h_to:g}")
    assert env.estimate_rad_s2 < 100.0  # the gusts' δ peaks at ~45 rad/s²; it was > 300 before the fix
    assert v.fc.compensation


def test_without_the_reinitialisation_the_1_to_30_step_upsets_the_loop():
    """The same step applied the naive way (new gains on the old observer state, estimate used at
    once) drives δ̂ to hundreds of rad/s²: what the gain-change path exists to prevent."""
    v = vehicle(updated_gains(default_gains(), {"obs_h": 1.0}))
    Envelope().fly(v, 5.0)
    p = v.fc.p  # the observers' gain slots written directly, past FlightController.set_gains
    p[L.P_OBS_H], p[L.P_OBS_C], p[L.P_OBS_EPS] = 30.0, 1.0, 0.002
    env = Envelope()
    env.fly(v, 1.0)
    assert env.estimate_rad_s2 > 200.0 or v.alert_texts()  # diverged, or the divergence guard fired


def test_the_compensation_fades_in_over_the_settling_time_and_is_flagged():
    v = vehicle()
    Envelope().fly(v, 2.0)
    assert not v.fc.compensation_settling
    set_gains(v, att_kp=7.0)  # not an observer gain: it slews, the compensation has nothing to settle
    assert not v.fc.compensation_settling
    set_gains(v, obs_h=10.0)
    assert v.fc.compensation_settling
    Envelope().fly(v, settling_time_s(10.0) - 0.05)
    assert v.fc.compensation_settling
    assert v.fc.applied_estimate != v.fc.estimate  # still the blend, not the live estimate
    Envelope().fly(v, 0.1)
    assert not v.fc.compensation_settling
    assert v.fc.applied_estimate == v.fc.estimate


def test_the_blend_is_continuous_and_ends_on_the_live_estimate():
    b = CompensationBlend()
    assert b.apply((1.0, 2.0), 0.001) == (1.0, 2.0)  # idle: passes through
    b.start((10.0, -10.0), duration_s=1.0)
    first = b.apply((12.0, -8.0), 0.001)
    assert first == pytest.approx((10.002, -9.998))  # starts where the controller was
    for _ in range(498):
        b.apply((12.0, -8.0), 0.001)
    mid = b.apply((12.0, -8.0), 0.001)
    assert mid == pytest.approx((11.0, -9.0))
    b.start(mid, duration_s=1.0)  # a change during a fade starts from the fade's current value
    assert b.apply((0.0, 0.0), 0.0) == pytest.approx(mid)
    for _ in range(1001):
        out = b.apply((0.0, 0.0), 0.001)
    assert out == (0.0, 0.0) and not b.settling
    with pytest.raises(ValueError):
        b.start((0.0,), duration_s=0.0)


def test_stiffening_a_soft_pid_baseline_in_wind_stays_in_the_envelope():
    """The softest in-range PID baseline (att_kp 4, rate_kd 15, no integrator) holds a steady
    attitude error in the wind; stiffening it all at once (att_kp 12, rate_ki 150) multiplied
    that error. The controller gains slew instead."""
    soft = {"comp_en": 0.0, "att_kp": 4.0, "rate_kd": 15.0, "rate_ki": 0.0}
    v = vehicle(updated_gains(default_gains(), soft))
    Envelope().fly(v, 5.0)
    env = Envelope()
    set_gains(v, att_kp=12.0, rate_ki=150.0)
    assert v.fc.attitude.kp[0] == 4.0  # the new gains are reached over CONTROLLER_SLEW_S, not at once
    env.fly(v, CONTROLLER_SLEW_S / 2)
    assert 4.0 < v.fc.attitude.kp[0] < 12.0
    env.fly(v, CONTROLLER_SLEW_S / 2 + 2.5)
    assert v.fc.attitude.kp[0] == 12.0 and v.fc.attitude.ki[0] == 150.0
    env.check(v, "att_kp 4 → 12 and rate_ki 0 → 150, compensation off")


def test_the_gain_slew_is_linear_and_a_new_target_starts_from_where_it_is():
    s = GainSlew({"a": 0.0, "b": 5.0})
    assert not s.slewing and s.step(0.1) == {"a": 0.0, "b": 5.0}
    s.start({"a": 10.0, "b": 5.0, "other": 1.0}, duration_s=1.0)  # keys it does not slew are ignored
    assert s.step(0.25) == pytest.approx({"a": 2.5, "b": 5.0})
    s.start({"a": 0.0, "b": 5.0}, duration_s=1.0)  # back, from 2.5
    assert s.current() == pytest.approx({"a": 2.5, "b": 5.0})
    assert s.step(0.5) == pytest.approx({"a": 1.25, "b": 5.0})
    assert s.step(0.6) == {"a": 0.0, "b": 5.0} and not s.slewing
    s.start({"a": 0.0, "b": 5.0}, duration_s=1.0)  # no change: nothing to slew
    assert not s.slewing


# -- the gain walk -----------------------------------------------------------------------------

def spec_value(spec):
    if spec.integer:
        return st.sampled_from([spec.min, spec.max])
    # the range ends are where trouble lives; values between them too
    return st.one_of(st.sampled_from([spec.min, spec.max]), st.floats(spec.min, spec.max))


def gain_changes():
    """One PUT /api/gains body: one to three in-range gains."""
    return st.lists(st.sampled_from(PARAM_SPECS), min_size=1, max_size=3, unique_by=lambda s: s.name).flatmap(
        lambda specs: st.fixed_dictionaries({s.name: spec_value(s) for s in specs}))


@settings(max_examples=8, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(start=gain_changes(),
       walk=st.lists(st.tuples(st.floats(0.0, 1.0), gain_changes()), min_size=3, max_size=5),
       seed=st.integers(0, 1000), wind_from_deg=st.floats(0.0, 360.0))
def test_a_random_walk_of_in_range_gains_keeps_the_attitude_bounded(start, walk, seed, wind_from_deg):
    """Start from random in-range gains, settle 2 s, then step random in-range gains at random
    moments (0–1 s apart, so changes land mid-settling too) in gusty wind; the envelope holds
    from the first step to 1.5 s after the last."""
    v = vehicle(updated_gains(default_gains(), start), seed=seed, wind_from_deg=wind_from_deg)
    Envelope().fly(v, 2.0)  # the start-up transient (at rest meeting the wind) is not a gain change
    assert v.alert_texts() == []
    env = Envelope()
    for wait_s, changes in walk:
        env.fly(v, wait_s)
        set_gains(v, **changes)
    env.fly(v, 1.5)
    env.check(v, f"start {start}, walk {walk}")


# -- the same steps through the real server ------------------------------------------------------

@pytest.mark.slow
def test_the_issue_steps_through_put_api_gains_on_a_real_server():
    """obs_h 1 → 30, 2 → 30 (each after 5 s of simulated flight at the low gain) and 30 → 60 via
    PUT /api/gains on ``gustguard serve``; the state says when compensation is re-engaging."""
    import json

    import httpx
    from websockets.sync.client import connect

    from tests.support.dashboard_proc import ServerProcess

    srv = ServerProcess().start()
    try:
        with httpx.Client(base_url=srv.base, timeout=15.0, headers=srv.auth) as http, \
                connect(srv.ws_base + "/api/stream", open_timeout=10) as ws:
            def frame() -> dict:
                return json.loads(ws.recv(timeout=10))

            def fly_for(sim_s: float) -> dict:
                """Stream frames for sim_s of simulated time: the worst tilt and what was seen."""
                seen = {"tilt_deg": 0.0, "alerts": [], "settling": False, "compensation": True}
                t_end = frame()["t"] + sim_s
                deadline = time.monotonic() + 60.0 + 10.0 * sim_s  # a loaded machine runs slow
                while time.monotonic() < deadline:
                    s = frame()
                    a = s["attitude_deg"]
                    seen["tilt_deg"] = max(seen["tilt_deg"], abs(a["roll"]), abs(a["pitch"]))
                    seen["alerts"] = s["alerts"]
                    seen["settling"] |= s["compensation_settling"]
                    seen["compensation"] &= s["compensation"]
                    if s["t"] >= t_end:
                        return seen
                raise AssertionError(f"the simulation did not reach +{sim_s} s")

            def put(h: float) -> None:
                r = http.put("/api/gains", json={"obs_h": h})
                assert r.status_code == 200 and r.json()["obs_h"] == h, r.text

            for h_from, h_to in ((1.0, 30.0), (2.0, 30.0), (30.0, 60.0)):
                put(h_from)
                before = fly_for(5.0 if h_from < 5.0 else 1.0)
                if h_from < 5.0:  # settling 5/h s: long enough to be seen in the stream
                    assert before["settling"], f"no compensation_settling after obs_h → {h_from:g}"
                put(h_to)
                after = fly_for(3.0)
                assert after["alerts"] == [] and after["compensation"], f"{h_from:g} → {h_to:g}: {after}"
                assert after["tilt_deg"] < TILT_BOUND_DEG, f"{h_from:g} → {h_to:g}: {after}"
            s = http.get("/api/state").json()
            assert s["compensation_settling"] is False and s["gains"]["obs_h"] == 60.0
    finally:
        srv.stop()
