"""app/metrics.py's RMS figures: what the README's Metrics table defines, computed in one compiled pass
(app.metrics._mean_square_norm) — against numpy's formula, with NaN and no samples."""
from __future__ import annotations

import math

import numpy as np
import pytest

from app import metrics


@pytest.mark.parametrize("n", [1, 3, 4, 5, 30_000])
def test_attitude_and_horizontal_rms_are_the_definitions(n):
    rng = np.random.default_rng(n)
    rec = rng.normal(0.0, 0.02, (n, 6)) + np.array([0.01, -0.02, 3.0, -1.5, 0.0, 0.0])
    roll, pitch = rec[:, 0], rec[:, 1]  # columns of a record: strided views, as the sweep passes them
    want = math.degrees(math.sqrt(np.mean(roll ** 2 + pitch ** 2)))
    assert metrics.attitude_rms_deg(roll, pitch) == pytest.approx(want, rel=1e-14)
    want = math.sqrt(np.mean((rec[:, 2] - 2.5) ** 2 + (rec[:, 3] + 1.0) ** 2))
    assert metrics.horizontal_rms(rec[:, 2], rec[:, 3], 2.5, -1.0) == pytest.approx(want, rel=1e-14)
    assert metrics.horizontal_rms(rec[:, 2], rec[:, 3], 0.0, 0.0) == pytest.approx(
        math.sqrt(np.mean(rec[:, 2] ** 2 + rec[:, 3] ** 2)), rel=1e-14)
    # a list is a sequence of samples too
    assert metrics.attitude_rms_deg(list(roll), list(pitch)) == metrics.attitude_rms_deg(roll, pitch)


def test_a_nan_sample_makes_the_figure_nan_and_no_samples_give_nan():
    a = np.array([0.1, math.nan, 0.2])
    assert math.isnan(metrics.attitude_rms_deg(a, np.zeros(3)))
    assert math.isnan(metrics.horizontal_rms(np.zeros(3), a, 0.0, 0.0))
    assert math.isnan(metrics.attitude_rms_deg(np.array([]), np.array([])))
    assert math.isnan(metrics.horizontal_rms(np.array([]), np.array([]), 0.0, 0.0))
    assert metrics.horizontal_rms(np.array([3.0]), np.array([4.0]), 0.0, 0.0) == 5.0
