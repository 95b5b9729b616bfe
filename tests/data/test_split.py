"""Vehicle-disjoint split, LK balancing and the seed fan-out."""

from __future__ import annotations

import zlib

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from laneintent.data.labels import LCL, LCR, LK
from laneintent.data.split import balance_lk, rng_for, split_labels, split_vehicles


def test_rng_for_is_keyed_by_purpose_and_data() -> None:
    a = rng_for(0, "split", "us101", "0750am-0805am").random(4)
    assert np.array_equal(a, rng_for(0, "split", "us101", "0750am-0805am").random(4))
    assert not np.array_equal(a, rng_for(1, "split", "us101", "0750am-0805am").random(4))
    assert not np.array_equal(a, rng_for(0, "lk_keep", "us101", "0750am-0805am").random(4))
    assert not np.array_equal(a, rng_for(0, "split", "i80", "0750am-0805am").random(4))


def test_split_takes_the_exact_share_of_each_stratum() -> None:
    strata = np.array([True] * 8 + [False] * 40)
    is_test = split_vehicles(48, 0.25, rng_for(3, "t"), strata=strata)
    assert is_test[:8].sum() == 2 and is_test[8:].sum() == 10
    assert split_labels(is_test).tolist().count("test") == 12


def test_split_is_seeded() -> None:
    first = split_vehicles(100, 0.25, rng_for(5, "t"))
    assert np.array_equal(first, split_vehicles(100, 0.25, rng_for(5, "t")))
    assert not np.array_equal(first, split_vehicles(100, 0.25, rng_for(6, "t")))
    assert first.sum() == 25


def test_split_rejects_bad_fractions() -> None:
    with pytest.raises(ValueError, match="test_fraction"):
        split_vehicles(10, 1.0, rng_for(0))
    with pytest.raises(ValueError, match="strata"):
        split_vehicles(10, 0.5, rng_for(0), strata=np.zeros(3))


@settings(max_examples=50, deadline=None)
@given(n=st.integers(0, 300), fraction=st.floats(0.01, 0.99), seed=st.integers(0, 10**6))
def test_split_counts(n: int, fraction: float, seed: int) -> None:
    is_test = split_vehicles(n, fraction, rng_for(seed))
    assert is_test.shape == (n,) and is_test.sum() == int(np.rint(fraction * n))


def test_balance_lk_discards_lk_only() -> None:
    labels = np.array([LK] * 50 + [LCL] * 6 + [LCR] * 4 + [LK] * 50)
    kept = balance_lk(labels, 5, rng_for(1, "b"))
    assert np.all(np.diff(kept) > 0)
    assert np.sum(labels[kept] == LK) == 5
    assert np.sum(labels[kept] == LCL) == 6 and np.sum(labels[kept] == LCR) == 4
    assert np.array_equal(kept, balance_lk(labels, 5, rng_for(1, "b")))
    assert not np.array_equal(kept, balance_lk(labels, 5, rng_for(2, "b")))


def test_balance_lk_keeps_everything_below_the_target() -> None:
    labels = np.array([LK, LCL, LK, LCR])
    assert balance_lk(labels, 10, rng_for(0)).tolist() == [0, 1, 2, 3]
    assert balance_lk(labels, 0, rng_for(0)).tolist() == [1, 3]
    with pytest.raises(ValueError):
        balance_lk(labels, -1, rng_for(0))


def test_rng_for_takes_integer_keys_as_they_are() -> None:
    expected = np.random.default_rng(
        np.random.SeedSequence([3, zlib.crc32(b"fold"), 7])).random(3)
    assert np.array_equal(rng_for(3, "fold", 7).random(3), expected)
    assert not np.array_equal(rng_for(3, "fold", "7").random(3), expected)


def test_split_rejects_a_zero_fraction_and_returns_a_boolean_mask() -> None:
    with pytest.raises(ValueError, match="test_fraction"):
        split_vehicles(10, 0.0, rng_for(0))
    is_test = split_vehicles(8, 0.25, rng_for(0, "t"))
    assert is_test.dtype == np.bool_
    assert len(np.arange(8)[is_test]) == 2


def test_split_labels_names_every_entry() -> None:
    labels = split_labels(np.array([True, False, False, True]))
    assert labels.tolist() == ["test", "train", "train", "test"]
    assert split_labels([0, 1]).tolist() == ["train", "test"]


def test_balance_lk_draws_without_replacement() -> None:
    labels = np.array([LK] * 10 + [LCL, LCR])
    kept = balance_lk(labels, 9, rng_for(4, "b"))
    assert len(kept) == 11 and len(set(kept.tolist())) == 11
    assert set(kept.tolist()) >= {10, 11}


def test_balance_lk_at_the_target_keeps_all_and_draws_nothing() -> None:
    labels = np.array([LK, LCL, LK, LK, LCR])
    rng = rng_for(0, "b")
    assert balance_lk(labels, 3, rng).tolist() == [0, 1, 2, 3, 4]
    # The generator is untouched, so later draws from it do not depend on the balancing.
    assert rng.random() == rng_for(0, "b").random()


def test_balance_lk_names_the_bad_target() -> None:
    with pytest.raises(ValueError, match="target must be >= 0, got -2"):
        balance_lk(np.array([LK]), -2, rng_for(0))
