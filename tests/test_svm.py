"""SVM backends: the primal Newton solver reaches the optimum, libsvm-style one-vs-one voting,
calibrated probabilities in label order, no warnings, scikit-learn conformance."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import scipy.optimize
from sklearn.datasets import make_classification
from sklearn.multiclass import _ovr_decision_function
from sklearn.svm import SVC
from sklearn.utils.estimator_checks import parametrize_with_checks
from threadpoolctl import threadpool_limits

from laneintent.labels import CLASS_CODES
from laneintent.svm import (
    CalibratedSVM,
    LinearEnsembleScorer,
    PrimalLinearSVC,
    _ovo_votes,
    fit_squared_hinge,
    make_svm,
)


@pytest.fixture(autouse=True, scope="module")
def _single_threaded_blas():  # type: ignore[no-untyped-def]
    """Tiny problems: BLAS threads only add start-up cost (and contention on a shared box)."""
    with threadpool_limits(1, user_api="blas"):
        yield


def _three_class(n: int = 300, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    X, y = make_classification(n_samples=n, n_features=6, n_informative=4, n_redundant=0,
                               n_classes=3, n_clusters_per_class=1, class_sep=1.0,
                               random_state=seed)
    return X.astype(np.float32), y


def _objective(theta: np.ndarray, X: np.ndarray, y: np.ndarray, C: float) -> float:
    w, b = theta[:-1], theta[-1]
    r = np.maximum(0.0, 1.0 - y * (X @ w + b))
    return 0.5 * float(w @ w) + C * float(r @ r)


@pytest.mark.parametrize("C", [0.01, 1.0, 100.0])
def test_newton_solver_reaches_the_minimum(C: float) -> None:
    rng = np.random.default_rng(1)
    X = rng.standard_normal((200, 5)) + np.array([3.0, 0, 0, 0, 0])  # off-centre: b matters
    y = np.where(X[:, 1] + 0.5 * rng.standard_normal(200) > 0, 1.0, -1.0)
    w, b, n_iter, converged = fit_squared_hinge(X, y, C)
    assert converged and n_iter < 30
    reference = scipy.optimize.minimize(
        _objective, np.zeros(6), args=(X, y, C), method="L-BFGS-B",
        options={"gtol": 1e-12, "ftol": 1e-15, "maxiter": 10000},
    )
    ours = _objective(np.append(w, b), X, y, C)
    assert ours <= reference.fun * (1 + 1e-9)
    np.testing.assert_allclose(np.append(w, b), reference.x, rtol=1e-4, atol=1e-5)


def test_newton_solver_does_not_penalise_the_intercept() -> None:
    # All samples far on one side with huge C: the unpenalised b moves freely to fit them.
    X = np.zeros((10, 2))
    y = np.array([1.0] * 7 + [-1.0] * 3)
    w, b, _, _ = fit_squared_hinge(X, y, C=1.0)
    np.testing.assert_allclose(w, 0.0, atol=1e-12)
    # Minimises 7 (1 - b)^2 + 3 (1 + b)^2 -> b = 0.4 exactly.
    assert b == pytest.approx(0.4, abs=1e-10)


def test_ovo_votes_match_scikit_learn_aggregation() -> None:
    rng = np.random.default_rng(2)
    n_classes = 4
    pairs = np.array([(i, j) for i in range(n_classes) for j in range(i + 1, n_classes)])
    decisions = rng.standard_normal((50, len(pairs)))
    expected = _ovr_decision_function((decisions > 0).astype(int), decisions, n_classes)
    np.testing.assert_allclose(_ovo_votes(decisions, pairs, n_classes), expected)


def test_primal_svc_one_vs_one_agrees_with_libsvm_linear_svc() -> None:
    X, y = _three_class(400)
    ours = PrimalLinearSVC(C=1.0).fit(X, y)
    libsvm = SVC(kernel="linear", C=1.0).fit(X, y)
    assert ours.coef_.shape == (3, X.shape[1])
    # Different losses (squared vs plain hinge), same scheme: nearly the same decisions.
    assert np.mean(ours.predict(X) == libsvm.predict(X)) > 0.95
    assert np.mean(ours.predict(X) == y) > 0.8


def test_primal_svc_binary_decision_sign_is_the_second_class() -> None:
    X = np.array([[-2.0], [-1.0], [1.0], [2.0]])
    y = np.array(["left", "left", "right", "right"])
    model = PrimalLinearSVC().fit(X, y)
    scores = model.decision_function(X)
    assert scores.shape == (4,)
    assert list(model.predict(X)) == list(y)
    assert scores[0] < 0 < scores[-1]


@pytest.mark.parametrize("kind", ["svc_linear", "linear_primal"])
def test_probabilities_in_label_order_without_warnings(kind: str) -> None:
    X, y = _three_class(240)
    order = np.random.default_rng(0).permutation(len(y))  # labels first seen out of order
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        model = make_svm(kind, C=1.0, calibration_cv=3, random_state=0).fit(X[order], y[order])
        proba = model.predict_proba(X)
    assert list(model.classes_) == list(CLASS_CODES)
    assert proba.shape == (len(X), 3)
    np.testing.assert_allclose(proba.sum(axis=1), 1.0, rtol=1e-12)
    # Probabilities carry the information: the true class gets the most mass on average.
    assert np.mean(proba[np.arange(len(y)), y]) > 0.6
    assert np.mean(model.predict(X) == y) > 0.8


def test_backends_agree_on_accuracy() -> None:
    X, y = _three_class(300, seed=3)
    train, test = np.arange(200), np.arange(200, 300)
    accuracy = {
        kind: np.mean(make_svm(kind, random_state=0).fit(X[train], y[train]).predict(X[test])
                      == y[test])
        for kind in ("svc_linear", "linear_primal")
    }
    assert abs(accuracy["svc_linear"] - accuracy["linear_primal"]) <= 0.05


def test_calibration_is_seeded() -> None:
    X, y = _three_class(150)
    a = make_svm("linear_primal", random_state=1).fit(X, y).predict_proba(X)
    b = make_svm("linear_primal", random_state=1).fit(X, y).predict_proba(X)
    c = make_svm("linear_primal", random_state=2).fit(X, y).predict_proba(X)
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)


def test_small_classes_use_fewer_calibration_folds() -> None:
    X, y = _three_class(60)
    keep = np.concatenate([np.flatnonzero(y == 0)[:3], np.flatnonzero(y != 0)])
    model = make_svm("linear_primal", calibration_cv=5).fit(X[keep], y[keep])
    assert model.calibrated_.cv.get_n_splits() == 3
    with pytest.raises(ValueError, match="smallest class has 1"):
        make_svm("linear_primal").fit(X[keep][2:], y[keep][2:])


def test_unknown_kind_is_refused() -> None:
    with pytest.raises(ValueError, match="unknown SVM kind 'rbf'"):
        make_svm("rbf")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="unknown SVM kind"):
        CalibratedSVM(kind="rbf").fit(*_three_class(30))  # type: ignore[arg-type]


def test_c_is_a_direct_parameter() -> None:
    model = make_svm("svc_linear", C=3.0)
    assert model.get_params()["C"] == 3.0
    model.set_params(C=0.5).fit(*_three_class(90))
    assert model.calibrated_.estimator.C == 0.5


def _members(kind: str, n_classes: int, n_members: int = 3, labels: np.ndarray | None = None
             ) -> tuple[list[CalibratedSVM], np.ndarray, np.ndarray]:
    """Members fitted on different random halves of one problem, and the problem."""
    X, y = make_classification(n_samples=240, n_features=5, n_informative=3, n_redundant=0,
                               n_classes=n_classes, n_clusters_per_class=1,
                               weights=[0.25, 0.5, 0.25][:n_classes] if n_classes == 3 else
                               [0.3, 0.7], random_state=n_classes)
    if labels is not None:
        y = labels[y]
    rng = np.random.default_rng(1)
    members = []
    for seed in range(n_members):
        half = rng.choice(len(y), len(y) // 2, replace=False)
        members.append(make_svm(kind, C=0.5, calibration_cv=3, random_state=seed)
                       .fit(X[half], y[half]))
    return members, X, y


@pytest.mark.parametrize("kind", ["svc_linear", "linear_primal"])
@pytest.mark.parametrize("n_classes", [2, 3])
def test_linear_scorer_equals_the_members_probabilities(kind: str, n_classes: int) -> None:
    members, X, y = _members(kind, n_classes)
    scorer = LinearEnsembleScorer.from_members(members, np.unique(y))
    assert scorer is not None
    rng = np.random.default_rng(2)
    # Training-like rows, rows far outside (saturated sigmoids, one-sided votes), float32.
    queries = [X, 8.0 * rng.standard_normal((200, X.shape[1])), X[:7].astype(np.float32),
               X[3:4]]
    for Q in queries:
        reference = np.stack([m.predict_proba(Q) for m in members])
        for k in (1, 2, 3):
            got = scorer.predict_proba_members(Q, n_members=k)
            assert got.shape == (k, len(Q), n_classes)
            np.testing.assert_allclose(got, reference[:k], rtol=0, atol=1e-10)
            if kind == "linear_primal":  # the member's own operations: bit for bit
                np.testing.assert_array_equal(got, reference[:k])
            np.testing.assert_allclose(scorer.predict_proba(Q, n_members=k),
                                       reference[:k].mean(axis=0), rtol=0, atol=1e-10)
    # The members disagree, so this is not one member scored three times.
    assert not np.allclose(reference[0], reference[1], atol=1e-3)
    with pytest.raises(ValueError, match=r"n_members must be an integer in \[1, 3\]"):
        scorer.predict_proba(X, n_members=4)
    with pytest.raises(ValueError, match=r"expected X of shape \(N, 5\)"):
        scorer.predict_proba(X[:, :4])


def test_linear_scorer_places_a_member_without_a_class_and_keeps_string_labels() -> None:
    labels = np.array(["LCL", "LK", "LCR"])
    members, X, y = _members("linear_primal", 3, n_members=2, labels=labels)
    classes = np.unique(y)  # sorted: LCL, LCR, LK
    two = y != "LCL"
    members.insert(1, make_svm("svc_linear", calibration_cv=3, random_state=0)
                   .fit(X[two], y[two]))
    scorer = LinearEnsembleScorer.from_members(members, classes)
    assert scorer is not None and len(scorer.groups) == 2
    reference = np.zeros((3, len(X), 3))
    reference[[0, 2]] = [m.predict_proba(X) for m in (members[0], members[2])]
    reference[1][:, np.searchsorted(classes, members[1].classes_)] = members[1].predict_proba(X)
    np.testing.assert_allclose(scorer.predict_proba_members(X), reference, rtol=0, atol=1e-10)
    assert np.all(reference[1][:, 0] == 0) and np.all(reference[1][:, 1:] > 0)


def test_linear_scorer_declines_other_members() -> None:
    from sklearn.linear_model import LogisticRegression

    members, X, y = _members("linear_primal", 3, n_members=2)
    other = LogisticRegression().fit(X, y)
    assert LinearEnsembleScorer.from_members([members[0], other], np.unique(y)) is None
    assert LinearEnsembleScorer.from_members([CalibratedSVM()], np.unique(y)) is None  # unfitted


@parametrize_with_checks(
    [PrimalLinearSVC(), CalibratedSVM("linear_primal", random_state=0),
     CalibratedSVM("svc_linear", random_state=0)]
)
def test_scikit_learn_conformance(estimator, check) -> None:  # type: ignore[no-untyped-def]
    check(estimator)
