"""MIL-F-8785C / MIL-HDBK-1797 low-altitude Dryden turbulence: parameters and exact discretisation.

Pure functions, no state; :mod:`sim.wind` builds the stepping model on top of them.

Low altitude (10 ft <= h <= 1000 ft, h in feet, W20 = wind speed at 20 ft):

* scale lengths  ``L_w = h``,  ``L_u = L_v = h / (0.177 + 0.000823 h) ** 1.2``
* intensities    ``sigma_w = 0.1 W20``,  ``sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h) ** 0.4``
* one-sided spectra in temporal frequency omega [rad/s] for advection speed V
  (``integral_0^inf Phi(omega) d omega = sigma**2``):

  ``Phi_u = sigma_u**2 (2 L_u / (pi V)) / (1 + (L_u omega / V)**2)``

  ``Phi_v = sigma_v**2 (L_v / (pi V)) (1 + 3 (L_v omega / V)**2) / (1 + (L_v omega / V)**2)**2``
  and ``Phi_w`` likewise with ``L_w, sigma_w``.

  These are the spectra of the shaping filters
  ``H_u(s) = sigma_u sqrt(2 L_u / (pi V)) / (1 + T_u s)`` and
  ``H_v(s) = sigma_v sqrt(L_v / (pi V)) (1 + sqrt(3) T_v s) / (1 + T_v s)**2`` (``T = L / V``)
  driven by white noise of unit one-sided PSD.

Discretisation.  Written in normalised time ``t' = t / T`` each filter is a fixed, unit-variance
process scaled by sigma:

* u:  ``x' = -x + sqrt(2) m``,                             ``u = sigma_u x``
* v, w:  ``x1' = -x1 + m``,  ``x2' = -x2 + x1``,          ``v = sigma_v (sqrt(3) x1 + (1 - sqrt(3)) x2)``

with ``m`` unit-intensity white noise.  A physics step ``dt`` is a normalised step ``delta = dt / T``.
The processes are discretised *exactly* (the transition matrix and the integrated noise covariance of
the continuous process, not an Euler step), so the samples are the continuous Dryden process sampled
at ``dt``: the standard deviation and the autocorrelation are right at every step size, and a change of
altitude only changes ``delta`` and sigma, never the (unit) state variance.
"""
from __future__ import annotations

import math
from typing import NamedTuple

from sim.kernel import kernel
from sim.slots import Layout

FT_M = 0.3048
"""One foot in metres."""
ALT_MIN_FT = 10.0
ALT_MAX_FT = 1000.0
ALT_MIN_M = ALT_MIN_FT * FT_M
ALT_MAX_M = ALT_MAX_FT * FT_M

SQRT3 = math.sqrt(3.0)
V_OUT = (SQRT3, 1.0 - SQRT3)
"""Output row of the normalised second-order filter: ``y = V_OUT[0] x1 + V_OUT[1] x2``."""

# Stationary covariance of the normalised second-order state, P = [[1/2, 1/4], [1/4, 1/4]],
# and its Cholesky factor (for drawing the initial state from the stationary distribution).
P2_STATIONARY = ((0.5, 0.25), (0.25, 0.25))
P2_CHOL = (math.sqrt(0.5), 0.25 / math.sqrt(0.5), math.sqrt(0.125))  # l11, l21, l22


class DrydenParameters(NamedTuple):
    """Dryden intensities (m/s) and scale lengths (m) at one altitude (already clamped)."""

    altitude_m: float
    sigma_u: float
    sigma_v: float
    sigma_w: float
    length_u: float
    length_v: float
    length_w: float


def clamp_altitude_m(altitude_m: float) -> float:
    """Clamp an altitude above ground to the low-altitude model's range, 10 ft .. 1000 ft."""
    return _clamp(float(altitude_m))


@kernel
def _clamp(altitude_m):
    if altitude_m < ALT_MIN_M:
        return ALT_MIN_M
    if altitude_m > ALT_MAX_M:
        return ALT_MAX_M
    return altitude_m


