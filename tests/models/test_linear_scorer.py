"""LinearEnsembleScorer: the stacked fast path equals scikit-learn's public calibration path."""

from __future__ import annotations

import copy
import re
from pathlib import Path

import numpy as np
import pytest
import sklearn
from packaging.requirements import Requirement
from sklearn.calibration import CalibratedClassifierCV
from sklearn.datasets import make_classification
from sklearn.isotonic import IsotonicRegression
from sklearn.linear_model import LogisticRegression
from sklearn.model_selection import StratifiedKFold
from sklearn.svm import SVC
from threadpoolctl import threadpool_limits

from laneintent.models.ensemble import MultiClassBalancingEnsemble
from laneintent.models.linear_scorer import LinearEnsembleScorer, _linear_decision
from laneintent.models.svm import CalibratedSVM, PrimalLinearSVC, make_svm

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(autouse=True, scope="module")
def _single_threaded_blas():  # type: ignore[no-untyped-def]
    """Tiny problems: BLAS threads only add start-up cost (and contention on a shared box)."""
    with threadpool_limits(1, user_api="blas"):
        yield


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
    members, X, y = _members("linear_primal", 3, n_members=2)
    other = LogisticRegression().fit(X, y)
    assert LinearEnsembleScorer.from_members([members[0], other], np.unique(y)) is None
    assert LinearEnsembleScorer.from_members([CalibratedSVM()], np.unique(y)) is None  # unfitted


# --- What it declines, the uniform fallback -----------------------------------------------


def test_linear_decision_declines_svcs_it_cannot_reproduce() -> None:
    X, y = _members("linear_primal", 3, n_members=0)[1:]
    assert _linear_decision(SVC(kernel="rbf").fit(X, y)) is None
    assert _linear_decision(SVC(kernel="linear", decision_function_shape="ovo").fit(X, y)) is None
    assert _linear_decision(LogisticRegression().fit(X, y)) is None


class _OtherCalibration(CalibratedClassifierCV):
    """Another calibration class: its probabilities need not be scikit-learn's."""


def _corrupt(member: CalibratedSVM, how: str) -> None:
    calibrated = member.calibrated_
    inner = calibrated.calibrated_classifiers_[0]
    if how == "calibration subclass":
        calibrated.__class__ = _OtherCalibration
    elif how == "isotonic":
        calibrated.method = "isotonic"
    elif how == "cross-validated ensemble":
        calibrated.calibrated_classifiers_ = [inner, copy.deepcopy(inner)]
    elif how == "inner isotonic":
        inner.method = "isotonic"
    elif how == "calibrator of another type":
        inner.calibrators[0] = IsotonicRegression().fit([0.0, 1.0], [0.0, 1.0])
    elif how == "estimator classes differ":
        inner.estimator.classes_ = inner.estimator.classes_[::-1].copy()
    elif how == "calibrator missing":
        inner.calibrators = inner.calibrators[:-1]


@pytest.mark.parametrize("how", [
    "calibration subclass", "isotonic", "cross-validated ensemble", "inner isotonic",
    "calibrator of another type", "estimator classes differ", "calibrator missing",
])
def test_linear_scorer_declines_members_it_cannot_reproduce(how: str) -> None:
    members, _, y = _members("linear_primal", 3, n_members=2)
    assert LinearEnsembleScorer.from_members(members, np.unique(y)) is not None
    _corrupt(members[1], how)
    assert LinearEnsembleScorer.from_members(members, np.unique(y)) is None


def test_linear_scorer_declines_inconsistent_classes_and_features() -> None:
    members, X, y = _members("linear_primal", 3, n_members=1)
    assert LinearEnsembleScorer.from_members([], np.array([0, 1, 2])) is None
    # A member class missing from `classes`, inside or beyond its range.
    assert LinearEnsembleScorer.from_members(members, np.array([0, 2, 5])) is None
    assert LinearEnsembleScorer.from_members(members, np.array([0, 1])) is None
    assert LinearEnsembleScorer.from_members(members, np.array([-1, 0, 1])) is None
    # Members over different features.
    narrow = make_svm("linear_primal", calibration_cv=3, random_state=0).fit(X[:, :4], y)
    assert LinearEnsembleScorer.from_members([members[0], narrow], np.unique(y)) is None
    assert LinearEnsembleScorer.from_members([narrow, members[0]], np.unique(y)) is None


