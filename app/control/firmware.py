"""The flight controller ("firmware"): observer + attitude + position control + mixer.

One ``update(measurement, dt)`` per control tick returns four motor thrust commands.
The same object runs in-process against the simulator and on board the simulated
MAVLink vehicle. Gains change only through ``set_gains`` (between ticks).

The tick's maths is compiled (``app.control.kernels``, numba): this class holds the state and
parameter vectors the kernels work on and the gains behind one seam (``set_gains`` checks them and
writes every slot of ``x`` and ``p`` the kernels read; ``gains`` reads the compensation switches back
from ``x``, where a fault turns them off), and reports each tick's faults as ``faults``
(app/control/faults.py flags; whoever flies it makes alert episodes and their text from them). The
headless loops (``app.headless.hover_loop``, ``app.survey.mission_loop``) call the same
``kernels.tick.tick`` on a copy of its state.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

from app.control.gain_change import CONTROLLER_SLEW_S, settling_time_s
from app.control.indi import DEFAULT_CUTOFF_HZ, DEFAULT_SYNC_MS, indi_omega_rad_s, indi_sync_tau_s
from app.control.kernels import layout as L
from app.control.kernels import euler as KE
from app.control.kernels import fades as KF
from app.control.kernels import loops as K
from app.control.kernels import observer as KO
from app.control.kernels import tick as KT
from app.control.faults import Fault
from app.control.nominal import GRAVITY_M_S2, NominalModel
from app.control.oscillation import OscillationMonitor
from app.control.params import DEFAULT_OBSERVER, PARAM_SPECS, Gains, default_gains
from app.control.translational import POS_EPS_M
from app.control.wind_estimate import WindEstimate

# an estimate beyond this is no physical disturbance of a 1.5 kg quad: the observer diverged
ESTIMATE_LIMIT_RAD_S2 = KT.ESTIMATE_LIMIT_RAD_S2
ATTITUDE_LIMIT_RAD = KT.ATTITUDE_LIMIT_RAD
RATE_LIMIT_RAD_S = KT.RATE_LIMIT_RAD_S
POSITION_LIMIT_M = KT.POSITION_LIMIT_M
# a change of any re-initialises the observers (INDI's filters)
OBSERVER_GAINS = ("obs_h", "obs_c", "obs_eps", "indi_fc_hz", "indi_sync_ms")
# a change of either re-initialises the translational observer (δ̂_p carried over)
TRANSLATIONAL_OBSERVER_GAINS = ("obs_hp", "obs_cp")
SWITCHES = ("comp_en", "comp_pos")  # applied at once: each switch is bumpless by itself
# attitude and position controller gains: a change slews to the new value over CONTROLLER_SLEW_S
CONTROLLER_GAINS = tuple(p.name for p in PARAM_SPECS
                         if p.name not in (*OBSERVER_GAINS, *TRANSLATIONAL_OBSERVER_GAINS, *SWITCHES))
# a translational estimate beyond 3 g is no wind: the observer diverged
POS_ESTIMATE_LIMIT_M_S2 = KT.POS_ESTIMATE_LIMIT_M_S2
# the translational observer for each attitude observer (``pos_observer`` overrides it): the plain
# DHGO's sign() chatters on the nav solution's noise, so it becomes the boundary-layer DHGO there
# (app/control/translational.py, POS_EPS_M)
POS_OBSERVER_FOR = {"dhgo": "dhgo-sat", "dhgo-sat": "dhgo-sat", "dhgo-lag": "dhgo-sat", "eso": "eso",
                    "indi": "dhgo-sat"}  # INDI is an attitude law: the position loop stays the project's


@dataclass(frozen=True)
class Setpoint:
    """What the vehicle is asked to do: hold/track a position, or fly an attitude."""

    mode: str = "position"  # "position" | "attitude"
    position_ned_m: tuple[float, float, float] = (0.0, 0.0, -10.0)
    velocity_ned_m_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    yaw_rad: float = 0.0
    attitude_rad: tuple[float, float, float] = (0.0, 0.0, 0.0)  # roll, pitch, yaw (mode "attitude")
    thrust_fraction: float = 0.5  # of the nominal hover thrust ×2 (0.5 = hover) in mode "attitude"


def euler_rates(roll: float, pitch: float, p: float, q: float, r: float) -> tuple[float, float, float]:
    """η̇ = W⁻¹ω (ZYX)."""
    return KE.euler_rates(roll, pitch, p, q, r)


def body_to_euler_accel(roll: float, pitch: float, a0: float, a1: float, a2: float) -> tuple[float, float, float]:
    """W⁻¹·a (maps a body angular acceleration J⁻¹τ into Euler-angle space)."""
    return KE.body_to_euler_accel(roll, pitch, a0, a1, a2)


assert set(L.SLEW_GAINS) == set(CONTROLLER_GAINS), "kernels/layout.py SLEW_GAINS must list CONTROLLER_GAINS"


def _check_observer_gains(h: float, c: float, eps: float) -> None:
    if not (h > 0 and c > 0 and eps > 0):
        raise ValueError(f"observer gains must be positive (h={h}, c={c}, eps={eps})")


class _AxisView:
    """One axis observer of a FlightController, read from (and written into) its state vector."""

    def __init__(self, fc: "FlightController", base: int, translational: bool) -> None:
        self._fc, self._b, self._translational = fc, base, translational

    def _get(self, slot: int) -> float:
        return float(self._fc.x[self._b + slot])

    def _set(self, slot: int, value: float) -> None:
        self._fc.x[self._b + slot] = value

    estimate = property(lambda self: self._get(L.O_EST), lambda self, v: self._set(L.O_EST, v))
    angle_hat = property(lambda self: self._get(L.O_ANGLE), lambda self, v: self._set(L.O_ANGLE, v))
    rate_hat = property(lambda self: self._get(L.O_RATE), lambda self, v: self._set(L.O_RATE, v))
    tau_hat_s = property(lambda self: self._get(L.O_TAU), lambda self, v: self._set(L.O_TAU, v))

    @property
    def h(self) -> float:
        return float(self._fc.p[L.P_POS_H if self._translational else L.P_OBS_H])


class _TranslationalView:
    """The translational observer of a FlightController (three axis views)."""

    def __init__(self, fc: "FlightController", kind: str) -> None:
        self._fc = fc
        self.kind = kind
        self.axes = [_AxisView(fc, L.X_POS_OBS + i * L.OBS_N, True) for i in range(3)]

    @property
    def h(self) -> float:
        return self.axes[0].h

    @property
    def running_s(self) -> float:
        return float(self._fc.x[L.X_POS_RUNNING])

    @property
    def estimate(self) -> tuple[float, float, float]:
        return self._fc.pos_estimate


class _AttitudeView:
    """The attitude loop's state as the rest of the app reads it (kp, u, error, saturation)."""

    def __init__(self, fc: "FlightController") -> None:
        self._x = fc.x

    def _triple(self, i: int) -> tuple[float, float, float]:
        return tuple(self._x[i:i + 3].tolist())

    @property
    def compensation(self) -> bool:
        return bool(self._x[L.X_ATT_COMP])

    @property
    def kp(self):
        g = self._x[L.X_GAINS:L.X_GAINS + L.N_GAINS].tolist()
        return (g[L.G_ATT_KP], g[L.G_ATT_KP], g[L.G_YAW_KP])

    @property
    def kd(self):
        g = self._x[L.X_GAINS:L.X_GAINS + L.N_GAINS].tolist()
        return (g[L.G_RATE_KD], g[L.G_RATE_KD], g[L.G_YAW_KD])

    @property
    def ki(self):
        g = self._x[L.X_GAINS:L.X_GAINS + L.N_GAINS].tolist()
        return (g[L.G_RATE_KI], g[L.G_RATE_KI], g[L.G_YAW_KI])

    u = property(lambda self: self._triple(L.X_ATT_U))
    error_rad = property(lambda self: self._triple(L.X_ATT_ERR))
    integral = property(lambda self: list(self._triple(L.X_ATT_INT)))
    saturated = property(lambda self: [bool(v) for v in self._triple(L.X_ATT_SAT)])


