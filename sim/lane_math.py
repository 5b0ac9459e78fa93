"""sin, cos, tan, asin, atan2 and hypot written with what ``sim.lanes`` gives a ``Lane4`` (+ − × ÷, sqrt,
abs, copysign, comparisons, select), so that one source compiles for one vehicle and for four lanes.

A kernel that calls ``math.sin`` on a Lane4 calls libm once per lane (sim/lanes.py): bit-identical, but
in the sweep's lanes loop those calls were half of a vehicle-step. These functions are a few dozen vector
instructions for four lanes instead (~5× faster, ``bench/bench_lanes.py``), and since the firmware and
the truth's Euler angles call them for one vehicle too (``fly``, the live loop, the MAVLink vehicle, the
survey), four vehicles in lanes remain the four scalar flights to the bit. They are not libm's bits:
sin, cos and hypot are within 1 ulp of ``math.*``, atan2 within 2, asin and tan (sin/cos) within 3
(tests/sim/test_lane_math.py counts the ulp over dense samples). An argument they are not written for —
not finite, or past the range their reduction is exact on — goes to ``math.*`` (lane by lane in
lanes), so the result there is libm's.

- ``sin_cos``: x = k·π/2 + r with k = round(2x/π) and |r| ≤ π/4, π/2 held in three parts (Cody and
  Waite: k times each of the first two is exact for |k| ≤ 2¹⁰, so r is good to ~2⁻¹⁰⁰ for
  |x| ≤ ``REDUCED_MAX``); then the Taylor series of sin r to r¹⁷ and of cos r to r¹⁸ (the first terms
  left out are below 10⁻³ ulp on |r| ≤ π/4), and k's quadrant picks which and the sign.
- ``atan2``: of n = min(|x|, |y|) and d = max(|x|, |y|), atan(n/d) = atan c + atan u with
  u = (n − c·d)/(d + c·n) (one division) and c the nearest of 0, ¼, ½, ¾, 1 to n/d, so |u| ≤ ⅛ and
  the Taylor series to u¹⁷ suffices; then a, π/2 − a, π − a or π/2 + a and the sign of y by the
  octant of (x, y), as IEEE's atan2 (±0 and −0 included).
- ``asin(x) = atan2(x, √((1 − x)(1 + x)))`` (1 − x exact near 1).
- ``hypot = √(x² + y²)`` where neither square can over- or underflow.

The polynomials are evaluated by Estrin's scheme. The constants (π/2 in parts, atan ¼, ½, ¾ as a
double and its remainder) are computed below from their series in 50-digit decimal arithmetic.
"""
from __future__ import annotations

import math
from decimal import Decimal, localcontext

from sim.kernel import kernel
from sim.lanes import all_lanes, select

REDUCED_MAX = 1600.0
"""|x| up to which sin_cos reduces by itself (k ≤ 1019 < 2¹⁰); beyond, math.sin and math.cos."""
ATAN2_BIG, ATAN2_SMALL = 1.0e300, 1.0e-290
"""atan2 divides by max(|x|, |y|) in (ATAN2_SMALL, ATAN2_BIG), where c·den and den + c·num are exact to a
rounding (or both zero); beyond, math.atan2."""
HYPOT_BIG, HYPOT_SMALL = 1.0e150, 1.0e-150
"""hypot squares |x|, |y| < HYPOT_BIG with |x| + |y| > HYPOT_SMALL (or both zero); beyond, math.hypot."""
_ROUND = 6755399441055744.0
"""1.5·2⁵²: (v + _ROUND) − _ROUND is v rounded to the nearest integer (ties to even) for |v| < 2⁵¹."""


# -- the constants, from their series -----------------------------------------------------------------
def _atan_decimal(x: Decimal) -> Decimal:
    """atan x to the context's precision (|x| ≤ 1): two halvings of the angle, then the series."""
    for _ in range(2):  # atan x = 2 atan(x / (1 + √(1 + x²)))
        x = x / (1 + (1 + x * x).sqrt())
    total, term, n = Decimal(0), x, 0  # term = (−1)ⁿ x^(2n+1)
    while abs(term) >= Decimal(10) ** -48:
        total += term / (2 * n + 1)
        term, n = -term * x * x, n + 1
    return 4 * total


def _leading_bits(value: Decimal, bits: int) -> float:
    """The double of ``value``'s first ``bits`` significant bits (truncated), so k × it is exact for
    integers k of up to 53 − bits bits."""
    mantissa, exponent = math.frexp(float(value))
    return math.ldexp(math.floor(mantissa * 2.0 ** bits) / 2.0 ** bits, exponent)


def _hi_lo(value: Decimal) -> tuple[float, float]:
    """value as the nearest double and the double nearest what it leaves."""
    hi = float(value)
    return hi, float(value - Decimal(hi))


with localcontext() as _ctx:
    _ctx.prec = 50
    _PI = _atan_decimal(Decimal(1)) * 4
    _HALF_PI = _PI / 2
    PIO2_1 = _leading_bits(_HALF_PI, 33)
    PIO2_2 = _leading_bits(_HALF_PI - Decimal(PIO2_1), 33)
    PIO2_3 = float(_HALF_PI - Decimal(PIO2_1) - Decimal(PIO2_2))
    TWO_OVER_PI = float(2 / _PI)
    PIO2_HI, PIO2_LO = _hi_lo(_HALF_PI)
    PI_HI, PI_LO = _hi_lo(_PI)
    ATAN_QUARTER_HI, ATAN_QUARTER_LO = _hi_lo(_atan_decimal(Decimal("0.25")))
    ATAN_HALF_HI, ATAN_HALF_LO = _hi_lo(_atan_decimal(Decimal("0.5")))
    ATAN_3_QUARTERS_HI, ATAN_3_QUARTERS_LO = _hi_lo(_atan_decimal(Decimal("0.75")))
    ATAN_ONE_HI, ATAN_ONE_LO = _hi_lo(_PI / 4)