@kernel
def _parameters(altitude_m, w20_m_s):
    """dryden_parameters' numbers, unchecked: (h_m, sigma_u, sigma_v, sigma_w, L_u, L_v, L_w)."""
    h_m = _clamp(altitude_m)
    h_ft = h_m / FT_M
    k = 0.177 + 0.000823 * h_ft
    length_w = h_m
    length_uv = h_m / k**1.2  # the ratio is dimensionless, so metres in -> metres out
    sigma_w = 0.1 * w20_m_s
    sigma_uv = sigma_w / k**0.4
    return h_m, sigma_uv, sigma_uv, sigma_w, length_uv, length_uv, length_w


def dryden_parameters(altitude_m: float, w20_m_s: float) -> DrydenParameters:
    """MIL-F-8785C low-altitude intensities and scale lengths.

    ``altitude_m`` is height above ground in metres (clamped to 10..1000 ft), ``w20_m_s`` the wind
    speed at 20 ft in m/s.  Returns sigmas in m/s and lengths in m.
    """
    if not math.isfinite(altitude_m):
        raise ValueError(f"altitude must be finite, got {altitude_m!r}")
    if not (math.isfinite(w20_m_s) and w20_m_s >= 0.0):
        raise ValueError(f"W20 must be finite and >= 0, got {w20_m_s!r}")
    return DrydenParameters(*_parameters(float(altitude_m), float(w20_m_s)))


def dryden_psd(component: str, omega_rad_s, sigma: float, length_m: float, airspeed_m_s: float):
    """Analytic one-sided Dryden PSD ``Phi(omega)`` [(m/s)^2 per rad/s]; works on floats and arrays.

    ``component`` is ``"u"`` (longitudinal, first order) or ``"v"``/``"w"`` (second order).
    Convert to a per-hertz one-sided PSD (what ``scipy.signal.welch`` returns) with
    ``S(f) = 2 pi Phi(2 pi f)``.
    """
    x = length_m * omega_rad_s / airspeed_m_s
    base = sigma * sigma * length_m / (math.pi * airspeed_m_s)
    if component == "u":
        return 2.0 * base / (1.0 + x * x)
    if component in ("v", "w"):
        return base * (1.0 + 3.0 * x * x) / (1.0 + x * x) ** 2
    raise ValueError(f"component must be 'u', 'v' or 'w', got {component!r}")


def _check_delta(delta: float) -> float:
    if delta < 0.0 or not math.isfinite(delta):
        raise ValueError(f"normalised step must be finite and >= 0, got {delta!r}")
    return float(delta)


def first_order_coefficients(delta: float) -> tuple[float, float]:
    """Exact step of the unit-variance first-order process: ``x <- a x + b n``, ``n ~ N(0, 1)``.

    ``delta = dt / T``.  ``a = exp(-delta)``, ``b = sqrt(1 - a**2)`` keeps the variance at 1.
    """
    return _first_order(_check_delta(delta))


@kernel
def _first_order(delta):
    a = math.exp(-delta)
    b = math.sqrt(-math.expm1(-2.0 * delta))
    return a, b


@kernel
def _exp_moments(delta):
    """``I_n = integral_0^delta tau**n exp(-2 tau) d tau`` for n = 0, 1, 2, accurate for any delta >= 0."""
    if delta < 0.05:
        # Power series: I_n = sum_k (-2)^k / k! * delta^(n+k+1) / (n+k+1).  Terms shrink by >= 10x.
        i0 = i1 = i2 = 0.0
        term = 1.0  # (-2 delta)^k / k!
        for k in range(20):
            i0 += term / (k + 1)
            i1 += term / (k + 2)
            i2 += term / (k + 3)
            term *= -2.0 * delta / (k + 1)
        # products, not pow(): compiled code turns pow(x, 2) into x * x, which libm's pow is not always
        return i0 * delta, i1 * (delta * delta), i2 * (delta * delta * delta)
    e = math.exp(-2.0 * delta)
    i0 = -math.expm1(-2.0 * delta) / 2.0
    i1 = (1.0 - e * (1.0 + 2.0 * delta)) / 4.0
    i2 = (2.0 - e * (2.0 + 4.0 * delta + 4.0 * delta * delta)) / 8.0
    return i0, i1, i2


