"""A claim's statistics across seeds: the t interval, the verdict, the Spearman correlation."""

from __future__ import annotations

import math

import pytest

from laneintent.experiments import claims
from tests.experiments.test_claims import TTLC


def test_spearman_skips_empty_bins_and_is_undefined_for_flat_curves() -> None:
    # One adjacent swap among 5 ranks: rho = 1 - 6 * 2 / (5 * 24) = 0.9, negated.
    mean = [0.9, 0.7, 0.8, None, 0.6, 0.5]
    assert claims.spearman_ttlc(TTLC, mean) == pytest.approx(-0.9)
    assert claims.spearman_ttlc(TTLC, [0.5] * 6) is None
    assert claims.spearman_ttlc(TTLC, [None, None, 0.5, 0.4, None, None]) is None


def test_verdict_mirrors_for_an_expected_negative_value() -> None:
    assert claims.verdict(-0.5, -0.1, "< 0") == "holds"
    assert claims.verdict(0.1, 0.5, "< 0") == "contradicted"
    assert claims.verdict(-0.1, 0.5, "< 0") == "not shown"
    assert claims.verdict(0.1, 0.5, "> 0") == "holds"
    assert claims.verdict(None, None, "> 0") == "not shown"


def test_t_interval_of_three_values_by_hand() -> None:
    # mean 2, sd 1, t(0.975, 2) = 4.302652729911275: half width 4.3027 / sqrt(3) = 2.48414.
    mean, low, high = claims.t_interval([1.0, None, 2.0, 3.0])
    assert mean == pytest.approx(2.0, abs=1e-12)
    assert (low, high) == pytest.approx((2.0 - 2.484138, 2.0 + 2.484138), abs=1e-6)
    # A 90 % interval is narrower: t(0.95, 2) = 2.919986.
    _, low90, high90 = claims.t_interval([1.0, 2.0, 3.0], level=0.90)
    assert (low90, high90) == pytest.approx((2.0 - 2.919986 / math.sqrt(3),
                                             2.0 + 2.919986 / math.sqrt(3)), abs=1e-6)


def test_t_interval_needs_two_values_and_skips_non_finite_ones() -> None:
    assert claims.t_interval([]) == (None, None, None)
    assert claims.t_interval([None, math.nan]) == (None, None, None)
    assert claims.t_interval([0.25, math.inf]) == (0.25, None, None)


def test_verdict_rejects_an_unknown_side() -> None:
    with pytest.raises(ValueError, match="expected must be"):
        claims.verdict(0.1, 0.2, ">= 0")
    assert claims.verdict(-0.1, 0.0, "> 0") == "not shown"  # touching 0 is not beyond it
    assert claims.verdict(0.0, 0.3, "< 0") == "not shown"


def test_verdicts_at_the_interval_boundaries() -> None:
    from laneintent.experiments.claims.stats import target_verdict, verdict

    # An interval that touches 0 contains it: not shown, on either side.
    assert verdict(0.0, 1.0, "> 0") == "not shown"
    assert verdict(-1.0, 0.0, "< 0") == "not shown"
    assert verdict(0.001, 1.0, "> 0") == "holds" and verdict(-1.0, -0.001, "< 0") == "holds"
    # Half an interval is no interval.
    assert verdict(None, 0.5, "> 0") == "not shown" and verdict(0.5, None, "> 0") == "not shown"
    assert target_verdict(None, 0.9, 0.8, ">=") == "not shown"
    assert target_verdict(0.9, None, 0.8, "<=") == "not shown"
    # The target itself counts as met; an interval ending on it is not a miss.
    assert target_verdict(0.8, 0.9, 0.8, ">=") == "meets"
    assert target_verdict(0.5, 0.8, 0.8, ">=") == "not shown"
    assert target_verdict(0.5, 0.79, 0.8, ">=") == "misses"
    assert target_verdict(0.01, 0.05, 0.05, "<=") == "meets"
    assert target_verdict(0.05, 0.1, 0.05, "<=") == "not shown"
    assert target_verdict(0.051, 0.1, 0.05, "<=") == "misses"


def test_spearman_needs_equal_columns_and_three_bins() -> None:
    from laneintent.experiments.claims.stats import spearman_ttlc

    with pytest.raises(ValueError):
        spearman_ttlc([0.1, 0.2, 0.3], [0.9, 0.8])
    assert spearman_ttlc([0.1, 0.2, 0.3], [0.9, 0.8, 0.7]) == pytest.approx(-1.0)  # 3 is enough
    assert spearman_ttlc([0.0, 0.5, 1.0], [0.9, 0.8, 0.85]) == pytest.approx(-0.5)  # ranges of 1
    assert spearman_ttlc([1.0, 1.0, 1.0], [0.9, 0.8, 0.7]) is None  # a flat TTLC column


def test_clopper_pearson_of_one_trial() -> None:
    from laneintent.evaluation.fidelity.intervals import clopper_pearson

    # One success in one trial: [(alpha / 2) ** (1 / n), 1] = [0.025, 1]; none: [0, 0.975].
    low, high = clopper_pearson(1, 1)
    assert low == pytest.approx(0.025) and high == 1.0
    low, high = clopper_pearson(0, 1)
    assert low == 0.0 and high == pytest.approx(0.975)
    assert clopper_pearson(0, 0) is None
