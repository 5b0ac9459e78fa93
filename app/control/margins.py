"""Stability margins of the attitude loop, per axis: gain, phase, delay and disk margin.

The loop of one axis, linearised around hover (W ≈ I) and broken at the controller's output u
(the commanded η̈, rad/s²):

    plant      η_meas = k·e^(−sT) / (s²(τ_p s + 1)) · u        k = thrust gain · J_nom / J_true,
                                                            τ_p the plant's motor lag, T a pure delay
    PID        u = −(K_d + K_i/s)(s + K_p) η_meas               (compensation off)
    compensated u = −K_d (s + K_p) η_meas − δ̂,   δ̂ = F(s)·(s² η_meas − u/(τ_n s + 1))
                                                            (τ_n: the lag the observer's input model assumes)
so L(s) = C(s)P(s) for the PID and L(s) = K_d(s + K_p)P(s) + F(s)(s²P(s) − 1/(τ_n s + 1)) with
compensation: with an exact model (k = 1, τ_p = τ_n, T = 0) the observer drops out of L — it only
rejects the disturbance — and every model error reaches the loop through F(s) times that error.

The observers' F(s) (the transfer from the "apparent" disturbance s²η − u_obs to δ̂):
- ESO (gains 3h, 3h², h³): F = h³/(s + h)³, exactly.
- DHGO: x̂₁' = x̂₂ − 2h e₁, x̂₂' = u + δ̂ − h² e₁, δ̂' = −c h² ‖e_o‖ sign(e₁), so
  F = k₃/(s³ + 2h s² + h² s + k₃) with k₃ standing for c h²·(‖e_o‖ sign(e₁))/e₁. That ratio is the
  discontinuity, and how it is treated decides the answer:
  * ``"describing-function"`` (default): e₂ = (s + 2h)e₁ holds exactly for the observer's error, so
    for a sinusoidal e₁ of frequency ω the term ‖e_o‖ sign(e₁) is a fixed periodic wave whose
    fundamental, relative to e₁, is N(ω) — complex (e₂ leads e₁) and independent of the amplitude
    (the term is homogeneous of degree 1). k₃ = c h² N(ω). This predicts the observer's own limit
    cycle at c ≈ 2.1 (ω ≈ 1.5h), close to the measured limit (DESIGN: c = 1.5 holds, c = 2 diverges).
  * ``"design"``: DESIGN's ‖e_o‖ ≈ 2h|e₁|, k₃ = 2c h³ (real). It puts the observer's own stability
    limit at c = 1, which the measurements contradict; kept for comparison.
  The boundary-layer DHGO (dhgo-sat) is treated as the DHGO (its behaviour outside the layer; inside
  it, sat(e₁/ε) makes the correction quadratic in e₁ and the linearisation degenerate).
- dhgo-lag (``app/control/lag_observer.py``): the DHGO with its lag estimate converged, i.e. τ_n
  replaced by τ_p + T (a first-order stand-in for the delay it learns as lag), clipped to the
  range τ̂ may take (5–150 ms).

One discrete-time effect is kept: the firmware hands the observer the lagged command of the
previous tick, so its input path carries one control period of delay (``observer_input_delay_s``;
it moves the DHGO's predicted delay margin from 5.6 to 6.5 ms, against 7.0–7.5 ms simulated).
Ignored: the rate and integrator limits, the mixer's saturation, the position loop (an order of
magnitude slower), the rest of the 1 kHz sampling (well under a millisecond of phase).

Margins (computed on a dense frequency grid, numpy only):
- gain margin: 1/|L| where the phase crosses −180° (upper: by how much the loop gain may grow;
  ``gain_margin_low_db`` by how much it may shrink, when the loop is conditionally stable);
- phase margin 180° + ∠L at the gain crossover(s), the smallest; ``loop_delay_margin_s``: the
  smallest PM_i/ω_i — a pure delay of the whole loop at the break point;
- ``delay_margin_s`` (the airframe delay margin): the smallest extra pure delay *in the plant*
  (sensor, ESC latency: P → P·e^(−sT)) that destabilises the loop. For the PID it equals PM/ω_c;
  with compensation it is much smaller, because the observer's own input path is not delayed;
- ``motor_lag_limit_s``: the plant motor lag at which the loop goes unstable. Both are found by
  scanning the Nyquist test (then bisection), with F(jω) computed once;
- disk margin (balanced, σ = 0, Seiler et al. 2020): α = 2/max_ω |(1 − L)/(1 + L)|, i.e.
  1/‖(S − T)/2‖∞; the loop tolerates any simultaneous gain/phase change in the disk
  [(2−α)/(2+α), (2+α)/(2−α)] with ±2·atan(α/2);
- stable: the Nyquist criterion on the same grid (the open loop has poles at 0 and in the left
  half plane only; the integrators are indented around).
"""
from __future__ import annotations

