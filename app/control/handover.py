"""The bumpless hand-over between an observer's estimate and a loop's integrator, shared by the
attitude and the position loop: what the loop cancels stays continuous at the switch."""
from __future__ import annotations

from typing import Sequence


def hand_over(enabled: bool, integral: Sequence[float], transfer: Sequence[float], estimate: Sequence[float],
              limits: Sequence[float]) -> tuple[list[float], list[float]]:
    """(integral, transfer) after switching compensation to ``enabled``.

    On: the integrator's value plus the estimate becomes a decaying transfer term and the
    integrator empties. Off: the integrator takes over what the estimate cancelled (clamped to
    ``limits`` per axis) and the transfer term ends."""
    n = len(integral)
    if enabled:
        return [0.0] * n, [integral[i] + estimate[i] for i in range(n)]
    return [min(limits[i], max(-limits[i], -estimate[i] + transfer[i])) for i in range(n)], [0.0] * n
