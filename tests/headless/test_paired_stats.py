"""The paired statistics behind the headline figures (app/paired_stats.py)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from app.paired_stats import bootstrap_median_ci, improvement_pct, paired_comparison, pooled_rms


def test_improvement_is_relative_to_the_baseline_and_undefined_without_one():
    assert improvement_pct(2.0, 1.0) == pytest.approx(50.0)
    assert improvement_pct(1.0, 2.0) == pytest.approx(-100.0)
    assert math.isnan(improvement_pct(0.0, 1.0))
    assert math.isnan(improvement_pct(1.0, math.nan))


def test_wins_losses_and_ties_are_counted_pair_by_pair():
    s = paired_comparison([2.0, 2.0, 2.0, 1.0, math.nan], [1.0, 3.0, 2.0, math.inf, math.nan])
    assert (s["wins"], s["losses"], s["ties"]) == (1, 2, 2)  # a diverged treatment loses, both NaN tie
    assert s["undefined"] == 2 and s["non_finite"] == 3


def test_pairing_matters_the_order_of_seeds_is_kept():
    base = [1.0, 10.0, 100.0]
    paired = paired_comparison(base, [0.5, 5.0, 50.0])
    assert paired["improvement_pct"] == pytest.approx([50.0, 50.0, 50.0])
    assert paired["wins"] == 3 and paired["ci95_pct"] == pytest.approx([50.0, 50.0])
    shuffled = paired_comparison(base, [50.0, 0.5, 5.0])  # the same values, paired with other seeds
    assert shuffled["losses"] == 1 and shuffled["median_improvement_pct"] == pytest.approx(95.0)


def test_bootstrap_interval_of_a_median_covers_it_and_matches_a_hand_made_bootstrap():
    rng = np.random.default_rng(3)
    x = rng.normal(30.0, 10.0, 40)
    lo, hi = bootstrap_median_ci(x)
    assert lo < np.median(x) < hi
    # the percentile bootstrap by hand: resample, take medians, the 2.5th/97.5th percentiles
    r = np.random.default_rng(11)
    meds = np.median(x[r.integers(0, len(x), (20000, len(x)))], axis=1)
    ref_lo, ref_hi = np.percentile(meds, [2.5, 97.5])
    assert lo == pytest.approx(ref_lo, abs=1.0) and hi == pytest.approx(ref_hi, abs=1.0)
    # the median of N(30, 10) over 40 samples: its standard error is ~1.25·10/√40 ≈ 2: a ~±4 interval
    assert 4.0 < hi - lo < 12.0


def test_interval_is_reproducible_and_absent_for_a_single_pair():
    a = paired_comparison([3.0, 2.0, 4.0, 5.0], [1.0, 1.5, 3.0, 2.0])
    b = paired_comparison([3.0, 2.0, 4.0, 5.0], [1.0, 1.5, 3.0, 2.0])
    assert a["ci95_pct"] == b["ci95_pct"]
    assert paired_comparison([2.0], [1.0])["ci95_pct"] is None


def test_pooled_rms_is_the_rms_of_the_per_seed_values():
    assert pooled_rms([3.0, 4.0]) == pytest.approx(math.sqrt(12.5))
    s = paired_comparison([3.0, 4.0], [0.0, 4.0])
    assert s["pooled_improvement_pct"] == pytest.approx(100.0 * (1 - math.sqrt(8.0) / math.sqrt(12.5)))


def test_unequal_lengths_are_refused():
    with pytest.raises(ValueError, match="as many"):
        paired_comparison([1.0, 2.0], [1.0])
    with pytest.raises(ValueError, match="at least one"):
        paired_comparison([], [])
