"""The dashboard over a telemetry radio's budget: ``gustguard vehicle`` (a subprocess, gustguard on board,
PX4 flavour streaming 50 Hz by default) and ``MavlinkSource`` through ``RadioRelay`` — 5 KB/s each way, 5 %
of the datagrams lost, 100 ms latency, RADIO_STATUS from the radio. The source sees the radio, fits the
telemetry it asks for to the budget (``link_budget``), the link stays up, arming, a mode change and a
parameter change are confirmed within QGroundControl's timeouts, the vehicle's telemetry then fits the
budget, and the state shows the link's quality (loss, the radio's report, the budget)."""
from __future__ import annotations

import time

import pytest

from app.vehicles.mavlink_link.source import COMMAND_ACK_TIMEOUT_S, COMMAND_TRIES
from app.vehicles.mavlink_link.source import MavlinkSource
from tests.support.mavlink_support import RadioRelay, VehicleProcess, free_udp_port, poll

RATE_B_S = 5000.0


@pytest.mark.slow
def test_over_a_radio_the_link_holds_commands_are_confirmed_and_telemetry_fits():
    port = free_udp_port()
    src = MavlinkSource(f"udpin:127.0.0.1:{port}", lost_after_s=5.0)
    src.start()
    relay = RadioRelay(port, rate_b_s=RATE_B_S, loss=0.05, latency_s=0.1)
    vehicle = VehicleProcess(relay.port, "--seed", "51").start()
    try:
        assert src.wait_connected(40.0), vehicle.log()
        assert poll(lambda: src.link_kind == "radio" and src.snapshot().link["budget"].startswith("radio link"), 10.0)
        assert poll(lambda: src.gustguard_onboard is True, 20.0)
        time.sleep(5.0)  # the fitted requests (sent three times over the lossy link) have taken effect
        lost_before = src.link.lost_count
        d0, t0 = relay.offered_b["down"], time.monotonic()
        time.sleep(10.0)
        offered_b_s = (relay.offered_b["down"] - d0) / (time.monotonic() - t0)
        assert offered_b_s < RATE_B_S, f"the vehicle sends {offered_b_s:.0f} B/s into a {RATE_B_S:.0f} B/s radio"
        qgc_s = COMMAND_ACK_TIMEOUT_S * COMMAND_TRIES
        t = time.monotonic()
        assert src.arm().confirmed and time.monotonic() - t < qgc_s
        t = time.monotonic()
        assert src.takeoff(6.0).acknowledged and time.monotonic() - t < 2 * qgc_s
        assert poll(lambda: (src.altitude_m() or 0.0) > 4.0, 30.0)
        t = time.monotonic()
        assert src.set_mode("POSCTL").confirmed and time.monotonic() - t < qgc_s
        t = time.monotonic()
        before = src.params.confirmed_gains(fill_defaults=True)["comp_en"]
        assert src.set_gains({"comp_en": 0.0 if before else 1.0})["comp_en"] == (0.0 if before else 1.0)
        assert time.monotonic() - t < qgc_s
        assert src.link.lost_count == lost_before and src.link.state == "connected"
        link = src.snapshot().link
        assert link["packet_loss_pct"] is not None and 1.0 < link["packet_loss_pct"] < 20.0, link
        assert link["radio"] is not None and link["radio"]["rssi"] == 180, link["radio"]
        assert "of 4.5 KB/s" in link["budget"], link["budget"]
        w = src.snapshot().to_api()["link"]
        assert w["link_kind"] == "radio"
    finally:
        src.stop()
        vehicle.kill()
        relay.close()
