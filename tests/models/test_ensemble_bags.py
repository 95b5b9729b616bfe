"""The MCBE is its documented bagging rule: a soft vote of base learners fitted by hand on bags
rebuilt from the documented seeding (not from the fitted ``bags_``/``member_seeds_``)."""

from __future__ import annotations

import numpy as np
import pytest
from sklearn.base import BaseEstimator, clone
from sklearn.pipeline import Pipeline
from sklearn.preprocessing import StandardScaler
from sklearn.utils import check_random_state
from threadpoolctl import threadpool_limits

from laneintent.data.labels import LCL, LCR, LK
from laneintent.models.ensemble import MultiClassBalancingEnsemble
from laneintent.models.svm import make_svm

SEED_BOUND = 2**31 - 1
"""Member and base-learner seeds are ``randint(2**31 - 1)`` (the ensemble's docstring)."""


@pytest.fixture(autouse=True, scope="module")
def _single_threaded_blas():  # type: ignore[no-untyped-def]
    """Tiny problems: BLAS threads only add start-up cost (and contention on a shared box)."""
    with threadpool_limits(1, user_api="blas"):
        yield


def _problem() -> tuple[np.ndarray, np.ndarray]:
    """LK the majority; LCL + LCR = 31 + 20 = 51 minority rows, so ⌈51 / 2⌉ = 26 LK per bag."""
    rng = np.random.default_rng(5)
    y = rng.permutation(np.repeat([LCL, LK, LCR], [31, 200, 20]))
    X = rng.standard_normal((len(y), 4)) + 0.8 * np.eye(3)[y][:, [0, 1, 2, 0]]
    return X, y


def _hand_built_members(base: BaseEstimator, X: np.ndarray, y: np.ndarray, n_members: int,
                        random_state: int) -> list[BaseEstimator]:
    """Algorithm 1 written out from the seeding the ensemble documents."""
    minority = np.flatnonzero(y != LK)
    majority = np.flatnonzero(y == LK)
    per_bag = -(-len(minority) // 2)  # ⌈(1/μ) Σ_j n_j+⌉ with μ = 2 minority classes
    rng = check_random_state(random_state)
    seeds = [rng.randint(SEED_BOUND) for _ in range(n_members)]
    members = []
    for seed in seeds:
        member_rng = np.random.RandomState(seed)
        lk_subset = member_rng.choice(majority, per_bag, replace=False)
        bag = np.sort(np.concatenate([minority, lk_subset]))
        member = clone(base)
        keys = sorted(k for k in member.get_params(deep=True)
                      if k == "random_state" or k.endswith("__random_state"))
        member.set_params(**{k: member_rng.randint(SEED_BOUND) for k in keys})
        members.append(member.fit(X[bag], y[bag]))
    return members


@pytest.mark.parametrize("base", [
    make_svm("linear_primal", calibration_cv=3),  # scored by the stacked linear fast path
    Pipeline([("scale", StandardScaler()),  # scored member by member
              ("svm", make_svm("svc_linear", calibration_cv=3))]),
], ids=["linear-fast-path", "pipeline"])
def test_predict_proba_is_the_mean_over_hand_built_bag_members(base: BaseEstimator) -> None:
    X, y = _problem()
    ensemble = MultiClassBalancingEnsemble(base, n_estimators=3, random_state=11).fit(X, y)
    members = _hand_built_members(base, X, y, 3, random_state=11)
    rng = np.random.default_rng(0)
    queries = np.vstack([X, 3.0 * rng.standard_normal((40, X.shape[1]))])
    expected = np.mean([m.predict_proba(queries) for m in members], axis=0)
    np.testing.assert_allclose(ensemble.predict_proba(queries), expected, rtol=0, atol=1e-12)
    for k in (1, 2):  # the first k members are the first k hand-built ones
        np.testing.assert_allclose(
            ensemble.predict_proba(queries, n_members=k),
            np.mean([m.predict_proba(queries) for m in members[:k]], axis=0),
            rtol=0, atol=1e-12)
    # Each bag's own subset matters: the hand-built members differ from one another.
    assert not np.allclose(members[0].predict_proba(queries), members[1].predict_proba(queries),
                           atol=1e-3)


@pytest.mark.parametrize("random_state", [0, 7, 12345])
def test_planned_bags_are_the_documented_bags_and_those_fit_draws(random_state: int) -> None:
    X, y = _problem()
    minority = np.flatnonzero(y != LK)
    rng = check_random_state(random_state)
    seeds = [rng.randint(SEED_BOUND) for _ in range(4)]
    by_hand = [np.sort(np.concatenate([minority, np.random.RandomState(seed).choice(
        np.flatnonzero(y == LK), 26, replace=False)])) for seed in seeds]
    ensemble = MultiClassBalancingEnsemble(make_svm("linear_primal", calibration_cv=3),
                                           n_estimators=4, random_state=random_state)
    planned = ensemble.planned_bags(y)
    assert [len(bag) for bag in planned] == [51 + 26] * 4
    for bag, expected in zip(planned, by_hand, strict=True):
        np.testing.assert_array_equal(bag, expected)
    assert not hasattr(ensemble, "bags_")  # nothing was fitted
    ensemble.fit(X, y)
    for bag, fitted in zip(planned, ensemble.bags_, strict=True):
        np.testing.assert_array_equal(bag, fitted)


def test_rows_outside_every_bag_are_never_read_by_fit() -> None:
    X, y = _problem()
    ensemble = MultiClassBalancingEnsemble(make_svm("linear_primal", calibration_cv=3),
                                           n_estimators=2, random_state=3)
    unused = np.setdiff1d(np.arange(len(y)), np.concatenate(ensemble.planned_bags(y)))
    assert len(unused) > 100  # 200 LK, at most 2 x 26 of them drawn
    zeroed = X.copy()
    zeroed[unused] = 0.0
    full = ensemble.fit(X, y).predict_proba(X)
    np.testing.assert_array_equal(clone(ensemble).fit(zeroed, y).predict_proba(X), full)


def test_planned_bags_refuse_one_class() -> None:
    ensemble = MultiClassBalancingEnsemble(n_estimators=2, random_state=0)
    with pytest.raises(ValueError, match=r"^MultiClassBalancingEnsemble needs at least 2 "
                                         r"classes in y to balance; got 1$"):
        ensemble.planned_bags(np.full(10, LK))


def test_planned_bags_of_two_classes_are_the_fitted_bags() -> None:
    # Two classes are enough to balance: 3 minority rows, each bag 3 of the 9 majority ones.
    y = np.array([LK] * 9 + [LCL] * 3)
    ensemble = MultiClassBalancingEnsemble(n_estimators=2, random_state=0)
    planned = ensemble.planned_bags(y)
    fitted = ensemble.fit(np.arange(24.0).reshape(12, 2), y).bags_
    assert [len(bag) for bag in planned] == [6, 6]
    for bag, fitted_bag in zip(planned, fitted, strict=True):
        np.testing.assert_array_equal(bag, fitted_bag)
        assert set(range(9, 12)) <= set(bag.tolist())
