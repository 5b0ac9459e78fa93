"""The "is it helping?" tally (app/api/helping.py): RMS errors and seconds with compensation on vs
off from a stream of snapshots, a new flight when the time goes back, gaps and non-finite values
left out; and GET /api/helping on a running simulator after a switch."""
from __future__ import annotations

import math
import time

import pytest

from app.api.helping import MAX_GAP_S, HelpingTally
from app.live.snapshot import Snapshot, WindInfo


def snap(t: float, comp: bool, roll_err_deg: float = 0.0, pitch_err_deg: float = 0.0, pos_err_m: float = 0.0,
         true_err_m: float | None = None, wind_m_s: float = 5.0, source: str = "sim") -> Snapshot:
    r = math.radians
    return Snapshot(t_s=t, source=source, compensation=comp,
                    attitude_rad=(r(roll_err_deg) + 0.1, r(pitch_err_deg), 0.0), attitude_ref_rad=(0.1, 0.0, 0.0),
                    position_ned_m=(pos_err_m, 0.0, -10.0), setpoint_ned_m=(0.0, 0.0, -10.0),
                    true_position_ned_m=None if true_err_m is None else (0.0, true_err_m, -10.0),
                    wind=WindInfo(true_ned_m_s=(wind_m_s, 0.0, 0.0)))


def feed(tally: HelpingTally, t0: float, t1: float, dt: float, **kw) -> None:
    for k in range(int(round((t1 - t0) / dt)) + 1):
        tally.feed(snap(t0 + k * dt, **kw))


def test_on_and_off_periods_have_their_own_rms_and_seconds():
    tally = HelpingTally()
    feed(tally, 0.0, 10.0, 0.01, comp=True, roll_err_deg=3.0, pitch_err_deg=4.0, pos_err_m=0.5, true_err_m=0.7,
         wind_m_s=6.0)
    feed(tally, 10.01, 16.0, 0.01, comp=False, roll_err_deg=-6.0, pos_err_m=2.0, true_err_m=2.5, wind_m_s=4.0)
    h = tally.to_api()
    on, off = h["on"], h["off"]
    # the interval 10.00 → 10.01 belongs to the on-state of its first sample
    assert on["seconds"] == pytest.approx(10.01, abs=1e-6)
    assert off["seconds"] == pytest.approx(5.99, abs=1e-6)
    assert on["tilt_error_rms_deg"] == pytest.approx(5.0, rel=1e-9)  # √(3² + 4²)
    assert off["tilt_error_rms_deg"] == pytest.approx(6.0, rel=1e-9)
    assert on["position_error_rms_m"] == pytest.approx(0.5) and off["position_error_rms_m"] == pytest.approx(2.0)
    assert on["true_position_error_rms_m"] == pytest.approx(0.7) and off["true_position_error_rms_m"] == pytest.approx(2.5)
    assert on["wind_mean_m_s"] == pytest.approx(6.0) and off["wind_mean_m_s"] == pytest.approx(4.0)
    assert h["switches"] == 1 and h["compensation"] is False and h["since_t"] == 0.0


def test_a_reset_or_another_source_starts_a_new_tally():
    tally = HelpingTally()
    feed(tally, 0.0, 5.0, 0.1, comp=False, roll_err_deg=2.0)
    assert tally.to_api()["off"]["seconds"] == pytest.approx(5.0)
    feed(tally, 0.0, 1.0, 0.1, comp=True, roll_err_deg=1.0)  # the time went back: a reset
    h = tally.to_api()
    assert h["off"]["seconds"] == 0.0 and h["off"]["tilt_error_rms_deg"] is None
    assert h["on"]["seconds"] == pytest.approx(1.0) and h["switches"] == 0
    feed(tally, 1.1, 2.0, 0.1, comp=True, source="replay")
    assert tally.to_api()["source"] == "replay" and tally.to_api()["on"]["seconds"] == pytest.approx(0.9)


def test_gaps_pauses_and_non_finite_values_add_nothing():
    tally = HelpingTally()
    feed(tally, 0.0, 2.0, 0.1, comp=True, roll_err_deg=1.0)
    for _ in range(5):  # paused: the same time again
        tally.feed(snap(2.0, comp=True, roll_err_deg=50.0))
    tally.feed(snap(2.0 + MAX_GAP_S + 1.0, comp=True, roll_err_deg=50.0))  # a stalled stream: a gap
    nan = snap(5.1, comp=True, pos_err_m=float("nan"))
    tally.feed(nan)
    tally.feed(snap(5.2, comp=True, roll_err_deg=1.0))  # the NaN sample's interval is not counted
    on = tally.to_api()["on"]
    assert on["seconds"] == pytest.approx(2.0 + 0.1)  # 0..2, then 5.0 → 5.1 (the sample after the gap)
    assert on["tilt_error_rms_deg"] == pytest.approx(math.sqrt((2.0 * 1.0 + 0.1 * 50.0 ** 2) / 2.1))


@pytest.mark.slow
def test_api_helping_counts_both_periods_after_a_switch_on_the_simulator():
    from fastapi.testclient import TestClient

    from app.auth import AccessPolicy
    from app.live.flight import SimFlightLoop
    from app.server import create_app

    policy = AccessPolicy.from_options("127.0.0.1", None, True, environ={})  # --no-auth on loopback
    app = create_app(SimFlightLoop(), viser_port=None, static_dir=None, policy=policy)
    with TestClient(app) as client:
        def wait(pred, timeout_s=120.0):
            deadline = time.monotonic() + timeout_s
            while time.monotonic() < deadline:
                h = client.get("/api/helping").json()
                if pred(h):
                    return h
                time.sleep(0.1)
            raise AssertionError(client.get("/api/helping").json())
        wait(lambda h: h["on"]["seconds"] > 1.0)
        assert client.put("/api/compensation", json={"enabled": False}).status_code == 200
        h = wait(lambda h: h["off"]["seconds"] > 1.0)
        assert h["switches"] == 1 and h["compensation"] is False
        for period in (h["on"], h["off"]):
            assert period["tilt_error_rms_deg"] > 0 and period["position_error_rms_m"] >= 0
            assert period["true_position_error_rms_m"] is not None  # the simulator knows the truth
        assert h["on"]["seconds"] + h["off"]["seconds"] == pytest.approx(h["t"] - h["since_t"], abs=0.2)
