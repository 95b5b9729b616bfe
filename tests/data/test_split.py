"""Vehicle-disjoint split, LK balancing (the one balancing rule) and the seed fan-out."""

from __future__ import annotations

import zlib

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from laneintent.data.labels import LCL, LCR, LK
from laneintent.data.split import (
    balance,
    balance_lk,
    balanced_lk_count,
    mean_minority_count,
    rng_for,
    seeded_balance,
    split_vehicles,
    vehicle_subset,
)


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
    assert int(is_test.sum()) == 12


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


def test_balanced_lk_count_is_the_mean_lc_class_count() -> None:
    def labels(lcl: int, lk: int, lcr: int) -> np.ndarray:
        return np.array([LCL] * lcl + [LK] * lk + [LCR] * lcr)

    assert balanced_lk_count(labels(5, 100, 2)) == 4  # ceil(7 / 2)
    assert balanced_lk_count(labels(6, 100, 2)) == 4
    assert balanced_lk_count(labels(3, 100, 0)) == 3  # only the classes present count
    assert balanced_lk_count(labels(0, 100, 0)) == 0


def test_balance_removes_only_lk_and_keeps_the_rest_aside() -> None:
    rng = np.random.default_rng(3)
    labels = rng.permutation(np.array([LCL] * 9 + [LCR] * 4 + [LK] * 50))
    kept, removed = balance(labels, np.random.default_rng(0))
    assert np.bincount(labels[kept], minlength=3).tolist() == [9, 7, 4]
    assert len(removed) == 43 and (labels[removed] == LK).all()
    assert np.intersect1d(kept, removed).size == 0
    np.testing.assert_array_equal(np.sort(np.concatenate([kept, removed])), np.arange(63))
    again, _ = balance(labels, np.random.default_rng(0))
    other, _ = balance(labels, np.random.default_rng(1))
    np.testing.assert_array_equal(kept, again)
    assert not np.array_equal(kept, other)


def test_mean_minority_count_rounds_the_mean_up_exactly() -> None:
    assert mean_minority_count([5, 2]) == 4  # 3.5 -> 4
    assert mean_minority_count([6, 2]) == 4
    assert mean_minority_count([3]) == 3
    assert mean_minority_count([1, 1, 2]) == 2  # 4/3 -> 2
    assert mean_minority_count([]) == 0
    # Integer arithmetic: exact where float division would round (2**53 + 1 is not a float).
    assert mean_minority_count([2**53 + 1]) == 2**53 + 1
    assert mean_minority_count([2**53 + 1, 2**53 + 2]) == 2**53 + 2


def test_balanced_lk_count_takes_lk_as_the_majority_whatever_the_counts() -> None:
    # LCL is the largest class here; the LK count is still the mean of LCL and LCR.
    assert balanced_lk_count(np.array([LCL] * 10 + [LK] * 3 + [LCR] * 4)) == 7
    assert balanced_lk_count(np.array([], dtype=np.int64)) == 0


def test_balance_of_a_hand_built_label_vector() -> None:
    # 3 LCL, 2 LCR, 10 LK -> LK target ceil(5 / 2) = 3, so 8 kept and 7 removed.
    labels = np.array([LK, LCL, LK, LK, LCR, LK, LK, LCL, LK, LK, LK, LCR, LK, LCL, LK])
    kept, removed = balance(labels, rng_for(11, "b"))
    assert len(kept) == 8 and len(removed) == 7
    assert np.bincount(labels[kept], minlength=3).tolist() == [3, 3, 2]
    assert (labels[removed] == LK).all()
    assert np.all(np.diff(kept) > 0) and np.all(np.diff(removed) > 0)
    assert np.intersect1d(kept, removed).size == 0
    np.testing.assert_array_equal(np.sort(np.concatenate([kept, removed])), np.arange(15))
    # The LK windows kept are exactly one choice without replacement from the LK positions.
    expected_lk = np.sort(rng_for(11, "b").choice(np.flatnonzero(labels == LK), 3,
                                                  replace=False))
    np.testing.assert_array_equal(kept[labels[kept] == LK], expected_lk)
    np.testing.assert_array_equal(kept, balance(labels, rng_for(11, "b"))[0])
    assert not np.array_equal(kept, balance(labels, rng_for(12, "b"))[0])


