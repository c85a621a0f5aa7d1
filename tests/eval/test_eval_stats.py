"""Wilson intervals, McNemar's exact test and threshold curves against hand-computed values."""

from __future__ import annotations

import pytest

from bt_cable.errors import ConfigurationError
from bt_cable.eval.stats import mcnemar_exact, threshold_curve, wilson_interval


@pytest.mark.parametrize(("k", "n", "low", "high"), [
    (8, 10, 0.4902, 0.9433),   # by hand with z = 1.96
    (0, 10, 0.0, 0.2775),
    (10, 10, 0.7225, 1.0),
    (50, 100, 0.4038, 0.5962),
])
def test_wilson_interval_matches_hand_values(k: int, n: int, low: float, high: float) -> None:
    lo, hi = wilson_interval(k, n)
    assert lo == pytest.approx(low, abs=2e-4)
    assert hi == pytest.approx(high, abs=2e-4)


def test_wilson_interval_edge_cases() -> None:
    assert wilson_interval(0, 0) == (0.0, 1.0)
    # The bound at the rate is exact, never a rounding error on the wrong side of it
    # (a bar chart's error bar would go negative and the report would fail).
    for n in (1, 3, 7, 10, 23, 49):
        assert wilson_interval(0, n)[0] == 0.0
        assert wilson_interval(n, n)[1] == 1.0
    with pytest.raises(ConfigurationError, match="successes <= trials"):
        wilson_interval(3, 2)


@pytest.mark.parametrize(("b", "c", "p"), [
    (1, 6, 0.125),          # 2 * (1 + 7) / 2**7
    (0, 5, 0.0625),         # 2 / 2**5
    (6, 1, 0.125),          # symmetric
    (3, 3, 1.0),            # capped at 1
    (0, 0, 1.0),            # no discordant pair
    (2, 10, 0.0385742),     # 2 * (1 + 12 + 66) / 2**12
])
def test_mcnemar_exact_matches_hand_values(b: int, c: int, p: float) -> None:
    assert mcnemar_exact(b, c) == pytest.approx(p, rel=1e-5)


def test_mcnemar_rejects_negative_counts() -> None:
    with pytest.raises(ConfigurationError, match="non-negative"):
        mcnemar_exact(-1, 2)


def test_threshold_curve_counts_fractions_strictly_below() -> None:
    assert threshold_curve([0.0, 0.01, 0.05, 0.2], [0.0, 0.01, 0.02, 0.1, 0.5]) == \
        [0.0, 0.25, 0.5, 0.75, 1.0]
    assert threshold_curve([], [0.1]) == [0.0]
