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
