"""The airframe's drag identified in flight, jointly with the wind, for the ground-side wind estimate of a
stock vehicle whose drag and mass are not gustguard's.

What the telemetry gives in steady flight is the horizontal air force per unit mass, a = F_air/m (from
the tilt and the vertical balance, ``ground_wind``: no mass, no thrust map needed, so no thrust scale to
identify either). The drag's *shape* is the nominal model's (per body axis −(k_lin + k_quad·|v|)·v on the
air-relative velocity), its size is not: the true a is c·D(v_ground − w)/m_nom with one unknown scale
c = (true drag / nominal drag)·(m_nom / m_true). So

    a_k ≈ c · D(v_k − w, attitude_k) / m_nom        for every steady sample k

with three unknowns (c, w_n, w_e), solved by least squares over the samples (``scipy.optimize``).

A hover alone cannot separate them: at v = 0 only c·D(−w) is seen, and a stronger drag in a weaker wind
reads the same (the bearing is right, the speed is not: 1.8× on a stock ArduCopter SITL). Samples at
different air-relative velocities separate them — a survey's lines flown in opposite directions give
exactly that. The calibration counts as done (``DragCalibration.calibrated``) once the steady samples hold
at least MIN_SAMPLES_EACH_WAY samples moving faster than MIN_LINE_SPEED_M_S each way along their main
direction of travel (two opposite lines) and the fit's scale is determined to within MAX_SCALE_REL_STD;
until then the estimate's speed is not trusted ("bearing only; speed not yet calibrated").

An airframe profile (mass and drag, ``airframe_profile``) sets the model instead: calibrated from the start.
"""
from __future__ import annotations

import collections
import dataclasses
import math
from typing import Optional, Sequence

import numpy as np
from scipy.optimize import least_squares

from app.control.nominal import NominalModel

SAMPLE_PERIOD_S = 0.2  # steady samples kept this often
MAX_SAMPLES = 3000  # 10 min of them (a FIFO)
SOLVE_PERIOD_S = 2.0  # the fit redone this often
MIN_LINE_SPEED_M_S = 1.5  # a sample "on a line": moving at least this fast along the main direction
MIN_SAMPLES_EACH_WAY = 25  # 5 s of steady flight each way
MAX_SCALE_REL_STD = 0.1  # the scale's 1-σ (from the fit's residuals) within 10 %
SCALE_LIMITS = (0.05, 20.0)


@dataclasses.dataclass(frozen=True)
class DragCalibration:
    """Where the identification stands: ``scale`` c (1 = gustguard's nominal airframe) once fitted, the
    wind the fit found, and whether it is trusted (``calibrated``)."""

    calibrated: bool = False
    scale: Optional[float] = None
    scale_rel_std: Optional[float] = None
    wind_ne_m_s: Optional[tuple[float, float]] = None
    samples: int = 0
    each_way: tuple[int, int] = (0, 0)
    source: str = "flight"  # "flight" (identified) | "profile" (an airframe file)

    @property
    def text(self) -> str:
        if self.source == "profile":
            return "speed from the airframe profile"
        if self.calibrated:
            return f"speed calibrated in flight (drag × {self.scale:.2f} of the nominal airframe)"
        return "bearing only; speed not yet calibrated"

    def to_api(self) -> dict:
        return {"calibrated": self.calibrated, "scale": self.scale, "scale_rel_std": self.scale_rel_std,
                "samples": self.samples, "each_way": list(self.each_way), "source": self.source, "text": self.text}


def _rot(eta: np.ndarray) -> np.ndarray:
    """Body→NED rotation matrices (k, 3, 3) from (k, 3) roll, pitch, yaw."""
    r, p, y = eta[:, 0], eta[:, 1], eta[:, 2]
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.stack([
        np.stack([cp * cy, sr * sp * cy - cr * sy, cr * sp * cy + sr * sy], axis=-1),
        np.stack([cp * sy, sr * sp * sy + cr * cy, cr * sp * sy - sr * cy], axis=-1),
        np.stack([-sp, sr * cp, cr * cp], axis=-1)], axis=1)


def nominal_drag_accel(model: NominalModel, vel_ned: np.ndarray, eta: np.ndarray, wind_ne) -> np.ndarray:
    """(k, 2) horizontal acceleration (m/s², NE) of the nominal drag at these ground velocities and
    attitudes in a horizontal wind ``wind_ne``."""
    v_air = vel_ned - np.array([wind_ne[0], wind_ne[1], 0.0])
    rot = _rot(eta)
    vb = np.einsum("kji,kj->ki", rot, v_air)  # Rᵀ v
    lin = np.array([model.drag_lin_xy_n_per_m_s, model.drag_lin_xy_n_per_m_s, model.drag_lin_z_n_per_m_s])
    quad = np.array([model.drag_quad_xy_n_per_m2_s2, model.drag_quad_xy_n_per_m2_s2, model.drag_quad_z_n_per_m2_s2])
    fb = -(lin + quad * np.abs(vb)) * vb
    return np.einsum("kij,kj->ki", rot, fb)[:, :2] / model.mass_kg


