"""The one parameter spec: every tunable gain and limit, declared once.

The HTTP API validates against it, the viser sliders are built from it, the MAVLink
parameter protocol exposes it (``mavlink_id``, ≤ 16 chars) and the CLI checks its
options with it. Nothing else holds a second copy of a range or a default.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from types import MappingProxyType
from typing import Mapping


@dataclass(frozen=True)
class ParamSpec:
    name: str  # key in the API / gains mapping
    mavlink_id: str  # MAVLink parameter id
    default: float
    min: float
    max: float
    unit: str
    description: str
    integer: bool = False  # only whole numbers (e.g. a 0/1 switch)
    step: float = 0.01  # slider resolution

    def check(self, value: object) -> float:
        """The value as a float, or ValueError with the reason it is refused."""
        if isinstance(value, bool):
            value = float(value)
        if not isinstance(value, (int, float)):
            raise ValueError(f"{self.name}: expected a number, got {type(value).__name__}")
        v = float(value)
        if not math.isfinite(v):
            raise ValueError(f"{self.name}: must be finite, got {v}")
        if self.integer and v != round(v):
            raise ValueError(f"{self.name}: must be a whole number, got {v}")
        if not self.min <= v <= self.max:
            raise ValueError(f"{self.name}: {v:g} outside [{self.min:g}, {self.max:g}] {self.unit}".rstrip())
        return v


# The DHGO loop s³ + 2h s² + h² s + 2h f with f = c·h² is stable only for c up to about
# 1.5 (measured: c = 1.5 holds, c = 2 diverges at h = 30); anything beyond is refused.
OBS_C_MAX = 1.5
# the translational observer's h_p (1/s): below 1 the estimate lags the wind by seconds; above
# OBS_HP_MAX nothing improves (measured nav RMS 0.11 m at 15, 0.12 at 60: README) and the nav
# solution's noise only gets more bandwidth
OBS_HP_MIN = 1.0
OBS_HP_MAX = 15.0
# INDI's filter cutoff (Hz; app/control/indi.py): below 10 Hz the filtered gyro derivative lags
# the disturbance by tens of ms; above 60 Hz the gyro noise through its derivative reaches the motors
INDI_FC_MIN_HZ = 10.0
INDI_FC_MAX_HZ = 60.0
# INDI's synchronisation lag on its torque estimate (ms), the measurement delay it is matched to: at
# 20 ms INDI keeps 27 ms of airframe delay margin on roll/pitch (15.8 ms without), as the default
# compensation keeps >= 25 ms, for ~10 % more attitude RMS on an airframe without delay (bench/study_indi.py)
INDI_SYNC_DEFAULT_MS = 20.0
INDI_SYNC_MAX_MS = 30.0

# Every gain range is a box whose every corner flies (issue 9: an allowed value must never be what
# crashes the aircraft). Corners flown 6–10 s in the demo wind (22 km/h, 20 km/h gusts), both with
# and without compensation, worst tilt: the old box had rate_kd 2 (PD too soft: 80°, flipped),
# rate_ki 500 with att_kp ≥ 12 (PID unstable, Routh kd²kp + kd·ki > kp·ki fails: 50–80°), pos_kd 0.1
# (undamped: 29°), pos_ki 2 > pos_kp·pos_kd (position loop unstable, altitude lost) and att_kp
# 0.5–3 (with rate_ki 0 and compensation off the soft PD drifts 9–11 m; stiffening it then flew the
# vehicle back at 26–36° of tilt). The box below: every corner < 25° and altitude within 1.5 m
# (tests/control/test_gain_safety.py and bench/study_gain_walk.py walk it).
PARAM_SPECS: tuple[ParamSpec, ...] = (
    ParamSpec("comp_en", "GG_COMP_EN", 1, 0, 1, "", "Disturbance compensation on (1) or PID baseline (0)",
              integer=True, step=1),
    ParamSpec("obs_h", "GG_OBS_H", 14.0, 1.0, 60.0, "1/s",
              "Observer high gain h (DHGO correction (2h, h²); ESO bandwidth)", step=0.5),
    ParamSpec("obs_c", "GG_OBS_C", 1.0, 0.05, OBS_C_MAX, "",
              "DHGO discontinuous gain: f(h) = c·h² (stable up to c ≈ 1.5)", step=0.05),
    ParamSpec("obs_eps", "GG_OBS_EPS", 0.002, 0.0001, 0.05, "rad",
              "Boundary-layer width ε of the saturated DHGO (sat(e/ε) for sign)", step=0.0001),
    ParamSpec("att_kp", "GG_ATT_KP", 6.0, 4.0, 12.0, "1/s", "Roll/pitch angle gain K_p (angle error → rate)", step=0.1),
    ParamSpec("rate_kd", "GG_RATE_KD", 30.0, 15.0, 45.0, "1/s", "Roll/pitch rate gain K_d (rate error → η̈)", step=0.5),
    ParamSpec("rate_ki", "GG_RATE_KI", 30.0, 0.0, 150.0, "1/s²", "Roll/pitch rate integral K_i (PID baseline only)",
              step=0.5),
    ParamSpec("yaw_kp", "GG_YAW_KP", 3.0, 0.2, 10.0, "1/s", "Yaw angle gain", step=0.1),
    ParamSpec("yaw_kd", "GG_YAW_KD", 8.0, 1.0, 30.0, "1/s", "Yaw rate gain", step=0.5),
    ParamSpec("yaw_ki", "GG_YAW_KI", 5.0, 0.0, 50.0, "1/s²", "Yaw rate integral (PID baseline only)", step=0.5),
    ParamSpec("pos_kp", "GG_POS_KP", 1.0, 0.4, 3.0, "1/s²", "Position gain (error → acceleration)", step=0.05),
    ParamSpec("pos_kd", "GG_POS_KD", 1.8, 1.2, 6.0, "1/s", "Velocity gain", step=0.05),
    ParamSpec("pos_ki", "GG_POS_KI", 0.2, 0.0, 0.3, "1/s³", "Position integral", step=0.01),
    ParamSpec("tilt_max", "GG_TILT_MAX", 30.0, 5.0, 45.0, "deg", "Largest roll/pitch reference", step=1.0),
    # the translational axes (DESIGN "Beyond the paper"): position compensation and its observer
    ParamSpec("comp_pos", "GG_COMP_POS", 0, 0, 1, "",
              "Position compensation on (1: a = PD − δ̂_p) or position PID (0)", integer=True, step=1),
    ParamSpec("obs_hp", "GG_OBS_HP", 5.0, OBS_HP_MIN, OBS_HP_MAX, "1/s",
              "Translational observer high gain h_p (N/E/D; the nav error is slow, keep it low)", step=0.1),
    ParamSpec("obs_cp", "GG_OBS_CP", 1.0, 0.05, OBS_C_MAX, "",
              "Translational DHGO gain: f(h_p) = c_p·h_p² (stable up to c_p ≈ 1.5)", step=0.05),
    ParamSpec("indi_fc_hz", "GG_INDI_FC", 30.0, INDI_FC_MIN_HZ, INDI_FC_MAX_HZ, "Hz",
              "INDI (observer indi): cutoff of the one 2nd-order filter on the gyro derivative and the torque "
              "estimate", step=0.5),
    ParamSpec("indi_sync_ms", "GG_INDI_SYNC", INDI_SYNC_DEFAULT_MS, 0.0, INDI_SYNC_MAX_MS, "ms",
              "INDI: lag on its torque estimate matching the delay the airframe adds to the gyro (filters, ESC)",
              step=0.5),
)

# The default compensated configuration: the lag-learning DHGO (app/control/lag_observer.py: it learns
# the motor lag and a sensor delay as extra lag online) at h 14, c 1 with rate_kd 30. Of 320 searched
# (bench/bench_default_compensation.py), the lowest attitude RMS among those that keep >= 25 ms of
# airframe delay margin, >= 100 ms motor-lag limit and >= 45° phase margin on roll and pitch
# (28.7 ms, 158 ms, 46°); the paper's DHGO at h 30 keeps 6.5 ms and 37 ms.
DEFAULT_OBSERVER = "dhgo-lag"

SPEC_BY_NAME: Mapping[str, ParamSpec] = MappingProxyType({p.name: p for p in PARAM_SPECS})
SPEC_BY_MAVLINK_ID: Mapping[str, ParamSpec] = MappingProxyType({p.mavlink_id: p for p in PARAM_SPECS})

Gains = Mapping[str, float]


class ParamError(ValueError):
    """A rejected parameter update; ``reasons`` lists every problem found."""

    def __init__(self, reasons: list[str]) -> None:
        super().__init__("; ".join(reasons))
        self.reasons = reasons


def default_gains() -> Gains:
    return MappingProxyType({p.name: float(p.default) for p in PARAM_SPECS})


def updated_gains(current: Gains, changes: Mapping[str, object]) -> Gains:
    """A new gains mapping with ``changes`` applied, all-or-nothing.

    Unknown names and out-of-range values raise ParamError listing every reason;
    ``current`` is never modified.
    """
    reasons: list[str] = []
    accepted: dict[str, float] = {}
    for name, value in changes.items():
        spec = SPEC_BY_NAME.get(name)
        if spec is None:
            reasons.append(f"{name}: unknown parameter (known: {', '.join(SPEC_BY_NAME)})")
            continue
        try:
            accepted[name] = spec.check(value)
        except ValueError as exc:
            reasons.append(str(exc))
    if reasons:
        raise ParamError(reasons)
    merged = dict(current)
    merged.update(accepted)
    return MappingProxyType(merged)


def outside_operator_range(changes: Mapping[str, float]) -> list[str]:
    """The changes that lie outside the operator's range (each as the spec's reason), for a
    study that explores past it on purpose."""
    out = []
    for name, value in changes.items():
        try:
            SPEC_BY_NAME[name].check(value)
        except (KeyError, ValueError) as exc:
            out.append(str(exc))
    return out


STUDY_RANGE_FACTOR = 10.0  # how far past the operator's maximum a study may look


def study_gains(current: Gains, changes: Mapping[str, object]) -> Gains:
    """Gains for an analysis or benchmark study (``gustguard margins``, ``bench/``): names, types
    and finiteness are checked as in ``updated_gains``, but a value may lie outside the operator's
    range (never sent to a vehicle: the operator routes use ``updated_gains``), up to
    STUDY_RANGE_FACTOR times its maximum. Negative values are still refused."""
    reasons: list[str] = []
    accepted: dict[str, float] = {}
    for name, value in changes.items():
        if name not in SPEC_BY_NAME:
            reasons.append(f"{name}: unknown parameter (known: {', '.join(SPEC_BY_NAME)})")
            continue
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(float(value)):
            reasons.append(f"{name}: expected a finite number, got {value!r}")
        elif float(value) < 0.0 or (float(value) == 0.0 and SPEC_BY_NAME[name].min > 0.0):
            reasons.append(f"{name}: must be {'positive' if SPEC_BY_NAME[name].min > 0.0 else 'zero or more'}, "
                           f"got {float(value):g}")
        elif float(value) > STUDY_RANGE_FACTOR * SPEC_BY_NAME[name].max:
            reasons.append(f"{name}: {float(value):g} is beyond {STUDY_RANGE_FACTOR:g}× the operator's maximum "
                           f"{SPEC_BY_NAME[name].max:g}")
        else:
            accepted[name] = float(value)
    if reasons:
        raise ParamError(reasons)
    merged = dict(current)
    merged.update(accepted)
    return MappingProxyType(merged)
