"""An airframe profile for the ground-side wind estimate: checked field by field (a clear error, nothing
half-applied), and, given over the API's source, trusted from the start: a stock vehicle with twice the
nominal drag hovering in a 6 m/s wind (in process, real UDP on loopback) reads the right speed without
any calibration flight, where without the profile the speed is "not yet calibrated"."""
from __future__ import annotations

import json

import pytest
from sim.plant_mismatch import PlantMismatch
from sim.wind import WindConfig

from app.control.nominal import NominalModel
from app.vehicles.mavlink_link.airframe_profile import load_profile, profile_model
from app.vehicles.mavlink_link.source import MavlinkSource
from app.vehicles.mavlink_vehicle.config import VehicleConfig
from app.vehicles.mavlink_vehicle.vehicle import MavlinkVehicle
from tests.support.mavlink_support import free_udp_port, poll


def test_a_profile_is_checked_field_by_field(tmp_path):
    nominal = NominalModel()
    m = profile_model({"mass_kg": 2.0, "drag_scale": 3.0})
    assert m.mass_kg == 2.0 and m.drag_quad_xy_n_per_m2_s2 == pytest.approx(3 * nominal.drag_quad_xy_n_per_m2_s2)
    assert m.inertia_xx_kg_m2 == nominal.inertia_xx_kg_m2  # what a profile does not give stays nominal
    for bad, word in [({"mass_kg": -1}, "mass_kg"), ({"mass_kg": float("nan")}, "mass_kg"),
                      ({"drag_scale": True}, "drag_scale"), ({"wingspan_m": 1}, "unknown field")]:
        with pytest.raises(ValueError, match=word):
            profile_model(bad)
    f = tmp_path / "af.json"
    f.write_text("{mass")
    with pytest.raises(ValueError, match="not JSON"):
        load_profile(f)
    f.write_text(json.dumps({"drag_scale": 2}))
    assert load_profile(f).drag_lin_xy_n_per_m_s == pytest.approx(2 * nominal.drag_lin_xy_n_per_m_s)
    with pytest.raises(ValueError, match="af2.json"):
        load_profile(tmp_path / "af2.json")


@pytest.mark.slow
def test_with_the_airframes_profile_the_hover_speed_holds_at_once():
    speed, from_deg = 6.0, 120.0
    port = free_udp_port()
    src = MavlinkSource(f"udpin:127.0.0.1:{port}")
    vehicle = MavlinkVehicle(VehicleConfig(
        connection=f"udpout:127.0.0.1:{port}", stock=True, start="hover", seed=6, plant=PlantMismatch(drag_scale=2.0),
        wind=WindConfig(model="constant", speed_m_s=speed, gust_m_s=0.0, from_deg=from_deg)))
    src.start()
    vehicle.start()
    try:
        assert src.wait_connected(30.0)
        w = poll(lambda: (w := src.snapshot().wind_estimate) is not None and w.bearing_valid and w, 60.0, 0.1)
        assert w and not w.valid and w.calibrated is False, w  # the nominal drag: speed not trusted
        src.set_airframe(profile_model({"drag_scale": 2.0}))
        w = poll(lambda: (w := src.snapshot().wind_estimate) is not None and w.valid and src.snapshot().t_s > 25 and w,
                 60.0, 0.1)
        assert w and w.calibrated and w.calibration == "speed from the airframe profile", w
        assert abs(w.speed_m_s - speed) < 0.15 * speed, w
        assert abs((w.from_deg - from_deg + 180.0) % 360.0 - 180.0) < 15.0, w
        src.set_airframe(None)  # forgotten: back to identifying it
        assert poll(lambda: (w := src.snapshot().wind_estimate) is None or w.calibrated is False, 10.0)
    finally:
        vehicle.stop()
        src.stop()
