"""The compiled control tick flies the trajectories the per-tick Python firmware flew.

tests/data/golden_ticks.npz was recorded by tests/support/golden_ticks.py with the Python firmware
(before the control maths moved into numba kernels). Every observer kind, every scenario:
hover off/on/with position compensation, a survey turn, a NaN sensor fallback, forced observer
divergence, bumpless compensation switches, gain changes mid-flight, attitude mode, raw input.

Tolerance: the kernels do the same IEEE operations in the same order, so the two codes agree
to the last bits at first; libm's and LLVM's sin/exp/atan2 may differ by an ulp, and the closed
loop in turbulent wind (sign() switching in the DHGO) amplifies such a difference over seconds.
So: the first second must agree to rtol = atol = 1e-9; the whole 4 s to rtol = atol = 1e-6
(far below anything a metric shows: nav noise is ~1 m, attitude noise 1 mrad). The alert
texts must be identical.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tests.support.golden_ticks import KINDS, RATE_HZ, RECORD_EVERY, SCENARIOS, fly_scenario

GOLDEN = np.load(Path(__file__).resolve().parents[1] / "data" / "golden_ticks.npz")
EARLY_ROWS = int(1.0 * RATE_HZ / RECORD_EVERY)


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("scenario", SCENARIOS)
def test_trajectory_matches_golden(kind: str, scenario: str) -> None:
    rows, alerts = fly_scenario(kind, scenario)
    golden = GOLDEN[f"{kind}/{scenario}"]
    assert rows.shape == golden.shape
    np.testing.assert_allclose(rows[:EARLY_ROWS], golden[:EARLY_ROWS], rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(rows, golden, rtol=1e-6, atol=1e-6)
    assert alerts == list(GOLDEN[f"{kind}/{scenario}/alerts"])


def test_golden_scenarios_exercise_the_fault_paths() -> None:
    """The recording really contains the fallbacks and switches it claims to (not idle hovers)."""
    for kind in KINDS:
        assert GOLDEN[f"{kind}/nan_sensor/alerts"][0].startswith("sensor value non-finite")
        assert "observer diverged" in GOLDEN[f"{kind}/diverge/alerts"][0]
        assert "translational observer diverged" in GOLDEN[f"{kind}/diverge/alerts"][1]
        hover_on = GOLDEN[f"{kind}/hover_on"]
        assert np.max(np.abs(hover_on[:, 17:20])) > 0.1  # δ̂ is live
