"""The per-autopilot tables the link commands with (pure): mode names ↔ numbers for PX4 and
ArduCopter (never one flavour's encoding for the other), the frame geometry read from
FRAME_CLASS/FRAME_TYPE or CA_ROTOR*, the simulated vehicle's frame mixing, and the takeoff
altitude check."""
from __future__ import annotations

import math

import numpy as np
import pytest

from app.vehicles import frames, modes
from app.vehicles.mavlink_link.actions import check_takeoff_altitude
from app.vehicles.mavlink_vehicle.frame import FRAMES, FrameMixer

# ArduCopter mode numbers as DO_SET_MODE param2 took them on ArduCopter 4.7-dev SITL (notes/mavlink.md [V])
SITL_ARDUCOPTER = {"STABILIZE": 0, "ACRO": 1, "ALT_HOLD": 2, "AUTO": 3, "GUIDED": 4, "LOITER": 5, "RTL": 6,
                   "CIRCLE": 7, "LAND": 9, "DRIFT": 11, "SPORT": 13, "FLIP": 14, "AUTOTUNE": 15, "POSHOLD": 16,
                   "BRAKE": 17, "THROW": 18, "AVOID_ADSB": 19, "GUIDED_NOGPS": 20, "SMART_RTL": 21,
                   "FLOWHOLD": 22, "FOLLOW": 23, "ZIGZAG": 24, "SYSTEMID": 25, "AUTOROTATE": 26, "AUTO_RTL": 27}


def test_flavour_from_the_heartbeat_autopilot():
    assert modes.flavour(12) == "px4" and modes.flavour(3) == "ardupilot"
    assert modes.flavour(0) is None and modes.flavour(8) is None and modes.flavour(None) is None


def test_every_arducopter_name_is_its_number_and_back():
    assert modes.mode_names("ardupilot") == list(SITL_ARDUCOPTER)
    for name, number in SITL_ARDUCOPTER.items():
        assert modes.set_mode_params("ardupilot", name) == (1.0, float(number), 0.0)
        assert modes.custom_mode("ardupilot", name) == number
        assert modes.mode_name("ardupilot", number) == name
    assert modes.mode_name("ardupilot", 8) == "MODE(8)"  # a number without a name is shown as one


def test_every_px4_name_is_its_main_and_sub_mode_and_back():
    expected = {"MANUAL": (1, 0), "STABILIZED": (7, 0), "ACRO": (5, 0), "ALTCTL": (2, 0), "POSCTL": (3, 0),
                "OFFBOARD": (6, 0), "AUTO.TAKEOFF": (4, 2), "AUTO.LOITER": (4, 3), "AUTO.MISSION": (4, 4),
                "AUTO.RTL": (4, 5), "AUTO.LAND": (4, 6)}
    assert modes.mode_names("px4") == list(expected)
    for name, (main, sub) in expected.items():
        assert modes.set_mode_params("px4", name) == (1.0, float(main), float(sub))
        custom = modes.custom_mode("px4", name)
        assert custom == (main << 16) | (sub << 24)
        assert modes.mode_name("px4", custom) == name
    assert modes.canonical("px4", "hold") == "AUTO.LOITER" and modes.canonical("px4", "rtl") == "AUTO.RTL"


def test_one_flavours_names_are_refused_for_the_other():
    with pytest.raises(ValueError, match="unknown ArduPilot mode 'POSCTL'"):
        modes.set_mode_params("ardupilot", "POSCTL")
    with pytest.raises(ValueError, match="unknown ArduPilot mode 'AUTO.LOITER'"):
        modes.set_mode_params("ardupilot", "AUTO.LOITER")
    with pytest.raises(ValueError, match="unknown PX4 mode 'GUIDED'"):
        modes.set_mode_params("px4", "GUIDED")
    with pytest.raises(ValueError, match="not known"):
        modes.set_mode_params(None, "LOITER")


def _tilt_torques(geometry: frames.FrameGeometry):
    """Torque when the rotors ahead of / right of the centre give 1 N more."""
    front = [3.0 + (1.0 if r.x > 0.1 else 0.0) for r in geometry.rotors]
    right = [3.0 + (1.0 if r.y > 0.1 else 0.0) for r in geometry.rotors]
    return geometry.torque(front, 0.225, 0.016), geometry.torque(right, 0.225, 0.016)


