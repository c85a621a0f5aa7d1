"""Statistics of clearance rates: Wilson score intervals and McNemar's exact test."""

from __future__ import annotations

import math
from collections.abc import Sequence

from bt_cable.errors import ConfigurationError

#: Two-sided 95% standard normal quantile.
Z_95 = 1.959963984540054


def wilson_interval(successes: int, trials: int, z: float = Z_95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion.

    Args:
        successes: Trials that succeeded (0..trials).
        trials: Number of trials (>= 0); with 0 trials the interval is (0, 1).
        z: Standard normal quantile of the confidence level (1.96 for 95%).

    Returns:
        (low, high), both in [0, 1].

    Raises:
        ConfigurationError: If the counts are negative or successes exceed trials.
    """
    if trials < 0 or successes < 0 or successes > trials:
        raise ConfigurationError(
            f"expected 0 <= successes <= trials, got successes={successes}, trials={trials}")
    if trials == 0:
        return 0.0, 1.0
    p = successes / trials
    z2 = z * z
    denominator = 1.0 + z2 / trials
    centre = (p + z2 / (2 * trials)) / denominator
    half = z * math.sqrt(p * (1 - p) / trials + z2 / (4 * trials * trials)) / denominator
    # At 0 and at `trials` successes a bound is exactly the rate; rounding would put it a
    # hair on the wrong side of the rate (and a plotted error bar below zero).
    low = 0.0 if successes == 0 else max(0.0, centre - half)
    high = 1.0 if successes == trials else min(1.0, centre + half)
    return low, high


def mcnemar_exact(b: int, c: int) -> float:
    """Two-sided exact McNemar test on the discordant pairs of a paired comparison.

    Under the null hypothesis (both policies clear equally often) each of the `b + c`
    discordant pairs favours either policy with probability 1/2, so the p-value is
    `min(1, 2 * P[X <= min(b, c)])` for X ~ Binomial(b + c, 1/2).

    Args:
        b: Pairs where the first policy cleared and the second did not.
        c: Pairs where the second policy cleared and the first did not.

    Returns:
        The p-value (1.0 when there is no discordant pair).

    Raises:
        ConfigurationError: If a count is negative.
    """
    if b < 0 or c < 0:
        raise ConfigurationError(f"expected non-negative counts, got b={b}, c={c}")
    n = b + c
    if n == 0:
        return 1.0
    k = min(b, c)
    tail = sum(math.comb(n, i) for i in range(k + 1)) / 2.0 ** n
    return min(1.0, 2.0 * tail)


def threshold_curve(fractions: Sequence[float], thresholds: Sequence[float]) -> list[float]:
    """Clearance rate at each occlusion threshold: the share of fractions below it.

    Args:
        fractions: Occlusion fractions after the policy, one per trial [0..1].
        thresholds: Occlusion thresholds o_th [0..1].

    Returns:
        One rate per threshold (0.0 for every threshold when there is no trial).
    """
    n = len(fractions)
    if n == 0:
        return [0.0 for _ in thresholds]
    return [sum(1 for f in fractions if f < th) / n for th in thresholds]