import functools
import math
from dataclasses import asdict, dataclass
from typing import Callable, Mapping

import numpy as np

from app.control.kernels.observer import TAU_HAT_MAX_S, TAU_HAT_MIN_S

OBSERVER_MODELS = ("dhgo", "dhgo-sat", "eso", "dhgo-lag")
LINEARISATIONS = ("describing-function", "design")
W_MIN_RAD_S, W_MAX_RAD_S, N_W = 1e-3, 1e5, 5000
_THETA = (np.arange(256) + 0.5) * (2.0 * np.pi / 256)  # midpoints: sign(e₁) is never evaluated at 0


def _describing_function_exact(w: np.ndarray, h: float) -> np.ndarray:
    z = 1j * w + 2.0 * h
    mag, phase = np.abs(z), np.angle(z)
    th = _THETA[None, :]
    e1 = np.sin(th)
    e2 = mag[:, None] * np.sin(th + phase[:, None])
    n = np.sqrt(e1 * e1 + e2 * e2) * np.sign(e1)
    b1 = 2.0 * np.mean(n * np.sin(th), axis=1)
    a1 = 2.0 * np.mean(n * np.cos(th), axis=1)
    return b1 + 1j * a1


_DF_W = np.geomspace(W_MIN_RAD_S / 10.0, W_MAX_RAD_S * 10.0, 600)


@functools.lru_cache(maxsize=64)
def _df_table(h: float) -> np.ndarray:
    return _describing_function_exact(_DF_W, h)


def dhgo_describing_function(w_rad_s: np.ndarray, h: float) -> np.ndarray:
    """N(ω): the fundamental of ‖e_o‖·sign(e₁) over e₁ = sin(ωt), with e₂ = (jω + 2h)e₁.

    Computed on a 600-point log grid and interpolated in log ω (it is smooth; < 1e-4 relative).
    """
    w = np.atleast_1d(np.asarray(w_rad_s, dtype=float))
    table = _df_table(float(h))
    lw = np.log(np.clip(w, _DF_W[0], _DF_W[-1]))
    return np.interp(lw, np.log(_DF_W), table.real) + 1j * np.interp(lw, np.log(_DF_W), table.imag)


@functools.lru_cache(maxsize=64)
def dhgo_limit_c(h: float, linearisation: str = "describing-function") -> float:
    """The c at which the linearised DHGO oscillates by itself (its own stability limit).

    ``design``: s³ + 2h s² + h² s + 2c h³ is Hurwitz for c < 1. Describing function: the c and ω
    where c h² N(ω) = 2h ω² + jω(ω² − h²) (the characteristic equation at s = jω) — about 2.1.
    """
    if linearisation == "design":
        return 1.0
    w = np.geomspace(0.2 * h, 5.0 * h, 4000)
    c = (2.0 * h * w * w + 1j * w * (w * w - h * h)) / (h * h * _describing_function_exact(w, h))
    i = _crossings(c.imag)
    return float(min(_interp(k, c.imag, c.real) for k in i)) if len(i) else math.inf