def second_order_coefficients(delta: float) -> tuple[float, float, float, float, float]:
    """Exact step of the normalised second-order state (``x1' = -x1 + m``, ``x2' = -x2 + x1``).

    Returns ``(a, delta, l11, l21, l22)`` for::

        x1 <- a x1 + l11 n1
        x2 <- a (delta x1 + x2) + l21 n1 + l22 n2        (x1 on the right is the old value)

    with ``n1, n2 ~ N(0, 1)``: ``a = exp(-delta)`` and ``[[l11, 0], [l21, l22]]`` the Cholesky factor
    of the integrated noise covariance ``Q = integral_0^delta e^(A s) B B^T e^(A^T s) ds``,
    ``Q = [[I0, I1], [I1, I2]]``, ``I_n = integral_0^delta s**n e^(-2 s) ds``.
    """
    return _second_order(_check_delta(delta))


@kernel
def _second_order(delta):
    a = math.exp(-delta)
    if delta == 0.0:
        return 1.0, 0.0, 0.0, 0.0, 0.0
    i0, i1, i2 = _exp_moments(delta)
    l11 = math.sqrt(i0)
    l21 = i1 / l11
    l22 = math.sqrt(max(i2 - l21 * l21, 0.0))
    return a, delta, l11, l21, l22


# -- the stepping filter's state, one float64 array (DrydenWind's, and a compiled flight's copy) ----
# DW_X: the five unit-variance states (x_u, v1, v2, w1, w2); DW_COEF: the 17 step coefficients
# (au, bu, av, dv, v11, v21, v22, aw, dw, w11, w21, w22, sigma_u, sigma_v·V_OUT, sigma_w·V_OUT);
# DW_H, DW_TOL: the altitude they are tuned for and how far it may move before a retune (m);
# DW_W20, DW_V, DW_DT: W20 (m/s), the advection speed V (m/s), the step (s);
# DW_MEAN: the mean wind north, east (m/s); DW_AXES: along north, along east, cross north, cross east.
DRYDEN = Layout("Dryden filter")
DW_X = DRYDEN.slot("DW_X", parts=("DW_XU", "DW_V1", "DW_V2", "DW_W1", "DW_W2"))
DW_COEF = DRYDEN.slot("DW_COEF", parts=("DW_AU", "DW_BU", "DW_AV", "DW_DV", "DW_V11", "DW_V21", "DW_V22", "DW_AW",
                                        "DW_DW", "DW_W11", "DW_W21", "DW_W22", "DW_SIGMA_U", "DW_SV1", "DW_SV2",
                                        "DW_SW1", "DW_SW2"))
DW_H = DRYDEN.slot("DW_H")
DW_TOL = DRYDEN.slot("DW_TOL")
DW_W20 = DRYDEN.slot("DW_W20")
DW_V = DRYDEN.slot("DW_V")
DW_DT = DRYDEN.slot("DW_DT")
DW_MEAN = DRYDEN.slot("DW_MEAN", parts=("DW_MEAN_N", "DW_MEAN_E"))
DW_AXES = DRYDEN.slot("DW_AXES", parts=("DW_ALONG_N", "DW_ALONG_E", "DW_CROSS_N", "DW_CROSS_E"))
DW_XU, DW_V1, DW_V2, DW_W1, DW_W2 = DRYDEN.parts("DW_X")
(DW_AU, DW_BU, DW_AV, DW_DV, DW_V11, DW_V21, DW_V22, DW_AW, DW_DW, DW_W11, DW_W21, DW_W22, DW_SIGMA_U, DW_SV1, DW_SV2,
 DW_SW1, DW_SW2) = DRYDEN.parts("DW_COEF")