# Taylor coefficients: sin r = r + r³ Σ SIN_TAYLOR[k] r^(2k), cos r = 1 − r²/2 + r⁴ Σ COS_TAYLOR[k] r^(2k),
# atan u = u + u³ Σ ATAN_TAYLOR[k] u^(2k) (k = 0 … 7)
SIN_TAYLOR = tuple((-1) ** k / math.factorial(2 * k + 1) for k in range(1, 9))
COS_TAYLOR = tuple((-1) ** k / math.factorial(2 * k) for k in range(2, 10))
ATAN_TAYLOR = tuple((-1) ** k / (2 * k + 1) for k in range(1, 9))


# -- the functions ------------------------------------------------------------------------------------
@kernel
def _round(v):
    return (v + _ROUND) - _ROUND


@kernel
def _poly8(z, c):
    """c[0] + c[1] z + … + c[7] z⁷ by Estrin's scheme (three levels of products, not Horner's seven:
    a shorter chain for the processor to wait on)."""
    z2 = z * z
    low = (c[0] + c[1] * z) + (c[2] + c[3] * z) * z2
    high = (c[4] + c[5] * z) + (c[6] + c[7] * z) * z2
    return low + high * (z2 * z2)


@kernel
def sin_cos(x):
    """(sin x, cos x), x in rad."""
    k = _round(x * TWO_OVER_PI)
    r = ((x - k * PIO2_1) - k * PIO2_2) - k * PIO2_3
    z = r * r
    sin_r = r + (r * z) * _poly8(z, SIN_TAYLOR)
    half_z = 0.5 * z
    w = 1.0 - half_z
    cos_r = w + (((1.0 - w) - half_z) + (z * z) * _poly8(z, COS_TAYLOR))
    quadrant = k - 4.0 * _round(0.25 * k - 0.375)  # k mod 4, exact
    odd = (quadrant == 1.0) | (quadrant == 3.0)
    s = select(odd, cos_r, sin_r)
    c = select(odd, sin_r, cos_r)
    s = select(quadrant >= 2.0, -s, s)
    s = select(x == 0.0, x, s)  # sin ±0 = ±0 (r + r³·p would give +0 for −0)
    c = select((quadrant == 1.0) | (quadrant == 2.0), -c, c)
    reduced = abs(x) <= REDUCED_MAX  # false for NaN
    if not all_lanes(reduced):
        s = select(reduced, s, math.sin(x))
        c = select(reduced, c, math.cos(x))
    return s, c


@kernel
def tan(x):
    """tan x = sin x / cos x (x in rad; cos x of a double is never 0)."""
    s, c = sin_cos(x)
    return s / c


@kernel
def _atan_ratio(num, den):
    """atan(num / den) for 0 ≤ num ≤ den (0 for two zeros), with one division: atan c + atan u,
    u = (num − c·den) / (den + c·num), c the nearest of 0, ¼, ½, ¾, 1 to num / den."""
    c = select(num <= 0.125 * den, 0.0, select(num < 0.375 * den, 0.25, select(num < 0.625 * den, 0.5,
               select(num < 0.875 * den, 0.75, 1.0))))
    hi = select(c == 0.25, ATAN_QUARTER_HI, select(c == 0.5, ATAN_HALF_HI,
                select(c == 0.75, ATAN_3_QUARTERS_HI, select(c == 1.0, ATAN_ONE_HI, 0.0))))
    lo = select(c == 0.25, ATAN_QUARTER_LO, select(c == 0.5, ATAN_HALF_LO,
                select(c == 0.75, ATAN_3_QUARTERS_LO, select(c == 1.0, ATAN_ONE_LO, 0.0))))
    across = den + c * num
    u = (num - c * den) / select(across == 0.0, 1.0, across)
    atan_u = u + (u * (u * u)) * _poly8(u * u, ATAN_TAYLOR)
    return hi + (lo + atan_u)


@kernel
def atan2(y, x):
    """The angle of (x, y) in (−π, π], with IEEE's signs of zero (atan2(±0, −0) = ±π)."""
    ax, ay = abs(x), abs(y)
    steep = ay > ax
    larger = select(steep, ay, ax)
    a = _atan_ratio(select(steep, ax, ay), larger)
    # the octant: a, π/2 − a (steep), π − a (x < 0), π/2 + a (both); x = −0 counts as negative
    left = math.copysign(1.0, x) < 0.0
    hi = select(steep, PIO2_HI, select(left, PI_HI, 0.0))
    lo = select(steep, PIO2_LO, select(left, PI_LO, 0.0))
    turn = select(steep, select(left, 1.0, -1.0), select(left, -1.0, 1.0))
    angle = math.copysign(hi + (lo + turn * a), y)
    plain = ((larger > ATAN2_SMALL) & (larger < ATAN2_BIG)) | (larger == 0.0)  # false for NaN, inf
    if not all_lanes(plain):
        angle = select(plain, angle, math.atan2(y, x))
    return angle


@kernel
def asin(x):
    """asin x in [−π/2, π/2] for x in [−1, 1] (NaN outside)."""
    return atan2(x, math.sqrt((1.0 - x) * (1.0 + x)))


@kernel
def hypot(x, y):
    """√(x² + y²)."""
    ax, ay = abs(x), abs(y)
    length = math.sqrt(x * x + y * y)
    size = ax + ay
    plain = (ax < HYPOT_BIG) & (ay < HYPOT_BIG) & ((size > HYPOT_SMALL) | (size == 0.0))  # false for NaN
    if not all_lanes(plain):
        length = select(plain, length, math.hypot(x, y))
    return length