@dataclass(frozen=True)
class AxisLoop:
    """One attitude axis: the controller's gains, its observer, and the plant it actually flies."""

    kp: float  # angle gain, 1/s
    kd: float  # rate gain, 1/s
    ki: float  # rate integral, 1/s² (PID only)
    compensation: bool
    observer: str = "dhgo"
    h: float = 30.0
    c: float = 1.0
    plant_gain: float = 1.0  # thrust gain · J_nom/J_true
    plant_motor_tau_s: float = 0.022
    model_motor_tau_s: float = 0.020  # the lag the observer's input model assumes
    delay_s: float = 0.0  # pure delay in the loop (sensor delay), s
    linearisation: str = "describing-function"
    # the firmware hands the observer the lagged command of the previous tick: one control period late
    observer_input_delay_s: float = 0.001

    def __post_init__(self) -> None:
        if self.observer not in OBSERVER_MODELS:
            raise ValueError(f"unknown observer {self.observer!r} (choose from {', '.join(OBSERVER_MODELS)})")
        if self.linearisation not in LINEARISATIONS:
            raise ValueError(f"linearisation must be one of {', '.join(LINEARISATIONS)}, got {self.linearisation!r}")
        for name in ("kp", "kd", "h", "c", "plant_gain", "plant_motor_tau_s", "model_motor_tau_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a positive finite number, got {v!r}")
        for name in ("ki", "delay_s", "observer_input_delay_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {v!r}")

    @property
    def integrators(self) -> int:
        """Poles of L at s = 0: two from the plant, one more from the PID's integral."""
        return 3 if (not self.compensation and self.ki > 0) else 2

    def observer_filter(self, s: np.ndarray) -> np.ndarray:
        """F(s): the observer's δ̂ per unit of apparent disturbance s²η − u_obs."""
        h = self.h
        if self.observer == "eso":
            return h ** 3 / (s + h) ** 3
        if self.linearisation == "design":
            k3 = 2.0 * self.c * h ** 3
        else:
            k3 = self.c * h * h * dhgo_describing_function(s.imag, h)
        return k3 / (s ** 3 + 2.0 * h * s * s + h * h * s + k3)

    def pieces(self, w_rad_s: np.ndarray, plant_motor_tau_s: float | None = None,
               delay_s: float | None = None, observer_filter: np.ndarray | None = None):
        """(A, B) with L(jω) = A·e^(−jωT) + B: A is what goes through the plant (and its delay T),
        B what does not (the observer's own input model). ``plant_motor_tau_s``/``delay_s`` override
        the loop's (for the margin scans); ``observer_filter`` is F(jω) if already computed."""
        s = 1j * np.asarray(w_rad_s, dtype=float)
        tau_p = self.plant_motor_tau_s if plant_motor_tau_s is None else plant_motor_tau_s
        delay = self.delay_s if delay_s is None else delay_s
        p0 = self.plant_gain / (s * s * (tau_p * s + 1.0))  # the plant without its delay
        pd = self.kd * (s + self.kp)
        if not self.compensation:
            return (pd + self.ki * (s + self.kp) / s) * p0, np.zeros_like(s)
        f = self.observer_filter(s) if observer_filter is None else observer_filter
        tau_model = self.model_motor_tau_s
        if self.observer == "dhgo-lag":  # its converged lag estimate: the delay is learnt as lag, within its range
            tau_model = min(TAU_HAT_MAX_S, max(TAU_HAT_MIN_S, tau_p + delay))
        return (pd + f * s * s) * p0, -f * np.exp(-s * self.observer_input_delay_s) / (tau_model * s + 1.0)

    def response(self, w_rad_s: np.ndarray) -> np.ndarray:
        """L(jω), the loop broken at the controller output (negative feedback: 1 + L)."""
        a, b = self.pieces(w_rad_s)
        return a * np.exp(-1j * np.asarray(w_rad_s, dtype=float) * self.delay_s) + b


@dataclass(frozen=True)
class Margins:
    stable: bool
    gain_margin_db: float | None  # None: the phase never crosses −180° below |L| = 1
    gain_margin_low_db: float | None  # None: no lower limit (not conditionally stable)
    phase_margin_deg: float | None  # None: |L| never crosses 1
    crossover_rad_s: float | None
    loop_delay_margin_s: float | None  # classic PM/ω_c: a delay of everything at the loop break
    delay_margin_s: float | None  # extra pure delay in the airframe (sensor/ESC latency) that destabilises
    motor_lag_limit_s: float | None  # the plant motor lag at which the loop goes unstable (None: > scan)
    disk_alpha: float
    disk_gain_margin_db: float | None  # None: unbounded (α ≥ 2)
    disk_phase_margin_deg: float

    def as_dict(self) -> dict:
        return asdict(self)

    @property
    def delay_margin_ms(self) -> float | None:
        return None if self.delay_margin_s is None else 1e3 * self.delay_margin_s


def _crossings(x: np.ndarray) -> np.ndarray:
    """Indices i where x changes sign between i and i + 1."""
    return np.nonzero(np.signbit(x[:-1]) != np.signbit(x[1:]))[0]


def _interp(i: int, x: np.ndarray, y: np.ndarray) -> float:
    """y at the zero of x, linearly between samples i and i + 1."""
    t = x[i] / (x[i] - x[i + 1])
    return float(y[i] + t * (y[i + 1] - y[i]))


def default_grid() -> np.ndarray:
    return np.geomspace(W_MIN_RAD_S, W_MAX_RAD_S, N_W)