DW_MEAN_N, DW_MEAN_E = DRYDEN.parts("DW_MEAN")
DW_ALONG_N, DW_ALONG_E, DW_CROSS_N, DW_CROSS_E = DRYDEN.parts("DW_AXES")
N_DW = DRYDEN.size
# the five normals a step drives it with, from ``noise[i]`` on (advance)
DRYDEN_NOISE = Layout("Dryden normals of a step")
DN_U, DN_V1, DN_V2, DN_W1, DN_W2 = DRYDEN_NOISE.slots("DN_U", "DN_V1", "DN_V2", "DN_W1", "DN_W2")
N_DN = DRYDEN_NOISE.size


@kernel
def retune(dw, altitude_m):
    """The step coefficients for ``altitude_m`` (clamped), W20, V and dt in ``dw``, written into ``dw``
    with the tuned altitude and its tolerance, min(1 m, 5 % of it)."""
    h_m, sigma_u, sigma_v, sigma_w, length_u, length_v, length_w = _parameters(altitude_m, dw[DW_W20])
    step = dw[DW_DT] * dw[DW_V]
    dw[DW_AU], dw[DW_BU] = _first_order(step / length_u)
    dw[DW_AV], dw[DW_DV], dw[DW_V11], dw[DW_V21], dw[DW_V22] = _second_order(step / length_v)
    dw[DW_AW], dw[DW_DW], dw[DW_W11], dw[DW_W21], dw[DW_W22] = _second_order(step / length_w)
    dw[DW_SIGMA_U] = sigma_u
    out1, out2 = V_OUT
    dw[DW_SV1], dw[DW_SV2] = sigma_v * out1, sigma_v * out2
    dw[DW_SW1], dw[DW_SW2] = sigma_w * out1, sigma_w * out2
    dw[DW_H] = h_m
    dw[DW_TOL] = min(1.0, 0.05 * h_m)


@kernel
def advance(dw, noise, i, altitude_m):
    """One step of the filter at ``altitude_m`` above the origin (retuned first when it has left the
    tuned band) with the five normals ``noise[i:i + 5]``; returns the wind (north, east, down, m/s)."""
    h = _clamp(altitude_m)
    if abs(h - dw[DW_H]) > dw[DW_TOL]:
        retune(dw, h)
    n1 = noise[i + DN_V1]
    n3 = noise[i + DN_W1]
    xu = dw[DW_AU] * dw[DW_XU] + dw[DW_BU] * noise[i + DN_U]
    v1, w1 = dw[DW_V1], dw[DW_W1]
    v2 = dw[DW_AV] * (dw[DW_DV] * v1 + dw[DW_V2]) + dw[DW_V21] * n1 + dw[DW_V22] * noise[i + DN_V2]
    v1 = dw[DW_AV] * v1 + dw[DW_V11] * n1
    w2 = dw[DW_AW] * (dw[DW_DW] * w1 + dw[DW_W2]) + dw[DW_W21] * n3 + dw[DW_W22] * noise[i + DN_W2]
    w1 = dw[DW_AW] * w1 + dw[DW_W11] * n3
    dw[DW_XU], dw[DW_V1], dw[DW_V2], dw[DW_W1], dw[DW_W2] = xu, v1, v2, w1, w2
    u = dw[DW_SIGMA_U] * xu
    v = dw[DW_SV1] * v1 + dw[DW_SV2] * v2
    return (dw[DW_MEAN_N] + u * dw[DW_ALONG_N] + v * dw[DW_CROSS_N],
            dw[DW_MEAN_E] + u * dw[DW_ALONG_E] + v * dw[DW_CROSS_E], dw[DW_SW1] * w1 + dw[DW_SW2] * w2)
