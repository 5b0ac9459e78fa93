"""The sines wind's sum (sim.wind.SinesWind, the seed's eq. 32) at a time, or at four times in lanes.

``sines_at(t, along, cross, down, mean_n, mean_e, axes)`` is the wind (north, east, down; m/s) at
``t`` s: each axis the sum over its (a, nu, phi) rows of a·sin(nu·t + phi), added in row order,
turned to north and east by ``axes`` (along north, along east, cross north, cross east). One kernel
for ``SinesWind.step`` and for the series the compiled loops read (sim.wind_series): with ``t`` a
``Lane4`` it is four steps of the series at once, each the scalar sum to the bit.
"""
from __future__ import annotations

from sim import lane_math
from sim.kernel import kernel
from sim.slots import Layout

# a row of an axis's sum: amplitude (m/s), frequency ν (rad/s), phase φ (rad)
SINE_ROW = Layout("sine row")
SN_A, SN_NU, SN_PHI = SINE_ROW.slots("SN_A", "SN_NU", "SN_PHI")
# ``axes``: the along and cross axes' north and east components
AXES = Layout("wind axes")
AX_ALONG_N, AX_ALONG_E, AX_CROSS_N, AX_CROSS_E = AXES.slots("AX_ALONG_N", "AX_ALONG_E", "AX_CROSS_N", "AX_CROSS_E")


@kernel
def _axis_sum(t, rows):
    total = 0.0 * t  # +0, typed as t (a float or four lanes; t ≥ 0)
    for i in range(rows.shape[0]):
        s, _ = lane_math.sin_cos(rows[i, SN_NU] * t + rows[i, SN_PHI])
        total += rows[i, SN_A] * s
    return total


@kernel
def sines_at(t, along, cross, down, mean_n, mean_e, axes):
    u, v, w = _axis_sum(t, along), _axis_sum(t, cross), _axis_sum(t, down)
    return (mean_n + u * axes[AX_ALONG_N] + v * axes[AX_CROSS_N], mean_e + u * axes[AX_ALONG_E] + v * axes[AX_CROSS_E],
            w)