def test_linear_scorer_scores_object_arrays_and_lists_of_rows() -> None:
    # E.g. a mixed-dtype DataFrame's values: numbers in an object array, scored as floats.
    members, X, y = _members("linear_primal", 3, n_members=2)
    scorer = LinearEnsembleScorer.from_members(members, np.unique(y))
    assert scorer is not None
    reference = np.stack([m.predict_proba(X) for m in members])
    for Q in (X.astype(object), X.tolist()):
        np.testing.assert_array_equal(scorer.predict_proba_members(Q), reference)


def test_linear_scorer_uniform_where_every_sigmoid_underflows() -> None:
    # 1 / (1 + exp(1000)) == 0 for every class: scikit-learn falls back to 1/3 each.
    members, X, y = _members("linear_primal", 3, n_members=2)
    for calibrator in members[1].calibrated_.calibrated_classifiers_[0].calibrators:
        calibrator.a_, calibrator.b_ = 0.0, 1000.0
    scorer = LinearEnsembleScorer.from_members(members, np.unique(y))
    assert scorer is not None
    got = scorer.predict_proba_members(X)
    np.testing.assert_array_equal(got[1], np.full((len(X), 3), 1 / 3))
    np.testing.assert_array_equal(got[1], members[1].predict_proba(X))
    np.testing.assert_array_equal(got[0], members[0].predict_proba(X))


# --- The fast path against the public API, and the scikit-learn range it is tested on -------


@pytest.mark.parametrize("kind", ["svc_linear", "linear_primal"])
@pytest.mark.parametrize("n_classes", [2, 3])
def test_linear_scorer_equals_public_calibrated_classifier_cv(kind: str, n_classes: int) -> None:
    # The reference uses public API only: CalibratedClassifierCV fitted and scored as its docs
    # describe, on the folds CalibratedSVM documents (stratified, shuffled, its random_state).
    _, X, y = _members(kind, n_classes, n_members=0)
    rng = np.random.default_rng(1)
    members, references = [], []
    queries = np.vstack([X, 8.0 * np.random.default_rng(2).standard_normal((50, X.shape[1]))])
    for seed in range(3):
        half = rng.choice(len(y), len(y) // 2, replace=False)
        members.append(make_svm(kind, C=0.5, calibration_cv=3, random_state=seed)
                       .fit(X[half], y[half]))
        base = SVC(kernel="linear", C=0.5) if kind == "svc_linear" else PrimalLinearSVC(C=0.5)
        public = CalibratedClassifierCV(
            base, method="sigmoid", ensemble=False,
            cv=StratifiedKFold(n_splits=3, shuffle=True, random_state=seed),
        ).fit(X[half], y[half])
        references.append(public.predict_proba(queries))
    scorer = LinearEnsembleScorer.from_members(members, np.unique(y))
    assert scorer is not None
    np.testing.assert_allclose(scorer.predict_proba_members(queries), np.stack(references),
                               rtol=0, atol=1e-12)
    np.testing.assert_allclose(scorer.predict_proba(queries), np.mean(references, axis=0),
                               rtol=0, atol=1e-12)


@pytest.mark.parametrize("kind", ["svc_linear", "linear_primal"])
def test_ensemble_fast_path_equals_the_members_public_calibration(kind: str) -> None:
    _, X, y = _members(kind, 3, n_members=0)
    ensemble = MultiClassBalancingEnsemble(make_svm(kind, calibration_cv=3), n_estimators=3,
                                           random_state=0).fit(X, y)
    assert ensemble.linear_scorer() is not None  # predict_proba takes the fast path
    public = [member.calibrated_.predict_proba(X) for member in ensemble.estimators_]
    assert type(ensemble.estimators_[0].calibrated_) is CalibratedClassifierCV
    np.testing.assert_allclose(ensemble.predict_proba_members(X), np.stack(public),
                               rtol=0, atol=1e-12)
    np.testing.assert_allclose(ensemble.predict_proba(X), np.mean(public, axis=0),
                               rtol=0, atol=1e-12)


def _scikit_learn_requirement() -> Requirement:
    # packaging comes with pytest; a regex instead of tomllib (Python >= 3.11) keeps 3.10.
    (spec,) = re.findall(r'^\s*"(scikit-learn\b[^"]*)"', (ROOT / "pyproject.toml").read_text(),
                         flags=re.MULTILINE)
    return Requirement(spec)


def test_scikit_learn_is_pinned_to_the_tested_range() -> None:
    # The scorer reads private scikit-learn internals: a release outside the bounds may change
    # them, so the pin must have an upper bound and the installed version must lie inside.
    specifier = _scikit_learn_requirement().specifier
    assert any(s.operator == "<" for s in specifier), str(specifier)
    assert specifier.contains(sklearn.__version__), (sklearn.__version__, str(specifier))
