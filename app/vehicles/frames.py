"""Multirotor frame geometry: where each motor output sits and which way its rotor turns, read from
the vehicle's own parameters (pure, no pymavlink).

- ArduPilot: FRAME_CLASS (1 = quad) and FRAME_TYPE select a motor table (libraries/AP_Motors
  AP_MotorsMatrix::setup_quad_matrix: each motor's angle from the nose, clockwise, and its spin).
- PX4: CA_ROTOR_COUNT and CA_ROTORn_PX / _PY (m, body forward / right) and CA_ROTORn_KM
  (moment coefficient, positive = counter-clockwise rotor), n = 0.. for motor outputs 1..

The ground-side estimator models the applied torque from the motor outputs with this geometry,
scaled to the nominal airframe (arm length, yaw moment per newton): the vehicle gives the shape
and the motor order, the model the size. A frame that is not a plain four-rotor one (hexa,
coaxial, V-tail ...) is ``UnknownFrame`` and the ground-side estimate is not made at all.

Body FRD axes; a rotor at (x, y) (in arm lengths) with thrust T makes roll torque −y·a·T, pitch
torque x·a·T and yaw torque s·k·T (s = +1 counter-clockwise rotor, −1 clockwise).
"""
from __future__ import annotations

import dataclasses
import math
from typing import Mapping, Optional, Union


@dataclasses.dataclass(frozen=True)
class Rotor:
    x: float  # forward, in arm lengths
    y: float  # right, in arm lengths
    spin: float  # +1 counter-clockwise (seen from above), -1 clockwise


@dataclasses.dataclass(frozen=True)
class FrameGeometry:
    label: str  # "quad X", "quad +", "quad H", ...
    rotors: tuple[Rotor, ...]  # in motor-output order (SERVO_OUTPUT_RAW servo1 first)

    def torque(self, thrust_n, arm_m: float, yaw_per_thrust_m: float) -> tuple[float, float, float]:
        """Body torque (N·m: roll, pitch, yaw) of the motor thrusts (N), in output order."""
        tx = ty = tz = 0.0
        for r, t in zip(self.rotors, thrust_n):
            tx -= r.y * arm_m * t
            ty += r.x * arm_m * t
            tz += r.spin * yaw_per_thrust_m * t
        return tx, ty, tz

    def same_shape(self, other: "FrameGeometry", tol: float = 0.05) -> bool:
        """The same rotors in the same output order (positions within ``tol`` arm lengths, same spins)."""
        return len(self.rotors) == len(other.rotors) and all(
            abs(a.x - b.x) <= tol and abs(a.y - b.y) <= tol and a.spin == b.spin for a, b in zip(self.rotors, other.rotors))


@dataclasses.dataclass(frozen=True)
class UnknownFrame:
    label: str  # what the vehicle said, and why the ground model does not cover it


Frame = Union[FrameGeometry, UnknownFrame]
CCW, CW = 1.0, -1.0


def _by_angle(label: str, *motors: tuple[float, float]) -> FrameGeometry:
    """Motors as (angle from the nose in degrees, clockwise positive; spin), in output order."""
    rotors = tuple(Rotor(round(math.cos(math.radians(a)), 12), round(math.sin(math.radians(a)), 12), s)
                   for a, s in motors)
    return FrameGeometry(label, rotors)


QUAD_X = _by_angle("quad X", (45, CCW), (-135, CCW), (-45, CW), (135, CW))
QUAD_PLUS = _by_angle("quad +", (90, CCW), (-90, CCW), (0, CW), (180, CW))
QUAD_H = _by_angle("quad H", (45, CW), (-135, CW), (-45, CCW), (135, CCW))
# a Y4: two front rotors and a coaxial pair at the tail. The gustguard vehicle can fly it, the ground
# model cannot: the lower tail rotor works in the upper one's wake, so thrusts do not add as isolated
# rotors' do (ArduPilot FRAME_TYPE 19)
QUAD_Y4 = FrameGeometry("quad Y4", (Rotor(math.sqrt(0.5), math.sqrt(0.5), CCW), Rotor(-1.0, 0.0, CW),
                                    Rotor(-1.0, 0.0, CCW), Rotor(math.sqrt(0.5), -math.sqrt(0.5), CW)))

