"""``MavlinkSource`` against ``gustguard vehicle`` of either flavour (in process, real UDP on loopback):
every mode name the vehicle flies maps to the right HEARTBEAT custom_mode and back; a bad takeoff
altitude sends nothing; the ground-side estimate uses the frame the vehicle reports (X, + via
ArduPilot FRAME_TYPE, + via PX4's CA_ROTOR geometry) and is right for it, and is refused for a
frame it does not model."""
from __future__ import annotations

import math
import time

import pytest

from app.vehicles import frames, modes
from app.vehicles.mavlink_link.source import MavlinkSource
from app.vehicles.mavlink_vehicle.config import VehicleConfig
from app.vehicles.mavlink_vehicle.vehicle import MavlinkVehicle
from tests.support.mavlink_support import free_udp_port, poll

pytestmark = [pytest.mark.slow]


def _wait(pred, timeout: float, step: float = 0.02):
    return poll(pred, timeout, step)


class Flight:
    def __init__(self, **config) -> None:
        port = free_udp_port()
        self.src = MavlinkSource(f"udpin:127.0.0.1:{port}")
        self.vehicle = MavlinkVehicle(VehicleConfig(connection=f"udpout:127.0.0.1:{port}", **config))

    def __enter__(self) -> "Flight":
        self.src.start()
        self.vehicle.start()
        assert self.src.wait_connected(20.0)
        assert _wait(lambda: self.src.frame is not None, 10.0), "frame not resolved"
        return self

    def __exit__(self, *exc) -> None:
        self.vehicle.stop()
        self.src.stop()


# the modes the simulated vehicle flies, by flavour, set on the ground (disarmed) then in the air
FLYABLE = {"px4": ("POSCTL", "AUTO.LOITER", "AUTO.RTL", "AUTO.LAND", "POSCTL"),
           "ardupilot": ("LOITER", "POSHOLD", "ALT_HOLD", "BRAKE", "RTL", "SMART_RTL", "LAND", "GUIDED",
                         "STABILIZE")}


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_mode_names_map_to_the_heartbeat_custom_mode_and_back(autopilot):
    with Flight(autopilot=autopilot, stock=True, prearm_delay_s=0.0) as f:
        src = f.src
        assert src.autopilot_kind == autopilot and src.mode_names() == modes.mode_names(autopilot)
        for name in FLYABLE[autopilot]:
            result = src.set_mode(name)
            assert result.confirmed, name
            hb = src.link.heartbeat
            assert hb.custom_mode == modes.custom_mode(autopilot, name), name  # the number on the wire
            assert src.snapshot().mode == name  # and back
        other = "GUIDED" if autopilot == "px4" else "POSCTL"
        with pytest.raises(ValueError):
            src.set_mode(other)  # never sent as the other flavour's number


@pytest.mark.parametrize("bad", [math.nan, -5.0, 0.0, 1e6, math.inf])
def test_a_bad_takeoff_altitude_sends_nothing(bad):
    port = free_udp_port()
    src = MavlinkSource(f"udpin:127.0.0.1:{port}")  # not started: whatever it would send stays queued here
    sent = []
    src.io.send = lambda msg: sent.append(msg) or True
    with pytest.raises(ValueError, match="altitude_m"):
        src.takeoff(bad)
    assert sent == []


def _estimate_error(f: Flight, seconds: float = 4.0):
    """(RMS error, RMS truth) per axis of the ground-side estimate against the simulator's truth."""
    assert _wait(lambda: f.src.snapshot().estimate is not None, 8.0), f.src.snapshot().link["estimate_input"]
    time.sleep(1.0)
    est, tru, last = [], [], None
    t_end = time.monotonic() + seconds
    while time.monotonic() < t_end:
        s = f.src.snapshot()
        if s.t_s != last and s.estimate is not None:
            last = s.t_s
            est.append(s.estimate)
            tru.append(f.vehicle.disturbance)
        time.sleep(0.004)
    assert len(est) > 5 * seconds  # enough samples (ATTITUDE is 50 Hz; a loaded box delivers far fewer)
    out = []
    for axis in range(3):
        err = math.sqrt(sum((a[axis] - b[axis]) ** 2 for a, b in zip(est, tru)) / len(est))
        rms = math.sqrt(sum(b[axis] ** 2 for b in tru) / len(tru))
        out.append((err, rms))
    return out


@pytest.mark.parametrize(("autopilot", "frame", "label"), [("ardupilot", "plus", "quad +"), ("px4", "plus", "quad +"),
                                                           ("ardupilot", "x", "quad X")])
def test_the_ground_estimate_uses_the_frame_the_vehicle_reports(autopilot, frame, label):
    with Flight(autopilot=autopilot, frame=frame, start="hover", stock=True, seed=2, prearm_delay_s=0.0) as f:
        s = f.src.snapshot()
        assert s.link["frame"] == label and s.link["frame_known"] is True
        errors = _estimate_error(f)
        assert f.src.snapshot().link["estimate_input"] == "actuator_outputs"
        for axis in (0, 1):
            err, rms = errors[axis]
            assert rms > 0.5 and err < 0.35 * rms, (axis, err, rms)
        if frame == "plus":
            # the same outputs mixed as a quad X would be wrong: what reading the frame is for
            f.src.ground_estimator.set_frame(frames.QUAD_X)
            err, rms = _estimate_error(f, 2.0)[0]
            assert err > 0.6 * rms, (err, rms)


def test_an_unknown_frame_is_labelled_and_not_estimated():
    with Flight(autopilot="ardupilot", frame="y4", start="hover", stock=True, seed=2, prearm_delay_s=0.0) as f:
        s = f.src.snapshot()
        assert "Y4" in s.link["frame"] and s.link["frame_known"] is False
        assert any("no ground-side estimate" in a for a in s.alerts)
        time.sleep(2.0)  # flying, armed, telemetry streaming: still no guess
        s = f.src.snapshot()
        assert s.armed and s.link["attitude_hz"] > 0
        assert s.estimate is None and s.link["estimate_input"] == "frame_unknown"