class _PositionView:
    def __init__(self, fc: "FlightController") -> None:
        self._x = fc.x

    compensation = property(lambda self: bool(self._x[L.X_POS_COMP]))
    acc_cmd = property(lambda self: tuple(self._x[L.X_ACC_CMD:L.X_ACC_CMD + 3].tolist()))
    saturated = property(lambda self: bool(self._x[L.X_POS_SAT]))
    integral = property(lambda self: self._x[L.X_POS_INT:L.X_POS_INT + 3].tolist())


class FlightController:
    """The configuration, parameter and fault boundary around the compiled tick (kernels/tick.py).

    State lives in ``x`` (float64, kernels/layout.py), parameters in ``p``, the setpoint in ``s``;
    ``update`` runs one ``kernels.tick.tick`` and leaves its fault flags in ``faults``."""

    def __init__(self, model: NominalModel | None = None, gains: Gains | None = None,
                 observer: str = DEFAULT_OBSERVER, observer_input: str = "lagged", pos_observer_input: str = "applied",
                 pos_observer: str | None = None) -> None:
        """``observer_input``: "lagged" feeds the observer the command through the nominal motor
        lag (what the motors really apply, DESIGN); "raw" feeds the raw command, which with a
        15–30 ms motor lag destabilises the compensated loop at high h (kept for that test).
        ``pos_observer_input``: "applied" feeds the translational observer the specific force
        the lagged collective gives along the measured body axis (DESIGN); "commanded" feeds
        it the position loop's acceleration command (kept to show why not)."""
        if observer_input not in ("lagged", "raw"):
            raise ValueError(f"observer_input must be 'lagged' or 'raw', got {observer_input!r}")
        if pos_observer_input not in ("applied", "commanded"):
            raise ValueError(f"pos_observer_input must be 'applied' or 'commanded', got {pos_observer_input!r}")
        pos_kind = pos_observer or POS_OBSERVER_FOR.get(observer, observer)
        for name, kind in (("observer", observer), ("pos_observer", pos_kind)):
            if kind not in L.KIND_CODES:
                raise ValueError(f"unknown {name} {kind!r} (choose from {', '.join(L.KIND_CODES)})")
        if pos_kind == "indi":
            raise ValueError("pos_observer 'indi': INDI is an attitude law, not a translational observer")
        self.model = model or NominalModel()
        self.observer_kind = observer
        mdl = self.model
        if not mdl.motor_tau_s > 0:
            raise ValueError(f"model_tau_s must be > 0, got {mdl.motor_tau_s}")
        self.x = np.zeros(L.N_X)
        self.p = p = np.zeros(L.N_P)
        self.s = np.zeros(L.N_S)
        self._m = np.zeros(L.N_M)
        p[L.P_MASS] = mdl.mass_kg
        p[L.P_JX], p[L.P_JY], p[L.P_JZ] = mdl.inertia_kg_m2
        p[L.P_ARM_AXIS], p[L.P_YAW_K] = mdl.arm_m / math.sqrt(2.0), mdl.yaw_per_thrust_m
        p[L.P_TMIN], p[L.P_TMAX], p[L.P_MOTOR_TAU] = mdl.motor_thrust_min_n, mdl.motor_thrust_max_n, mdl.motor_tau_s
        p[L.P_OBS_KIND], p[L.P_POS_KIND] = L.KIND_CODES[observer], L.KIND_CODES[pos_kind]
        p[L.P_LAG_MODEL_TAU] = mdl.motor_tau_s  # the lag-learning DHGO starts from (and inverts) the nominal lag
        p[L.P_DRAG_LXY], p[L.P_DRAG_QXY] = mdl.drag_lin_xy_n_per_m_s, mdl.drag_quad_xy_n_per_m2_s2
        p[L.P_DRAG_LZ], p[L.P_DRAG_QZ] = mdl.drag_lin_z_n_per_m_s, mdl.drag_quad_z_n_per_m2_s2
        self.observer_input = observer_input
        self.pos_observer_input = pos_observer_input
        self._gains: Gains = MappingProxyType({})
        self._write_gains(gains or default_gains(), initial=True)
        x = self.x
        for i in range(3):  # the lag-learning DHGO's τ̂ starts at the nominal lag (kept over resets)
            x[L.X_OBS + i * L.OBS_N + L.O_TAU] = mdl.motor_tau_s
            x[L.X_POS_OBS + i * L.OBS_N + L.O_TAU] = mdl.motor_tau_s
        self.observers = [_AxisView(self, L.X_OBS + i * L.OBS_N, False) for i in range(3)]
        self.pos_observer = _TranslationalView(self, pos_kind)
        self.attitude = _AttitudeView(self)
        self.position = _PositionView(self)
        self.setpoint = Setpoint()
        self.faults = Fault.NONE  # the last tick's (app/control/faults.py)
        self.faults_seen = Fault.NONE  # every tick's since the start or the last reset, together
        self.oscillation = OscillationMonitor()  # a sustained attitude oscillation is a fault too
        self.reset()

    # -- configuration (between ticks) ------------------------------------
    @property
    def observer_input(self) -> str:
        return "raw" if self.p[L.P_RAW_INPUT] else "lagged"

    @observer_input.setter
    def observer_input(self, value: str) -> None:
        self.p[L.P_RAW_INPUT] = float(value == "raw")

    @property
    def pos_observer_input(self) -> str:
        return "commanded" if self.p[L.P_COMMANDED_INPUT] else "applied"

    @pos_observer_input.setter
    def pos_observer_input(self, value: str) -> None:
        self.p[L.P_COMMANDED_INPUT] = float(value == "commanded")

    @property
    def setpoint(self) -> Setpoint:
        return self._setpoint

    @setpoint.setter
    def setpoint(self, sp: Setpoint) -> None:
        s = self.s
        s[L.S_MODE] = 1.0 if sp.mode == "attitude" else 0.0
        s[L.S_POS:L.S_POS + 3] = sp.position_ned_m
        s[L.S_VEL:L.S_VEL + 3] = sp.velocity_ned_m_s
        s[L.S_YAW] = sp.yaw_rad
        s[L.S_ATT:L.S_ATT + 3] = sp.attitude_rad
        s[L.S_THRUST_FRACTION] = sp.thrust_fraction
        self._setpoint = sp

    @property
    def gains(self) -> Gains:
        """The gains in force: the last set's, with the compensation switches as the tick has them
        (a fault turns them off in ``x``)."""
        g, x = self._gains, self.x
        att, pos = float(x[L.X_ATT_COMP] != 0.0), float(x[L.X_POS_COMP] != 0.0)
        if g["comp_en"] != att or g.get("comp_pos", 0.0) != pos:
            g = self._gains = MappingProxyType({**g, "comp_en": att, "comp_pos": pos})
        return g

    def set_gains(self, gains: Gains) -> Gains:
        """New gains from the next tick on, made safe (gain_change.py): after an observer-gain
        change the observers are re-initialised on the next measurement with δ̂ carried over and
        the compensation fades from what it cancels now to the new estimate over the settling
        time; controller gains slew to their new values over CONTROLLER_SLEW_S. ValueError (nothing
        changed) on gains the controller cannot fly. Returns the gains in force."""
        self._write_gains(gains, initial=False)
        return self.gains

    def _write_gains(self, gains: Gains, initial: bool) -> None:
        """The one writer of the gains: checks them, then writes every copy the kernels read (the
        observers' ``p`` slots, the controller gains ``x[X_GAINS]`` or their slew, the switches)."""
        g = dict(gains)
        missing = [k for k in (*L.SLEW_GAINS, "obs_h", "obs_c", "obs_eps", "obs_hp", "obs_cp", "comp_en")
                   if k not in g]
        if missing:
            raise ValueError(f"gains missing {', '.join(missing)}")
        g.setdefault("comp_pos", 0.0)
        _check_observer_gains(g["obs_h"], g["obs_c"], g["obs_eps"])
        _check_observer_gains(g["obs_hp"], g["obs_cp"], POS_EPS_M)
        target = np.array([float(g[k]) for k in L.SLEW_GAINS])
        if not np.all(np.isfinite(target)):
            raise ValueError("controller gains must be finite")
        old = self._gains
        p, x = self.p, self.x
        p[L.P_OBS_H], p[L.P_OBS_C], p[L.P_OBS_EPS] = g["obs_h"], g["obs_c"], g["obs_eps"]
        p[L.P_POS_H], p[L.P_POS_C], p[L.P_POS_EPS] = g["obs_hp"], g["obs_cp"], POS_EPS_M
        p[L.P_INDI_W] = indi_omega_rad_s(g.get("indi_fc_hz", DEFAULT_CUTOFF_HZ))
        p[L.P_INDI_SYNC_TAU] = indi_sync_tau_s(g.get("indi_sync_ms", DEFAULT_SYNC_MS))
        self._gains = MappingProxyType(g)
        if initial:
            x[L.X_ATT_COMP] = float(bool(g["comp_en"]))
            x[L.X_POS_COMP] = float(bool(g["comp_pos"]))
            x[L.X_GAINS:L.X_GAINS + L.N_GAINS] = target
            x[L.X_SLEW_FROM:L.X_SLEW_FROM + L.N_GAINS] = target
            x[L.X_SLEW_TO:L.X_SLEW_TO + L.N_GAINS] = target
            x[L.X_SLEW_FRACTION], x[L.X_SLEW_DURATION] = 1.0, 1.0
            KF.blend_cancel(x)
            return
        if any(g.get(k) != old.get(k) for k in OBSERVER_GAINS):
            x[L.X_REINIT] = 1.0
            KF.blend_start(x, settling_time_s(g["obs_h"]))
        if any(g[k] != old[k] for k in TRANSLATIONAL_OBSERVER_GAINS):
            x[L.X_TRANS_REINIT] = 1.0
        KF.slew_start(x, target, CONTROLLER_SLEW_S)
        K.set_attitude_compensation(x, bool(g["comp_en"]))
        K.set_position_compensation(x, bool(g["comp_pos"]))

    @property
    def compensation_settling(self) -> bool:
        """Compensation is on but still fading in after an observer-gain change."""
        return self.compensation and bool(self.x[L.X_BLEND_WEIGHT] < 1.0)

    @property
    def compensation(self) -> bool:
        return bool(self.x[L.X_ATT_COMP])

    @property
    def position_compensation(self) -> bool:
        return bool(self.x[L.X_POS_COMP])

    def reset(self) -> None:
        x = self.x
        for i in (L.X_ATT_INT, L.X_ATT_TRANSFER, L.X_ATT_SAT, L.X_ATT_U, L.X_ATT_ERR,
                  L.X_POS_INT, L.X_POS_TRANSFER, L.X_ACC_CMD, L.X_EST, L.X_APPLIED, L.X_ETA, L.X_ETA_DOT,
                  L.X_ETA_REF, L.X_TORQUE_LAG):
            x[i:i + 3] = 0.0
        x[L.X_POS_SAT] = 0.0
        for i in range(3):
            KO.axis_reset(x, L.X_OBS + i * L.OBS_N, int(self.p[L.P_OBS_KIND]), 0.0, 0.0, 0.0)
        x[L.X_THRUST] = self.model.mass_kg * GRAVITY_M_S2
        x[L.X_CMD:L.X_CMD + 4] = x[L.X_THRUST] / 4.0
        x[L.X_OBS_FRESH], x[L.X_REINIT], x[L.X_TRANS_REINIT], x[L.X_TRANS_FRESH] = 1.0, 0.0, 0.0, 1.0
        x[L.X_HAS_GOOD] = 0.0
        self.faults = self.faults_seen = Fault.NONE
        self.oscillation.reset()
        KT.reset_translational(x, self.p, np.zeros(L.N_M))

    # -- what the rest of the app reads ---------------------------------------
    def _triple(self, i: int) -> tuple[float, float, float]:
        return tuple(self.x[i:i + 3].tolist())

    estimate = property(lambda self: self._triple(L.X_EST))  # δ̂ (rad/s²)
    applied_estimate = property(lambda self: self._triple(L.X_APPLIED))  # what the compensation cancels
    eta = property(lambda self: self._triple(L.X_ETA))
    eta_dot = property(lambda self: self._triple(L.X_ETA_DOT))
    eta_ref = property(lambda self: self._triple(L.X_ETA_REF))
    pos_estimate = property(lambda self: self._triple(L.X_POS_EST))  # δ̂_p (m/s²)
    accel_applied = property(lambda self: self._triple(L.X_ACCEL_APPLIED))
    thrust_n = property(lambda self: float(self.x[L.X_THRUST]))
    thrust_lag_n = property(lambda self: float(self.x[L.X_THRUST_LAG]))
    motor_cmd_n = property(lambda self: tuple(self.x[L.X_CMD:L.X_CMD + 4].tolist()))

    def wind_estimate(self) -> WindEstimate:
        """The horizontal wind from δ̂_p and the nominal drag model (computed on demand, once per tick)."""
        wn, we, valid = KT.wind_estimate(self.x, self.p, self.s)
        return WindEstimate(wn, we, valid)

    # -- one tick ----------------------------------------------------------
    def update(self, m, dt_s: float):
        """Four motor thrust commands (N) from one Measurement; the tick's faults in ``faults``."""
        buf = self._m
        buf[:] = m
        flags = KT.tick(self.x, self.p, self.s, buf, dt_s, False)  # a bad measurement always falls back
        if not flags & L.F_SENSOR and self.oscillation.update(float(self.x[L.X_ATT_ERR]),
                                                              float(self.x[L.X_ATT_ERR + 1]), dt_s):
            flags |= Fault.OSCILLATION
        if flags:
            self.faults = Fault(flags)
            self.faults_seen |= self.faults
        else:
            self.faults = Fault.NONE
        return tuple(self.x[L.X_CMD:L.X_CMD + 4].tolist())