# ArduPilot FRAME_CLASS 1 (quad): FRAME_TYPE -> geometry, for the types the ground model covers
ARDUPILOT_QUAD_TYPES: dict[int, FrameGeometry] = {
    0: QUAD_PLUS,
    1: QUAD_X,
    3: QUAD_H,
    6: _by_angle("quad + (reversed spin)", (90, CW), (-90, CW), (0, CCW), (180, CCW)),
    12: _by_angle("quad X (Betaflight order)", (135, CW), (45, CCW), (-135, CCW), (-45, CW)),
    13: _by_angle("quad X (DJI order)", (45, CCW), (-45, CW), (-135, CCW), (135, CW)),
    14: _by_angle("quad X (clockwise order)", (45, CCW), (135, CW), (-135, CCW), (-45, CW)),
    18: _by_angle("quad X (Betaflight order, reversed)", (135, CCW), (45, CW), (-135, CW), (-45, CCW)),
}
ARDUPILOT_FRAME_TYPE_NAMES = {0: "PLUS", 1: "X", 2: "V", 3: "H", 4: "V-TAIL", 5: "A-TAIL", 6: "PLUSREV",
                              10: "Y6B", 11: "Y6F", 12: "BF_X", 13: "DJI_X", 14: "CW_X", 15: "I",
                              16: "NYT_PLUS", 17: "NYT_X", 18: "BF_X_REV", 19: "Y4"}
ARDUPILOT_FRAME_CLASS_NAMES = {0: "undefined", 1: "quad", 2: "hexa", 3: "octa", 4: "octa-quad", 5: "Y6",
                               6: "heli", 7: "tri", 8: "single", 9: "coax", 10: "bicopter", 11: "heli dual",
                               12: "dodeca-hexa", 13: "heli quad", 14: "deca", 15: "scripting matrix",
                               16: "6DoF scripting", 17: "dynamic scripting matrix"}
ARDUPILOT_FRAME_PARAMS = ("FRAME_CLASS", "FRAME_TYPE")
PX4_FRAME_PARAMS = ("CA_ROTOR_COUNT",) + tuple(f"CA_ROTOR{i}_{k}" for i in range(4) for k in ("PX", "PY", "KM"))
KNOWN_SHAPES = (QUAD_X, QUAD_PLUS, QUAD_H)


def ardupilot_frame(frame_class: float, frame_type: float) -> Frame:
    """The geometry FRAME_CLASS / FRAME_TYPE select, or UnknownFrame saying why there is none."""
    c, t = int(frame_class), int(frame_type)
    if c != 1:
        name = ARDUPILOT_FRAME_CLASS_NAMES.get(c, "unknown class")
        return UnknownFrame(f"{name} (FRAME_CLASS {c}): the ground model covers quadrotors only")
    geometry = ARDUPILOT_QUAD_TYPES.get(t)
    if geometry is None:
        name = ARDUPILOT_FRAME_TYPE_NAMES.get(t, "unknown type")
        return UnknownFrame(f"quad {name} (FRAME_TYPE {t}): not covered by the ground model")
    return geometry


def px4_frame(params: Mapping[str, float]) -> Frame:
    """The geometry of PX4's control-allocation parameters (CA_ROTOR_COUNT, CA_ROTORn_PX/PY/KM)."""
    n = int(params.get("CA_ROTOR_COUNT", 0))
    if n != 4:
        return UnknownFrame(f"{n} rotors (CA_ROTOR_COUNT {n}): the ground model covers quadrotors only")
    pts = [(params[f"CA_ROTOR{i}_PX"], params[f"CA_ROTOR{i}_PY"], params[f"CA_ROTOR{i}_KM"]) for i in range(4)]
    radii = [math.hypot(x, y) for x, y, _ in pts]
    if min(radii) < 1e-3 or any(km == 0.0 or not math.isfinite(km) for _, _, km in pts):
        return UnknownFrame("PX4 rotor geometry with a rotor at the centre or without a spin direction (CA_ROTORn_KM 0)")
    mean_r = sum(radii) / 4.0
    rotors = tuple(Rotor(x / mean_r, y / mean_r, CCW if km > 0 else CW) for x, y, km in pts)
    shape = FrameGeometry("quad (PX4 rotor geometry)", rotors)
    for known in KNOWN_SHAPES:
        if sorted((round(r.x, 1), round(r.y, 1), r.spin) for r in rotors) == \
                sorted((round(r.x, 1), round(r.y, 1), r.spin) for r in known.rotors):
            return FrameGeometry(known.label, rotors)
    return shape


def frame_from_params(kind: Optional[str], params: Mapping[str, float]) -> Optional[Frame]:
    """The frame once every parameter it needs has been reported; None until then."""
    if kind == "ardupilot":
        if all(p in params for p in ARDUPILOT_FRAME_PARAMS):
            return ardupilot_frame(params["FRAME_CLASS"], params["FRAME_TYPE"])
        return None
    if kind == "px4":
        if "CA_ROTOR_COUNT" in params and int(params["CA_ROTOR_COUNT"]) != 4:
            return px4_frame(params)
        if all(p in params for p in PX4_FRAME_PARAMS):
            return px4_frame(params)
        return None
    return UnknownFrame("autopilot neither PX4 nor ArduPilot: frame parameters unknown")


def frame_params(kind: Optional[str]) -> tuple[str, ...]:
    """The parameters the link reads to know the frame of autopilot ``kind``."""
    return {"ardupilot": ARDUPILOT_FRAME_PARAMS, "px4": PX4_FRAME_PARAMS}.get(kind, ())
