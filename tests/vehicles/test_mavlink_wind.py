"""The translational axes over MAVLink: ``gustguard vehicle`` sends its wind estimate as WIND_COV
and takes GG_COMP_POS over PARAM_SET; ``MavlinkSource`` (what ``serve --source mavlink`` runs)
reads both back into the snapshot. Real UDP on loopback."""
from __future__ import annotations


import pytest

from app.vehicles.mavlink_link.source import MavlinkSource
from tests.support.mavlink_support import VehicleProcess, free_udp_port, poll

pytestmark = [pytest.mark.slow]

WIND_M_S, WIND_FROM_DEG = 8.0, 60.0


def _wait(pred, timeout: float, step: float = 0.05):
    return poll(pred, timeout, step)


@pytest.fixture(scope="module")
def flight():
    port = free_udp_port()
    src = MavlinkSource(f"udpin:127.0.0.1:{port}")
    src.start()
    vehicle = VehicleProcess(port, "--takeoff-alt", "5", "--seed", "3", "--turbulence", "constant",
                             "--wind-speed", str(WIND_M_S), "--gust", "0", "--wind-from", str(WIND_FROM_DEG)).start()
    try:
        assert src.wait_connected(30.0), f"no link; vehicle log:\n{vehicle.log()}"
        yield src, vehicle
    finally:
        src.stop()
        vehicle.kill()


def test_position_switch_is_confirmed_by_the_vehicle_and_the_wind_estimate_arrives(flight):
    src, vehicle = flight
    assert _wait(lambda: src.snapshot().link["gustguard_onboard"] and "comp_pos" in src.snapshot().gains, 15.0)
    assert src.snapshot().position_compensation is False  # the spec's default, read back from the vehicle
    assert src.arm() and src.takeoff()
    assert _wait(lambda: src.snapshot().mode == "AUTO.LOITER", 30.0), src.snapshot().mode
    gains = src.set_gains({"comp_pos": 1})
    assert gains["comp_pos"] == 1.0  # the value the vehicle confirmed (PARAM_VALUE)
    assert _wait(lambda: src.snapshot().position_compensation, 5.0)
    assert _wait(lambda: "param GG_COMP_POS = 1" in vehicle.log(), 5.0)  # (its log line may follow the reply)

    def settled():
        w = src.snapshot().wind_estimate
        return w is not None and w.valid and abs(w.speed_m_s - WIND_M_S) < 0.15 * WIND_M_S and w
    w = _wait(settled, 40.0)
    assert w, f"wind estimate {src.snapshot().wind_estimate} for {WIND_M_S} m/s from {WIND_FROM_DEG}°"
    assert w.origin == "onboard"
    assert abs((w.from_deg - WIND_FROM_DEG + 180.0) % 360.0 - 180.0) < 15.0
    api = src.snapshot().to_api()
    assert api["wind_estimate"]["origin"] == "onboard" and api["position_compensation"] is True
    assert api["vehicle_wind"] is None  # a gustguard vehicle's WIND_COV is ours, not a second reading
    assert src.set_gains({"comp_pos": 0})["comp_pos"] == 0.0
    assert _wait(lambda: not src.snapshot().position_compensation, 5.0)
