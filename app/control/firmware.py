"""The flight controller ("firmware"): observer + attitude + position control + mixer.

One ``update(measurement, dt)`` per control tick returns four motor thrust commands.
The same object runs in-process against the simulator and on board the simulated
MAVLink vehicle. Gains change only through ``set_gains`` (between ticks).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from app.control.attitude import AttitudeController
from app.control.gain_change import CONTROLLER_SLEW_S, CompensationBlend, GainSlew, reinitialise, settling_time_s
from app.control.mixer import Mixer
from app.control.nominal import GRAVITY_M_S2, NominalModel
from app.control.observers import make_observer
from app.control.params import PARAM_SPECS, Gains, default_gains
from app.control.position import PositionController
from app.control.translational import TranslationalObserver, applied_specific_force
from app.control.wind_estimate import (WIND_FILTER_TAU_S, WIND_MAX_ACCEL_M_S2, WIND_SETTLE_S, WindEstimate,
                                      wind_from_air_force)

# an estimate beyond this is no physical disturbance of a 1.5 kg quad: the observer diverged
ESTIMATE_LIMIT_RAD_S2 = 400.0
ATTITUDE_LIMIT_RAD = math.radians(80.0)
RATE_LIMIT_RAD_S = 35.0
POSITION_LIMIT_M = 1.0e5
OBSERVER_GAINS = ("obs_h", "obs_c", "obs_eps")  # a change of any re-initialises the observers
# a change of either re-initialises the translational observer (δ̂_p carried over)
TRANSLATIONAL_OBSERVER_GAINS = ("obs_hp", "obs_cp")
SWITCHES = ("comp_en", "comp_pos")  # applied at once: each switch is bumpless by itself
# attitude and position controller gains: a change slews to the new value over CONTROLLER_SLEW_S
CONTROLLER_GAINS = tuple(p.name for p in PARAM_SPECS
                         if p.name not in (*OBSERVER_GAINS, *TRANSLATIONAL_OBSERVER_GAINS, *SWITCHES))
# a translational estimate beyond 3 g is no wind: the observer diverged
POS_ESTIMATE_LIMIT_M_S2 = 30.0
# the translational observer for each attitude observer (``pos_observer`` overrides it): the plain
# DHGO's sign() chatters on the nav solution's noise, so it becomes the boundary-layer DHGO there
# (app/control/translational.py, POS_EPS_M)
POS_OBSERVER_FOR = {"dhgo": "dhgo-sat", "dhgo-sat": "dhgo-sat", "dhgo-lag": "dhgo-sat", "eso": "eso"}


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
    sr, cr = math.sin(roll), math.cos(roll)
    cp = math.cos(pitch)
    tp = math.tan(pitch)
    return (p + sr * tp * q + cr * tp * r, cr * q - sr * r, (sr * q + cr * r) / cp)


def body_to_euler_accel(roll: float, pitch: float, a0: float, a1: float, a2: float) -> tuple[float, float, float]:
    """W⁻¹·a (maps a body angular acceleration J⁻¹τ into Euler-angle space)."""
    sr, cr = math.sin(roll), math.cos(roll)
    cp, tp = math.cos(pitch), math.tan(pitch)
    return (a0 + sr * tp * a1 + cr * tp * a2, cr * a1 - sr * a2, (sr * a1 + cr * a2) / cp)


class FlightController:
    def __init__(self, model: NominalModel | None = None, gains: Gains | None = None,
                 observer: str = "dhgo", observer_input: str = "lagged", pos_observer_input: str = "applied",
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
        self.observer_input = observer_input
        self.pos_observer_input = pos_observer_input
        self.model = model or NominalModel()
        self.gains = gains or default_gains()
        self.observer_kind = observer
        g = self.gains
        self.observers = [make_observer(observer, g["obs_h"], g["obs_c"], g["obs_eps"], wrap=(i == 2))
                          for i in range(3)]
        self.attitude = AttitudeController(g, compensation=bool(g["comp_en"]))
        self.pos_observer = TranslationalObserver(pos_observer or POS_OBSERVER_FOR[observer], g["obs_hp"], g["obs_cp"])
        self.position = PositionController(g, self.model.mass_kg, observer=self.pos_observer)
        self.mixer = Mixer(self.model)
        self.setpoint = Setpoint()
        self.alerts: list[str] = []  # appended on faults; the owner drains it
        self.blend = CompensationBlend()  # fades compensation back in after an observer-gain change
        self.slew = GainSlew({k: g[k] for k in CONTROLLER_GAINS})  # what the controllers use while slewing
        self.reset()

    # -- configuration (between ticks) ------------------------------------
    def set_gains(self, gains: Gains) -> None:
        """New gains from the next tick on, made safe (gain_change.py): after an observer-gain
        change the observers are re-initialised on the next measurement with δ̂ carried over and
        the compensation fades from what it cancels now to the new estimate over the settling
        time; controller gains slew to their new values over CONTROLLER_SLEW_S."""
        observer_changed = any(gains[k] != self.gains[k] for k in OBSERVER_GAINS)
        translational_changed = any(gains[k] != self.gains[k] for k in TRANSLATIONAL_OBSERVER_GAINS)
        self.gains = gains
        for obs in self.observers:
            obs.set_gains(gains["obs_h"], gains["obs_c"], gains["obs_eps"])
        if observer_changed:
            self._reinit_pending = True
            self.blend.start(self.applied_estimate, settling_time_s(gains["obs_h"]))
        if translational_changed:
            self.pos_observer.set_gains(gains["obs_hp"], gains["obs_cp"])
            self._translational_reinit_pending = True
        self.slew.start(gains, CONTROLLER_SLEW_S)
        self.attitude.set_compensation(bool(gains["comp_en"]), self.applied_estimate)
        self.position.set_compensation(bool(gains["comp_pos"]), self.pos_estimate)

    @property
    def compensation_settling(self) -> bool:
        """Compensation is on but still fading in after an observer-gain change."""
        return self.attitude.compensation and self.blend.settling

    @property
    def compensation(self) -> bool:
        return self.attitude.compensation

    def reset(self) -> None:
        self.attitude.reset()
        self.position.reset()
        for obs in self.observers:
            obs.reset(0.0, 0.0)
        self.estimate = (0.0, 0.0, 0.0)
        self.applied_estimate = (0.0, 0.0, 0.0)  # what the compensation cancels (= estimate unless settling)
        self.eta = (0.0, 0.0, 0.0)
        self.eta_dot = (0.0, 0.0, 0.0)
        self.eta_ref = (0.0, 0.0, 0.0)
        self.thrust_n = self.model.mass_kg * GRAVITY_M_S2
        hover = self.thrust_n / 4.0
        self.motor_cmd_n = (hover, hover, hover, hover)
        self.torque_lag_n_m = [0.0, 0.0, 0.0]  # applied torque as the nominal motor lag predicts it
        self._observer_fresh = True
        self._reinit_pending = False
        self._translational_reinit_pending = False
        self._translational_fresh = True
        self._last_good = None
        self._reset_translational()

    # -- the translational axes (position compensation, wind estimate) -----
    @property
    def position_compensation(self) -> bool:
        return self.position.compensation

    def _reset_translational(self, m=None) -> None:
        pos = (0.0, 0.0, 0.0) if m is None else (m.pos_n_m, m.pos_e_m, m.pos_d_m)
        vel = (0.0, 0.0, 0.0) if m is None else (m.vel_n_m_s, m.vel_e_m_s, m.vel_d_m_s)
        self.pos_observer.reset(pos, vel)
        self.pos_estimate = (0.0, 0.0, 0.0)
        self.thrust_lag_n = self.thrust_n  # collective as the nominal motor lag predicts it
        self.accel_applied = (0.0, 0.0, 0.0)
        self._wind_cache = None
        self._wind_guess = (0.0, 0.0)
        self._air_accel_lp = [0.0, 0.0]  # δ̂_p,h through the wind reading's low-pass (m/s²)

    def _update_translational(self, m, eta, dt_s: float) -> None:
        pos = (m.pos_n_m, m.pos_e_m, m.pos_d_m)
        vel = (m.vel_n_m_s, m.vel_e_m_s, m.vel_d_m_s)
        if self.pos_observer_input == "commanded":
            a = self.position.acc_cmd
        else:
            a = applied_specific_force(self.thrust_lag_n, self.model.mass_kg, eta[0], eta[1], eta[2])
        self.accel_applied = a
        est = self.pos_observer.update(pos, vel, a, dt_s)
        if not all(math.isfinite(x) and abs(x) < POS_ESTIMATE_LIMIT_M_S2 for x in est):
            self._fall_back_position(f"translational observer diverged (|δ̂_p| ≥ {POS_ESTIMATE_LIMIT_M_S2:g} m/s² "
                                     "or non-finite); estimator reset")
            self.pos_observer.reset(pos, vel)
            self.pos_estimate = (0.0, 0.0, 0.0)
            self._air_accel_lp = [0.0, 0.0]
        else:
            self.pos_estimate = est
            k = dt_s / (WIND_FILTER_TAU_S + dt_s)
            lp = self._air_accel_lp
            lp[0] += k * (est[0] - lp[0])
            lp[1] += k * (est[1] - lp[1])

    def _fall_back_position(self, reason: str) -> None:
        if self.position.compensation:
            self.position.set_compensation(False, self.pos_estimate)
            self.gains = {**self.gains, "comp_pos": 0.0}
            reason += "; position compensation off (position PID)"
        self.alerts.append(reason)

    def wind_estimate(self) -> WindEstimate:
        """The horizontal wind from δ̂_p and the nominal drag model (computed on demand, once per tick)."""
        if self._wind_cache is not None:
            return self._wind_cache
        m = self._last_good
        if m is None:
            self._wind_cache = WindEstimate()
            return self._wind_cache
        mass = self.model.mass_kg
        force = (mass * self._air_accel_lp[0], mass * self._air_accel_lp[1])
        vel = (m.vel_n_m_s, m.vel_e_m_s, m.vel_d_m_s)
        wn, we = wind_from_air_force(self.model, force, vel, self.eta, self._wind_guess)
        if not (math.isfinite(wn) and math.isfinite(we)):
            wn, we = 0.0, 0.0
        self._wind_guess = (wn, we)
        a, d = self.accel_applied, self.pos_estimate
        accel_h = math.hypot(a[0] + d[0], a[1] + d[1])  # the observer's idea of the ground acceleration
        valid = (self.pos_observer.running_s >= WIND_SETTLE_S and self.setpoint.mode == "position"
                 and accel_h < WIND_MAX_ACCEL_M_S2 and not self.position.saturated
                 and not any(self.attitude.saturated))
        self._wind_cache = WindEstimate(wn, we, valid)
        return self._wind_cache

    def _reset_observers(self, eta, eta_dot) -> None:
        for i, obs in enumerate(self.observers):
            obs.reset(eta[i], eta_dot[i])
        self.estimate = (0.0, 0.0, 0.0)
        self._reinit_pending = False
        self.blend.cancel()

    # -- one tick ----------------------------------------------------------
    def update(self, m, dt_s: float):
        """Four motor thrust commands (N) from one Measurement."""
        if not self._plausible(m):
            return self._fault_tick("sensor value non-finite or out of range", dt_s)
        self._last_good = m
        eta = (m.roll_rad, m.pitch_rad, m.yaw_rad)
        eta_dot = euler_rates(m.roll_rad, m.pitch_rad, m.rate_p_rad_s, m.rate_q_rad_s, m.rate_r_rad_s)
        self.eta, self.eta_dot = eta, eta_dot
        jx, jy, jz = self.model.inertia_kg_m2
        if self._observer_fresh:
            self._reset_observers(eta, eta_dot)
            self._observer_fresh = False
        else:
            if self._reinit_pending:  # first tick with new observer gains
                for i, obs in enumerate(self.observers):
                    reinitialise(obs, eta[i], eta_dot[i])
                self._reinit_pending = False
            tl = self.torque_lag_n_m
            u_obs = body_to_euler_accel(eta[0], eta[1], tl[0] / jx, tl[1] / jy, tl[2] / jz)
            est = tuple(self.observers[i].update(eta[i], eta_dot[i], u_obs[i], dt_s) for i in range(3))
            if not all(math.isfinite(x) and abs(x) < ESTIMATE_LIMIT_RAD_S2 for x in est):
                self._observer_diverged(eta, eta_dot)
            else:
                self.estimate = est
        if self.slew.slewing:
            g = self.slew.step(dt_s)
            self.attitude.set_gains(g)
            self.position.set_gains(g)
        self._wind_cache = None
        if self._translational_fresh:
            self._reset_translational(m)
            self._translational_fresh = False
        else:
            if self._translational_reinit_pending:  # first tick with new translational gains
                self.pos_observer.reset((m.pos_n_m, m.pos_e_m, m.pos_d_m), (m.vel_n_m_s, m.vel_e_m_s, m.vel_d_m_s),
                                        self.pos_estimate)
                self._translational_reinit_pending = False
            self._update_translational(m, eta, dt_s)
        sp = self.setpoint
        if sp.mode == "attitude":
            thrust = sp.thrust_fraction * 2.0 * self.model.mass_kg * GRAVITY_M_S2
            self.eta_ref = sp.attitude_rad
        else:
            thrust, rr, pr, yr = self.position.update(
                (m.pos_n_m, m.pos_e_m, m.pos_d_m), (m.vel_n_m_s, m.vel_e_m_s, m.vel_d_m_s),
                sp.position_ned_m, sp.velocity_ned_m_s, sp.yaw_rad, eta, dt_s, self.pos_estimate)
            self.eta_ref = (rr, pr, yr)
        self.applied_estimate = self.blend.apply(self.estimate, dt_s)
        u = self.attitude.update(eta, eta_dot, self.eta_ref, self.applied_estimate, dt_s)
        return self._apply(eta, u, thrust, dt_s)

    def _apply(self, eta, u, thrust: float, dt_s: float):
        # τ_b = J_nom W(η) u   (Coriolis is lumped into δ, as in the paper's eq. 5)
        sr, cr = math.sin(eta[0]), math.cos(eta[0])
        sp, cp = math.sin(eta[1]), math.cos(eta[1])
        jx, jy, jz = self.model.inertia_kg_m2
        tx = jx * (u[0] - sp * u[2])
        ty = jy * (cr * u[1] + sr * cp * u[2])
        tz = jz * (-sr * u[1] + cr * cp * u[2])
        cmd, achieved = self.mixer.mix(thrust, tx, ty, tz)
        sat = self.attitude.saturated
        sat[0] = abs(achieved[1] - tx) > 1e-6
        sat[1] = abs(achieved[2] - ty) > 1e-6
        sat[2] = abs(achieved[3] - tz) > 1e-6
        alpha = 1.0 if self.observer_input == "raw" else 1.0 - math.exp(-dt_s / self.model.motor_tau_s)
        tl = self.torque_lag_n_m
        tl[0] += alpha * (achieved[1] - tl[0])
        tl[1] += alpha * (achieved[2] - tl[1])
        tl[2] += alpha * (achieved[3] - tl[2])
        # the translational observer's collective, always through the nominal lag (observer_input is the attitude's)
        self.thrust_lag_n += (1.0 - math.exp(-dt_s / self.model.motor_tau_s)) * (achieved[0] - self.thrust_lag_n)
        self.thrust_n = achieved[0]
        self.motor_cmd_n = cmd
        return cmd

    # -- faults ------------------------------------------------------------
    def _plausible(self, m) -> bool:
        if not math.isfinite(sum(m)):  # any NaN or inf makes the sum non-finite
            return False
        return (abs(m.roll_rad) < ATTITUDE_LIMIT_RAD and abs(m.pitch_rad) < ATTITUDE_LIMIT_RAD
                and abs(m.rate_p_rad_s) < RATE_LIMIT_RAD_S and abs(m.rate_q_rad_s) < RATE_LIMIT_RAD_S
                and abs(m.rate_r_rad_s) < RATE_LIMIT_RAD_S and abs(m.pos_n_m) < POSITION_LIMIT_M
                and abs(m.pos_e_m) < POSITION_LIMIT_M and abs(m.pos_d_m) < POSITION_LIMIT_M)

    def _fall_back(self, reason: str) -> None:
        if self.attitude.compensation:
            self.attitude.set_compensation(False, self.applied_estimate)
            self.gains = {**self.gains, "comp_en": 0.0}
            reason += "; compensation off (PID baseline)"
        if self.position.compensation:
            self.position.set_compensation(False, self.pos_estimate)
            self.gains = {**self.gains, "comp_pos": 0.0}
            reason += "; position compensation off (position PID)"
        self.alerts.append(reason)

    def _observer_diverged(self, eta, eta_dot) -> None:
        self._fall_back(f"observer diverged (|δ̂| ≥ {ESTIMATE_LIMIT_RAD_S2:g} rad/s² or non-finite); estimator reset")
        self._reset_observers(eta, eta_dot)

    def _fault_tick(self, reason: str, dt_s: float):
        """A bad measurement: baseline control on the last good one, estimator reset."""
        if not self.alerts or not self.alerts[-1].startswith(reason):
            self._fall_back(reason)
        self._observer_fresh = True
        self._translational_fresh = True
        self.pos_estimate = (0.0, 0.0, 0.0)
        if self._last_good is None:
            return self.motor_cmd_n
        last = self._last_good
        eta = (last.roll_rad, last.pitch_rad, last.yaw_rad)
        u = self.attitude.update(eta, self.eta_dot, self.eta_ref, (0.0, 0.0, 0.0), dt_s)
        return self._apply(eta, u, self.thrust_n, dt_s)