def test_balance_with_lk_at_or_below_the_target_draws_nothing() -> None:
    labels = np.array([LCL, LCL, LK, LCR, LCR, LCR])  # target ceil(5 / 2) = 3 > 1 LK
    rng = rng_for(0, "b")
    kept, removed = balance(labels, rng)
    assert kept.tolist() == [0, 1, 2, 3, 4, 5] and removed.tolist() == []
    assert rng.random() == rng_for(0, "b").random()


def test_seeded_balance_is_balance_on_the_balance_purpose_stream() -> None:
    labels = np.random.default_rng(5).choice(3, size=300, p=[0.1, 0.8, 0.1])
    kept, removed = seeded_balance(labels, 7, "evaluate")
    expected_kept, expected_removed = balance(labels, rng_for(7, "balance", "evaluate"))
    np.testing.assert_array_equal(kept, expected_kept)
    np.testing.assert_array_equal(removed, expected_removed)
    np.testing.assert_array_equal(seeded_balance(labels, 7)[0],
                                  balance(labels, rng_for(7, "balance", "test"))[0])
    assert not np.array_equal(kept, seeded_balance(labels, 7, "generalize-i80")[0])
    assert not np.array_equal(kept, seeded_balance(labels, 8, "evaluate")[0])


def test_balanced_lk_count_counts_a_class_with_a_single_window() -> None:
    from laneintent.data.split import balanced_lk_count

    # One LCL window and four LCR windows: the mean over both LC classes, ceil(5 / 2) = 3 —
    # a class present once still counts (only an absent class is left out of the mean).
    labels = np.array([0] + [2] * 4 + [1] * 10)
    assert balanced_lk_count(labels) == 3
    assert balanced_lk_count(np.array([2] * 4 + [1] * 10)) == 4


def test_balanced_lk_count_takes_float_label_codes() -> None:
    from laneintent.data.split import balanced_lk_count

    # Label codes read from a float column (e.g. pandas after a join) count as integers.
    assert balanced_lk_count(np.array([0.0, 0.0, 2.0, 1.0, 1.0, 1.0])) == 2


def test_vehicle_subset_keeps_whole_vehicles_in_the_rounded_share() -> None:
    vehicles = np.array(["s/r/3", "s/r/1", "s/r/3", "s/r/2", "s/r/1", "s/r/4", "s/r/3"])
    kept = vehicle_subset(vehicles, 0.5, rng_for(7, "baselines", "train-vehicles"))
    assert np.all(np.diff(kept) > 0)
    chosen = set(vehicles[kept])
    assert len(chosen) == 2  # round(0.5 * 4)
    # every window of a chosen vehicle, none of the others
    assert set(kept) == {i for i, v in enumerate(vehicles) if v in chosen}


def test_vehicle_subset_depends_on_the_vehicles_not_the_window_order() -> None:
    vehicles = np.array([f"s/r/{i % 9}" for i in range(40)])
    order = np.random.default_rng(1).permutation(40)
    a = set(vehicles[vehicle_subset(vehicles, 0.4, rng_for(0, "x"))])
    b = set(vehicles[order][vehicle_subset(vehicles[order], 0.4, rng_for(0, "x"))])
    assert a == b and len(a) == 4  # round(0.4 * 9)


def test_vehicle_subset_of_share_one_is_everything_and_draws_nothing() -> None:
    rng = rng_for(0, "x")
    state = rng.bit_generator.state
    np.testing.assert_array_equal(vehicle_subset(np.array(["a", "b", "a"]), 1.0, rng), [0, 1, 2])
    assert rng.bit_generator.state == state
    # a tiny share still keeps one vehicle
    assert len(set(np.array(["a", "b", "c"])[vehicle_subset(np.array(["a", "b", "c"]), 0.01,
                                                            rng)])) == 1


@pytest.mark.parametrize("share", [0.0, -0.5, 1.5])
def test_vehicle_subset_rejects_a_share_outside_zero_one(share: float) -> None:
    with pytest.raises(ValueError, match=r"share must be in \(0, 1\]"):
        vehicle_subset(np.array(["a"]), share, rng_for(0, "x"))