def unstable_closed_loop_poles(return_difference: np.ndarray, integrators: int) -> int:
    """Closed-loop poles in the right half plane, by the Nyquist criterion, from 1 + L(jω) on a
    grid from ω ≪ crossover to ω where |L| ≪ 1. The open loop may have ``integrators`` poles at 0
    (the contour goes round them on the right) and must have no others in the right half plane."""
    if not np.all(np.abs(return_difference) > 1e-12):
        return 1
    phi = np.unwrap(np.angle(return_difference))
    # the indentation: 1 + L ≈ K/sᵏ turns by −kπ; δ corrects for the grid not starting at ω = 0
    delta = (phi[0] + integrators * math.pi / 2.0 + math.pi) % (2.0 * math.pi) - math.pi
    total = 2.0 * (phi[-1] - phi[0]) - integrators * math.pi + 2.0 * delta
    return int(round(-total / (2.0 * math.pi)))


def loop_margins(response: Callable[[np.ndarray], np.ndarray], integrators: int,
                 w_rad_s: np.ndarray | None = None) -> Margins:
    """Classical margins of the negative-feedback loop 1 + L, from the frequency response L(jω).

    ``integrators``: the poles of L at s = 0 (all other open-loop poles must be stable). The
    delay margin here is the classic PM/ω_c (a delay of the whole loop); an attitude axis's
    ``delay_margin_s`` and ``motor_lag_limit_s`` come from ``axis_margins``.
    """
    w = default_grid() if w_rad_s is None else np.asarray(w_rad_s, dtype=float)
    big_l = response(w)
    mag = np.abs(big_l)
    lw = np.log(w)
    rd = 1.0 + big_l
    stable = unstable_closed_loop_poles(rd, integrators) == 0

    # gain crossovers: phase and delay margins
    pm_deg = dm_s = wc = None
    ang = np.angle(big_l)
    logmag = np.log(mag)
    for i in _crossings(logmag):
        wi = math.exp(_interp(i, logmag, lw))
        li = response(np.array([wi]))[0]
        pm = math.degrees(math.pi + np.angle(li))  # in (0, 360]; map to (−180, 180]
        pm = pm - 360.0 if pm > 180.0 else pm
        if pm_deg is None or pm < pm_deg:
            pm_deg = pm
        dm = math.radians(pm) / wi if pm > 0 else 0.0
        if dm_s is None or dm < dm_s:
            dm_s, wc = dm, wi
    # phase crossovers (Im L = 0 with Re L < 0): gain margins
    gm_up = gm_low = None
    for i in _crossings(big_l.imag):
        if big_l.real[i] >= 0 or abs(ang[i]) < math.pi / 2:
            continue
        m = math.exp(_interp(i, big_l.imag, logmag))
        if m < 1.0:
            gm_up = 1.0 / m if gm_up is None else min(gm_up, 1.0 / m)
        else:
            gm_low = 1.0 / m if gm_low is None else max(gm_low, 1.0 / m)
    # disk margin (balanced)
    peak = float(np.max(np.abs((1.0 - big_l) / rd)))
    alpha = 2.0 / peak if peak > 0 else math.inf
    disk_gm = None if alpha >= 2.0 - 1e-9 else 20.0 * math.log10((2.0 + alpha) / (2.0 - alpha))
    disk_pm = math.degrees(2.0 * math.atan(alpha / 2.0))
    if not stable:
        return Margins(False, None, None, pm_deg, wc, 0.0, 0.0, None, 0.0, None, 0.0)
    return Margins(True, None if gm_up is None else 20.0 * math.log10(gm_up),
                   None if gm_low is None else 20.0 * math.log10(gm_low), pm_deg, wc, dm_s, dm_s, None,
                   alpha, disk_gm, disk_pm)


DELAY_SCAN_S = (0.0, 0.3, 0.001)  # from, to, step of the airframe-delay scan
LAG_SCAN_TO_S, LAG_SCAN_STEP_S = 0.3, 0.002  # the motor-lag scan (from the plant's lag up)
SCAN_DECIMATION = 4  # the scans run on every 4th frequency of the grid


def _first_unstable(stable_at: Callable[[float], bool], lo: float, hi: float, step: float) -> float | None:
    """The smallest x in [lo, hi] where ``stable_at`` turns False (scan, then bisection), or None."""
    prev = lo
    for x in np.arange(lo, hi + step / 2, step):
        x = float(x)
        if not stable_at(x):
            if x == lo:
                return lo
            a, b = prev, x
            for _ in range(12):
                mid = 0.5 * (a + b)
                a, b = (mid, b) if stable_at(mid) else (a, mid)
            return 0.5 * (a + b)
        prev = x
    return None