class DragCalibrator:
    """Steady samples in (``add``), the fit out (``calibration``, refreshed every SOLVE_PERIOD_S)."""

    def __init__(self, model: Optional[NominalModel] = None) -> None:
        self.model = model or NominalModel()
        self._samples: collections.deque = collections.deque(maxlen=MAX_SAMPLES)
        self._last_sample_t: Optional[float] = None
        self._last_solve_t: Optional[float] = None
        self.calibration = DragCalibration()

    def reset(self) -> None:
        """Forget the samples (a new vehicle, a reboot); the fit goes with them."""
        self._samples.clear()
        self._last_sample_t = self._last_solve_t = None
        self.calibration = DragCalibration()

    def add(self, t_s: float, accel_ne_m_s2: Sequence[float], velocity_ned_m_s: Sequence[float],
            eta_rad: Sequence[float]) -> DragCalibration:
        """One steady sample (the air force per mass, NE; ground velocity NED; attitude), kept every
        SAMPLE_PERIOD_S; the calibration as it stands."""
        if self._last_sample_t is None or t_s - self._last_sample_t >= SAMPLE_PERIOD_S or t_s < self._last_sample_t:
            self._last_sample_t = t_s
            self._samples.append((*accel_ne_m_s2[:2], *velocity_ned_m_s[:3], *eta_rad[:3]))
        if self._last_solve_t is None or t_s - self._last_solve_t >= SOLVE_PERIOD_S or t_s < self._last_solve_t:
            self._last_solve_t = t_s
            self.calibration = self.solve()
        return self.calibration

    def solve(self) -> DragCalibration:
        n = len(self._samples)
        if n < MIN_SAMPLES_EACH_WAY:
            return DragCalibration(samples=n)
        data = np.asarray(self._samples, dtype=float)
        accel, vel, eta = data[:, 0:2], data[:, 2:5], data[:, 5:8]
        each_way = _each_way(vel[:, :2])
        c0 = self.calibration.scale or 1.0
        w0 = self.calibration.wind_ne_m_s or _wind_guess(self.model, accel, vel, eta)

        def residual(x):
            c = math.exp(x[0])
            return (accel - c * nominal_drag_accel(self.model, vel, eta, (x[1], x[2]))).ravel()

        try:
            fit = least_squares(residual, np.array([math.log(c0), w0[0], w0[1]]), method="lm", max_nfev=200)
        except (ValueError, np.linalg.LinAlgError):
            return DragCalibration(samples=n, each_way=each_way)
        if not fit.success or not np.all(np.isfinite(fit.x)):
            return DragCalibration(samples=n, each_way=each_way)
        scale = math.exp(fit.x[0])
        dof = max(1, fit.fun.size - 3)
        sigma2 = float(fit.fun @ fit.fun) / dof
        try:
            cov = np.linalg.inv(fit.jac.T @ fit.jac) * sigma2
            rel_std = float(math.sqrt(max(0.0, cov[0, 0])))  # x[0] = ln c: its σ is c's relative σ
        except np.linalg.LinAlgError:
            rel_std = math.inf
        ok = (min(each_way) >= MIN_SAMPLES_EACH_WAY and rel_std <= MAX_SCALE_REL_STD
              and SCALE_LIMITS[0] <= scale <= SCALE_LIMITS[1])
        return DragCalibration(calibrated=ok, scale=scale, scale_rel_std=rel_std,
                               wind_ne_m_s=(float(fit.x[1]), float(fit.x[2])), samples=n, each_way=each_way)


def _each_way(vel_ne: np.ndarray) -> tuple[int, int]:
    """Samples moving faster than MIN_LINE_SPEED_M_S one way and the other along the main direction of travel."""
    fast = vel_ne[np.hypot(vel_ne[:, 0], vel_ne[:, 1]) >= MIN_LINE_SPEED_M_S]
    if len(fast) < 2:
        return (len(fast), 0)
    # the main direction: the principal axis of the fast velocities (sign-free: v and −v alike)
    _, _, vt = np.linalg.svd(fast, full_matrices=False)
    p = vel_ne @ vt[0]
    return (int(np.sum(p >= MIN_LINE_SPEED_M_S)), int(np.sum(p <= -MIN_LINE_SPEED_M_S)))


def _wind_guess(model: NominalModel, accel, vel, eta) -> tuple[float, float]:
    """A start for the fit: the wind that makes the mean drag of the nominal model the mean air force
    (linear drag only, at the mean attitude's yaw: close enough to converge from)."""
    k = model.drag_lin_xy_n_per_m_s / model.mass_kg
    a = accel.mean(axis=0)
    v = vel[:, :2].mean(axis=0)
    return (float(v[0] + a[0] / k), float(v[1] + a[1] / k))