def test_ardupilot_frame_parameters_select_the_geometry():
    assert frames.ardupilot_frame(1, 1) is frames.QUAD_X
    assert frames.ardupilot_frame(1, 0) is frames.QUAD_PLUS
    assert frames.ardupilot_frame(1, 3) is frames.QUAD_H
    for c, t, says in ((2, 1, "hexa"), (1, 19, "Y4"), (1, 2, "V"), (0, 0, "undefined"), (1, 99, "FRAME_TYPE 99")):
        frame = frames.ardupilot_frame(c, t)
        assert isinstance(frame, frames.UnknownFrame) and says in frame.label
    for g in (frames.QUAD_X, frames.QUAD_PLUS, frames.QUAD_H):
        (fr, fp, _), (rr, rp, _) = _tilt_torques(g)
        assert fp > 0 and abs(fr) < 1e-9, g.label  # more thrust ahead: nose up, no roll
        assert rr < 0 and abs(rp) < 1e-9, g.label  # more thrust on the right: roll left
    # X and H differ only in the spin: same roll/pitch, opposite yaw for the same outputs
    t = (4.0, 3.0, 3.0, 3.0)
    x, h = frames.QUAD_X.torque(t, 0.225, 0.016), frames.QUAD_H.torque(t, 0.225, 0.016)
    assert x[:2] == pytest.approx(h[:2]) and x[2] == pytest.approx(-h[2]) and x[2] != 0
    # + puts motor 1 on the right arm, X ahead-right: the same output means a different torque
    p = frames.QUAD_PLUS.torque(t, 0.225, 0.016)
    assert p[1] == pytest.approx(0.0) and x[1] > 0


def test_px4_rotor_parameters_give_the_same_geometry():
    quad_x_px4 = {"CA_ROTOR_COUNT": 4,  # PX4's generic quad X: front-right, rear-left (CCW), front-left, rear-right
                  "CA_ROTOR0_PX": 0.15, "CA_ROTOR0_PY": 0.15, "CA_ROTOR0_KM": 0.05,
                  "CA_ROTOR1_PX": -0.15, "CA_ROTOR1_PY": -0.15, "CA_ROTOR1_KM": 0.05,
                  "CA_ROTOR2_PX": 0.15, "CA_ROTOR2_PY": -0.15, "CA_ROTOR2_KM": -0.05,
                  "CA_ROTOR3_PX": -0.15, "CA_ROTOR3_PY": 0.15, "CA_ROTOR3_KM": -0.05}
    g = frames.px4_frame(quad_x_px4)
    assert g.label == "quad X" and g.same_shape(frames.QUAD_X)
    t = (3.1, 2.9, 3.3, 2.7)
    assert g.torque(t, 0.225, 0.016) == pytest.approx(frames.QUAD_X.torque(t, 0.225, 0.016))
    assert frames.frame_from_params("px4", {"CA_ROTOR_COUNT": 4}) is None  # rotors not reported yet
    six = frames.frame_from_params("px4", {"CA_ROTOR_COUNT": 6})
    assert isinstance(six, frames.UnknownFrame) and "6 rotors" in six.label


@pytest.mark.parametrize("name", sorted(FRAMES))
def test_the_simulated_frames_make_the_wrench_the_firmware_asked_for(name):
    """The vehicle's frame motors (what it reports) make the X mixer's wrench; the plant gets it back."""
    arm, k = 0.225, 0.016
    mixer = FrameMixer(name, arm, k, 8.0)
    rng = np.random.default_rng(3)
    for _ in range(20):
        x_cmd = 2.5 + rng.uniform(-0.4, 0.4, 4)
        f = mixer.frame_thrusts(x_cmd)
        want = (sum(x_cmd),) + frames.QUAD_X.torque(x_cmd, arm, k)
        got = (sum(f),) + mixer.geometry.torque(f, arm, k)
        assert got == pytest.approx(want, abs=1e-9)
        assert mixer.plant_thrusts(f) == pytest.approx(tuple(x_cmd), abs=1e-9)
    if name != "x":  # the outputs really are in another layout
        assert not np.allclose(mixer.frame_thrusts(x_cmd), x_cmd)
    ap = frames.frame_from_params("ardupilot", {k_: v for k_, (v, _) in mixer.params("ardupilot").items()})
    px = frames.frame_from_params("px4", {k_: v for k_, (v, _) in mixer.params("px4").items()})
    assert px.same_shape(mixer.geometry)
    if name == "y4":
        assert isinstance(ap, frames.UnknownFrame)
    else:
        assert ap is FRAMES[name]


@pytest.mark.parametrize("bad", [math.nan, math.inf, -5.0, 0.0, 0.5, 501.0, 1e6, "ten", None])
def test_takeoff_altitude_must_be_finite_and_sane(bad):
    with pytest.raises(ValueError, match="altitude_m"):
        check_takeoff_altitude(bad)


def test_takeoff_altitude_accepts_the_range():
    assert check_takeoff_altitude(1.0) == 1.0 and check_takeoff_altitude(10) == 10.0
    assert check_takeoff_altitude(500.0) == 500.0