def axis_margins(loop: AxisLoop, w_rad_s: np.ndarray | None = None) -> Margins:
    """All margins of one attitude axis: the classical ones, plus the extra airframe delay that
    destabilises it and the motor lag at which it goes unstable (each found with the Nyquist test
    on the linearised loop; the observer's F(jω) is computed once)."""
    w = default_grid() if w_rad_s is None else np.asarray(w_rad_s, dtype=float)
    m = loop_margins(loop.response, loop.integrators, w)
    if (loop.compensation and loop.observer not in ("eso", "indi")
            and loop.c >= dhgo_limit_c(loop.h, loop.linearisation)):
        # the observer oscillates by itself: the Nyquist count assumed a stable F(s)
        return Margins(False, None, None, m.phase_margin_deg, m.crossover_rad_s, 0.0, 0.0, None, 0.0, None, 0.0)
    if not m.stable:
        return m
    w = w[::SCAN_DECIMATION]  # the scans need the winding only: a coarser grid does (checked in the tests)
    f = loop.observer_filter(1j * w) if loop.compensation else None
    k = loop.integrators
    rot = -1j * w
    a0, b0 = loop.pieces(w, observer_filter=f)

    def stable_with_delay(extra_s: float) -> bool:
        return unstable_closed_loop_poles(1.0 + a0 * np.exp(rot * (loop.delay_s + extra_s)) + b0, k) == 0

    def stable_with_lag(tau_s: float) -> bool:
        a, b = loop.pieces(w, plant_motor_tau_s=tau_s, observer_filter=f)
        return unstable_closed_loop_poles(1.0 + a * np.exp(rot * loop.delay_s) + b, k) == 0

    delay_margin = _first_unstable(stable_with_delay, *DELAY_SCAN_S)
    lag_limit = _first_unstable(stable_with_lag, loop.plant_motor_tau_s, LAG_SCAN_TO_S, LAG_SCAN_STEP_S)
    return Margins(True, m.gain_margin_db, m.gain_margin_low_db, m.phase_margin_deg, m.crossover_rad_s,
                   m.loop_delay_margin_s, delay_margin, lag_limit, m.disk_alpha, m.disk_gain_margin_db,
                   m.disk_phase_margin_deg)


# --- the whole controller -------------------------------------------------------------------
AXES = ("roll", "pitch", "yaw")


@dataclass(frozen=True)
class PlantView:
    """The plant the margins are computed against (the simulator's airframe as flown, or the
    controller's own model when nothing better is known)."""

    motor_tau_s: float
    inertia_kg_m2: tuple[float, float, float]
    thrust_gain: float = 1.0
    sensor_delay_s: float = 0.0


def axis_loops(gains: Mapping[str, float], observer: str, compensation: bool, plant: PlantView,
               model_inertia_kg_m2: tuple[float, float, float], model_motor_tau_s: float,
               linearisation: str = "describing-function") -> dict[str, AxisLoop]:
    """The three axis loops of the flight controller with ``gains`` on ``plant``."""
    kp = (gains["att_kp"], gains["att_kp"], gains["yaw_kp"])
    kd = (gains["rate_kd"], gains["rate_kd"], gains["yaw_kd"])
    ki = (gains["rate_ki"], gains["rate_ki"], gains["yaw_ki"])
    return {axis: AxisLoop(kp=kp[i], kd=kd[i], ki=ki[i], compensation=compensation, observer=observer,
                           h=gains["obs_h"], c=gains["obs_c"],
                           plant_gain=plant.thrust_gain * model_inertia_kg_m2[i] / plant.inertia_kg_m2[i],
                           plant_motor_tau_s=plant.motor_tau_s, model_motor_tau_s=model_motor_tau_s,
                           delay_s=plant.sensor_delay_s, linearisation=linearisation)
            for i, axis in enumerate(AXES)}


def controller_margins(gains: Mapping[str, float], observer: str, compensation: bool, plant: PlantView,
                       model_inertia_kg_m2: tuple[float, float, float], model_motor_tau_s: float,
                       linearisation: str = "describing-function") -> dict[str, Margins]:
    loops = axis_loops(gains, observer, compensation, plant, model_inertia_kg_m2, model_motor_tau_s, linearisation)
    return {axis: axis_margins(loop) for axis, loop in loops.items()}


def margins_summary(per_axis: Mapping[str, Margins]) -> dict:
    """JSON: each axis's margins, and the worst delay/phase/disk margin over roll and pitch."""
    rp = [per_axis["roll"], per_axis["pitch"]]
    out = {axis: m.as_dict() for axis, m in per_axis.items()}
    out["worst_roll_pitch"] = {
        "stable": all(m.stable for m in rp),
        "delay_margin_s": min((m.delay_margin_s or 0.0) for m in rp),
        "phase_margin_deg": min((m.phase_margin_deg if m.phase_margin_deg is not None else 0.0) for m in rp),
        "disk_alpha": min(m.disk_alpha for m in rp),
    }
    return out
