"""SVM backends: the primal Newton solver reaches the optimum, libsvm-style one-vs-one voting,
calibrated probabilities in label order, no warnings, scikit-learn conformance."""

from __future__ import annotations

import subprocess
import sys
import textwrap
import warnings
from pathlib import Path

import numpy as np
import pytest
import scipy.optimize
from sklearn.calibration import CalibratedClassifierCV
from sklearn.datasets import make_classification
from sklearn.exceptions import ConvergenceWarning
from sklearn.model_selection import StratifiedKFold
from sklearn.multiclass import _ovr_decision_function
from sklearn.svm import SVC
from sklearn.utils.class_weight import compute_sample_weight
from sklearn.utils.estimator_checks import parametrize_with_checks
from threadpoolctl import threadpool_limits

import laneintent.models.svm as svm_module
from laneintent.data.labels import CLASS_CODES
from laneintent.models.linear_scorer import _ovo_votes_stacked
from laneintent.models.svm import (
    CalibratedSVM,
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


@pytest.mark.parametrize("weighted", [False, True])
def test_the_hessian_update_equals_the_gram_matrix_rebuilt(weighted: bool) -> None:
    rng = np.random.default_rng(4)
    X = rng.standard_normal((500, 4))
    weight = rng.uniform(0.5, 3.0, 500) if weighted else None
    before = rng.random(500) < 0.6
    after = before.copy()
    after[:40] = ~after[:40]  # 40 rows cross the margin: updated, not rebuilt
    rows = X[after]
    factors = np.ones(after.sum()) if weight is None else weight[after]
    augmented = np.column_stack([rows, np.ones(len(rows))])
    expected = augmented.T @ (factors[:, None] * augmented)
    gram = svm_module._augmented_gram(X, weight, before)
    np.testing.assert_allclose(svm_module._updated_gram(gram, X, weight, before, after),
                               expected, rtol=1e-12, atol=1e-9)
    # Most rows changed: rebuilt from the rows after.
    np.testing.assert_allclose(svm_module._updated_gram(gram, X, weight, before, ~before),
                               svm_module._augmented_gram(X, weight, ~before), rtol=0, atol=0)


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


# --- The primal Newton solver: optimality, stopping rules, hand-computed cases ---------------


def _gradient(w: np.ndarray, b: float, X: np.ndarray, y: np.ndarray, C: float,
              sample_weight: np.ndarray | None = None) -> np.ndarray:
    """Plain-numpy gradient of ``0.5 ||w||² + C Σ_i s_i max(0, 1 - y_i (x_i·w + b))²``."""
    X = np.asarray(X, dtype=np.float64)
    s = np.ones(len(y)) if sample_weight is None else np.asarray(sample_weight, np.float64)
    r = np.maximum(0.0, 1.0 - y * (X @ w + b))
    return np.append(w - 2.0 * C * X.T @ (s * y * r), -2.0 * C * float(s @ (y * r)))


def _relative_gradient(w: np.ndarray, b: float, X: np.ndarray, y: np.ndarray, C: float,
                       sample_weight: np.ndarray | None = None) -> float:
    """Gradient norm at ``(w, b)`` over its norm at the start ``(0, 0)``."""
    start = _gradient(np.zeros(X.shape[1]), 0.0, X, y, C, sample_weight)
    return float(np.linalg.norm(_gradient(w, b, X, y, C, sample_weight))
                 / np.linalg.norm(start))


def _off_centre(seed: int = 1) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    X = rng.standard_normal((200, 5)) + np.array([3.0, 0, 0, 0, 0])
    y = np.where(X[:, 1] + 0.5 * rng.standard_normal(200) > 0, 1.0, -1.0)
    return X, y


@pytest.mark.parametrize("C", [0.01, 1.0, 100.0])
@pytest.mark.parametrize("dtype", [np.float64, np.float32])
@pytest.mark.parametrize("weighted", [False, True])
def test_newton_solver_returns_a_stationary_point(C: float, dtype: type,
                                                  weighted: bool) -> None:
    # float32 samples or weights are the float64 problem of the same values, solved exactly.
    X, y = _off_centre()
    X = X.astype(dtype)
    weight = (np.random.default_rng(3).uniform(0.1, 3.0, len(y)).astype(dtype) if weighted
              else None)
    w, b, n_iter, converged = fit_squared_hinge(X, y, C, sample_weight=weight)
    assert converged and 1 <= n_iter < 30
    assert _relative_gradient(w, b, X, y, C, weight) < 1e-13


def test_newton_solver_with_tol_zero_stops_on_an_unchanged_active_set() -> None:
    # The gradient never reaches exactly 0; the exact optimum is detected by the active set.
    X, y = _off_centre()
    for C in (0.01, 1.0, 100.0):
        w, b, n_iter, converged = fit_squared_hinge(X, y, C, tol=0.0)
        assert converged and n_iter < 10
        assert _relative_gradient(w, b, X, y, C) < 1e-13


def _imbalanced(seed: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """Centred features, ~1/6 positives: the intercept carries much of the gradient."""
    rng = np.random.default_rng(seed)
    X = rng.standard_normal((200, 5))
    y = np.where(X[:, 1] + 0.5 * rng.standard_normal(200) > 1.0, 1.0, -1.0)
    return X, y


@pytest.mark.parametrize("C", [1.0, 100.0])
@pytest.mark.parametrize("problem", [_off_centre, _imbalanced])
def test_newton_solver_stops_at_the_first_step_below_tol(C: float, problem) -> None:  # type: ignore[no-untyped-def]
    X, y = problem()
    # The solver's iterates, step by step (tol=0 runs until the exact optimum).
    ratios = []
    for k in range(1, 10):
        w, b, n_iter, converged = fit_squared_hinge(X, y, C, tol=0.0, max_iter=k)
        assert n_iter == k
        ratios.append(_relative_gradient(w, b, X, y, C))
        if converged:
            break
    assert len(ratios) >= 4 and ratios[-1] < 1e-13
    for tol in (0.5, 0.1, 0.01, 1e-3, 1e-8):
        w, b, n_iter, converged = fit_squared_hinge(X, y, C, tol=tol)
        assert converged
        assert n_iter == next(k for k, r in enumerate(ratios, 1) if r <= tol)
        assert _relative_gradient(w, b, X, y, C) <= tol


def test_newton_solver_max_iter_one_is_the_first_newton_step() -> None:
    # From (0, 0) every sample is in the margin: the first step minimises the quadratic
    # 0.5 ||w||² + C ||1 - Z θ||² (Z = y [X 1], θ = [w b]), a linear system.
    X, y = _off_centre()
    C = 1.0
    Z = y[:, None] * np.hstack([X, np.ones((len(y), 1))])
    P = np.diag([1.0] * X.shape[1] + [0.0])
    theta = np.linalg.solve(P + 2 * C * Z.T @ Z, 2 * C * Z.T @ np.ones(len(y)))
    w, b, n_iter, converged = fit_squared_hinge(X, y, C, max_iter=1)
    assert (n_iter, converged) == (1, False)
    np.testing.assert_allclose(np.append(w, b), theta, rtol=1e-10, atol=1e-12)


def test_newton_solver_takes_at_most_100_steps_by_default() -> None:
    # At the optimum w = -4/13, b = 5/13 the sample (-2, +1) lies exactly on the margin
    # (1 - y (x w + b) = 0), so rounding can flip it in and out of the active set; with tol = 0
    # nothing else stops the solver before max_iter (default 100).
    X = np.array([[3.0], [2.0], [-2.0], [3.0], [3.0], [-3.0], [1.0], [2.0]])
    y = np.array([-1.0, -1.0, 1.0, 1.0, -1.0, 1.0, 1.0, -1.0])
    w, b, n_iter, converged = fit_squared_hinge(X, y, 0.5, tol=0.0)
    assert n_iter <= 100 and (converged or n_iter == 100)
    np.testing.assert_allclose(np.append(w, b), [-4 / 13, 5 / 13], rtol=0, atol=1e-12)
    assert _relative_gradient(w, b, X, y, 0.5) < 1e-13


def test_newton_solver_converges_on_badly_scaled_data() -> None:
    # Features ~100x the margin: full Newton steps overshoot; the line search makes it converge.
    rng = np.random.default_rng(1)
    X = 100.0 * rng.standard_normal((15, 3)) + 3.0
    y = np.where(X[:, 0] + 0.3 * rng.standard_normal(15) > X[:, 0].mean(), 1.0, -1.0)
    w, b, n_iter, converged = fit_squared_hinge(X, y, 1.0)
    assert converged and n_iter <= 20
    assert _relative_gradient(w, b, X, y, 1.0) < 1e-12


@pytest.mark.parametrize("C", [1.0, 1e-12])
def test_newton_solver_fits_the_intercept_in_one_step(C: float) -> None:
    # X = 0: only b matters, minimising 7 (1 - b)² + 3 (1 + b)² -> b = 0.4, for any C.
    w, b, n_iter, converged = fit_squared_hinge(np.zeros((10, 2)),
                                                np.array([1.0] * 7 + [-1.0] * 3), C)
    assert (n_iter, converged) == (1, True)
    np.testing.assert_array_equal(w, 0.0)
    assert b == pytest.approx(0.4, abs=1e-12)


@pytest.mark.parametrize("C", [0.5, 1e-12])
@pytest.mark.parametrize("tol", [1e-6, 0.0])
def test_newton_solver_single_sample(C: float, tol: float) -> None:
    # One positive sample at x = 0: min C max(0, 1 - b)² is reached at b = 1 (the Newton step
    # from b = 0 lands exactly there). C = 0.5 makes the initial gradient norm exactly 1.
    w, b, n_iter, converged = fit_squared_hinge(np.zeros((1, 1)), np.array([1.0]), C, tol=tol)
    assert (n_iter, converged) == (1, True)
    np.testing.assert_array_equal(w, 0.0)
    assert b == pytest.approx(1.0, abs=1e-12)


def test_newton_solver_returns_an_optimal_start_at_once() -> None:
    # X = 0, one sample per class: (w, b) = (0, 0) is the minimum; no Newton step is taken.
    w, b, n_iter, converged = fit_squared_hinge(np.zeros((2, 1)), np.array([1.0, -1.0]), 1.0)
    np.testing.assert_array_equal(w, 0.0)
    assert (b, n_iter, converged) == (0.0, 0, True)


def test_newton_solver_one_class_with_tol_zero() -> None:
    # One class: w = 0, b = 1 leaves no sample in the margin (b unconstrained beyond 1); with
    # tol = 0 the solver iterates until then and must not fail on the singular b row.
    X = np.random.default_rng(4).standard_normal((30, 3))
    w, b, n_iter, converged = fit_squared_hinge(X, np.ones(30), 1.0, tol=0.0)
    assert converged and n_iter < 10
    np.testing.assert_allclose(w, 0.0, atol=1e-12)
    assert b == pytest.approx(1.0, abs=1e-12)


# --- PrimalLinearSVC -----------------------------------------------------------------------


def test_primal_svc_binary_hand_computed_and_zero_decision_is_the_first_class() -> None:
    # Symmetric data: b = 0 and min 0.5 w² + 2 (1 - w)² gives w = 0.8, margins 0.2 > 0.
    model = PrimalLinearSVC().fit(np.array([[-1.0], [1.0]]), np.array(["a", "b"]))
    assert model.coef_ == pytest.approx(np.array([[0.8]]), rel=1e-12)
    np.testing.assert_array_equal(model.intercept_, [0.0])
    np.testing.assert_array_equal(model.n_iter_, [1])
    np.testing.assert_array_equal(model.pairs_, [[0, 1]])
    # A decision of exactly 0 is not positive: libsvm's convention gives the first class.
    assert model.decision_function(np.array([[0.0]]))[0] == 0.0
    assert list(model.predict(np.array([[0.0], [1e-3], [-1e-3]]))) == ["a", "b", "a"]


def test_primal_svc_validates_c_and_classes() -> None:
    X, y = _three_class(30)
    for C in (0.0, -1.0):
        with pytest.raises(ValueError, match=rf"^C must be > 0, got {C!r}$"):
            PrimalLinearSVC(C=C).fit(X, y)
    with pytest.raises(ValueError,
                       match=r"^PrimalLinearSVC needs samples of at least 2 classes; got 1 class$"):
        PrimalLinearSVC().fit(X, np.zeros(len(X), dtype=int))
    assert PrimalLinearSVC().get_params() == {"C": 1.0, "max_iter": 100, "tol": 1e-6}


def test_primal_svc_passes_its_parameters_to_the_solver(monkeypatch: pytest.MonkeyPatch) -> None:
    X, y = _three_class(60)
    weight = np.linspace(0.5, 2.0, len(y))
    calls = []

    def solver(Xp, yp, C, **kwargs):  # type: ignore[no-untyped-def]
        calls.append((Xp, yp, C, kwargs))
        return np.full(Xp.shape[1], float(len(calls))), -float(len(calls)), 2, True

    monkeypatch.setattr(svm_module, "fit_squared_hinge", solver)
    model = PrimalLinearSVC(C=2.5, tol=1e-3, max_iter=7).fit(X, y, sample_weight=weight)
    assert len(calls) == 3
    for (Xp, yp, C, kwargs), (i, j) in zip(calls, [(0, 1), (0, 2), (1, 2)], strict=True):
        mask = (y == i) | (y == j)
        np.testing.assert_array_equal(Xp, X[mask].astype(np.float64))
        np.testing.assert_array_equal(yp, np.where(y[mask] == j, 1.0, -1.0))
        assert C == 2.5 and type(C) is float
        assert set(kwargs) == {"tol", "max_iter", "sample_weight"}
        assert (kwargs["tol"], kwargs["max_iter"]) == (1e-3, 7)
        np.testing.assert_array_equal(kwargs["sample_weight"], weight[mask])
    np.testing.assert_array_equal(model.coef_, np.repeat([[1.0], [2.0], [3.0]], 6, axis=1))
    np.testing.assert_array_equal(model.intercept_, [-1.0, -2.0, -3.0])
    np.testing.assert_array_equal(model.n_iter_, [2, 2, 2])


def test_primal_svc_warns_when_the_solver_does_not_converge() -> None:
    X, y = _off_centre()
    with pytest.warns(ConvergenceWarning) as record:
        model = PrimalLinearSVC(max_iter=1).fit(X, y)
    messages = [str(w.message) for w in record if w.category is ConvergenceWarning]
    assert len(messages) == 1
    assert messages[0].startswith("PrimalLinearSVC: Newton solver for classes (")
    assert messages[0].endswith(") did not reach tol=1e-06 in 1 steps")
    np.testing.assert_array_equal(model.n_iter_, [1])


_THREAD_HELPERS = """
import numpy as np
from threadpoolctl import threadpool_info, threadpool_limits
import laneintent.models.svm as svm_module


def _blas_threads():
    return [i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"]


def _openmp_threads():
    return [i["num_threads"] for i in threadpool_info() if i["user_api"] == "openmp"]
"""


def _in_a_fresh_process(body: str) -> None:
    """Run ``body`` (after :data:`_THREAD_HELPERS`) in a new interpreter; its asserts must hold.

    Thread pools are process state: a library another test loaded (libsumo brings its own
    OpenMP-threaded OpenBLAS and libgomp) would change what these tests see.
    """
    code = _THREAD_HELPERS + textwrap.dedent(body)
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            cwd=Path(__file__).resolve().parents[2])
    assert result.returncode == 0, result.stderr


def test_single_threaded_blas_limits_blas_only() -> None:
    _in_a_fresh_process("""
        import torch  # its OpenMP pool must stay as it is
        with threadpool_limits(limits=3, user_api="blas"):
            openmp = _openmp_threads()
            assert set(_blas_threads()) == {3}
            for _ in range(2):  # the first call builds the controller, the second reuses it
                with svm_module._single_threaded_blas():
                    assert set(_blas_threads()) == {1}
                    assert _openmp_threads() == openmp
                assert set(_blas_threads()) == {3}
    """)


@pytest.mark.parametrize(("n_rows", "threads"), [(1_000, 1), (1_000_000, 1), (1_000_001, 3)])
def test_primal_svc_runs_blas_single_threaded_up_to_2m_values(n_rows: int, threads: int) -> None:
    _in_a_fresh_process(f"""
        seen = []

        def solver(Xp, yp, C, **kwargs):
            seen.append(_blas_threads())
            return np.zeros(Xp.shape[1]), 0.0, 1, True

        svm_module.fit_squared_hinge = solver
        X = np.zeros(({n_rows}, 2))  # 2 values per row: 2,000,000 values at 1,000,000 rows
        with threadpool_limits(limits=3, user_api="blas"):
            svm_module.PrimalLinearSVC().fit(X, np.arange({n_rows}) % 2)
        assert len(seen) == 1 and set(seen[0]) == {{{threads}}}, seen
    """)


# --- One-vs-one votes: ties and exact zeros ------------------------------------------------


_PAIRS_3 = np.array([(0, 1), (0, 2), (1, 2)])
# Row 0: all decisions exactly 0 -> every vote to the first class of its pair: votes (2, 1, 0).
# Row 1: one vote each; confidences (1, 0.5, -1.5) -> 1 + c / (3 (|c| + 1)) breaks the tie.
_DECISIONS_3 = np.array([[0.0, 0.0, 0.0], [1.0, -2.0, 0.5]])
_VOTES_3 = np.array([[2.0, 1.0, 0.0], [1.0 + 1 / 6, 1.0 + 1 / 9, 1.0 - 0.2]])
# The same decisions negated: confidences (-1, -0.5, 1.5).
_VOTES_3_NEGATED = np.array([[2.0, 1.0, 0.0], [1.0 - 1 / 6, 1.0 - 1 / 9, 1.0 + 0.2]])


def test_ovo_votes_hand_computed_ties_and_zero_decisions() -> None:
    np.testing.assert_allclose(_ovo_votes(_DECISIONS_3, _PAIRS_3, 3), _VOTES_3,
                               rtol=1e-15, atol=0)
    np.testing.assert_allclose(_ovo_votes(-_DECISIONS_3, _PAIRS_3, 3), _VOTES_3_NEGATED,
                               rtol=1e-15, atol=0)


def test_ovo_votes_stacked_hand_computed_ties_and_zero_decisions() -> None:
    decisions = np.stack([_DECISIONS_3, -_DECISIONS_3], axis=1)  # (N, g = 2 members, P)
    np.testing.assert_allclose(_ovo_votes_stacked(decisions, _PAIRS_3, 3),
                               np.stack([_VOTES_3, _VOTES_3_NEGATED], axis=1),
                               rtol=1e-15, atol=0)


# --- CalibratedSVM and make_svm ------------------------------------------------------------


@pytest.mark.parametrize("kind", ["svc_linear", "linear_primal"])
@pytest.mark.parametrize("class_weight", [None, "balanced"])
def test_calibrated_svm_is_scikit_learns_sigmoid_calibration(kind: str,
                                                             class_weight: str | None) -> None:
    X, y = make_classification(n_samples=240, n_features=5, n_informative=3, n_redundant=0,
                               n_classes=3, n_clusters_per_class=1, weights=[0.25, 0.5, 0.25],
                               random_state=3)
    base = SVC(kernel="linear", C=0.5) if kind == "svc_linear" else PrimalLinearSVC(C=0.5)
    reference = CalibratedClassifierCV(
        base, method="sigmoid", ensemble=False,
        cv=StratifiedKFold(n_splits=3, shuffle=True, random_state=4),
    ).fit(X, y, sample_weight=(None if class_weight is None
                               else compute_sample_weight(class_weight, y)))
    model = make_svm(kind, C=0.5, calibration_cv=3, random_state=4,
                     class_weight=class_weight).fit(X, y)
    np.testing.assert_array_equal(model.predict_proba(X), reference.predict_proba(X))
    np.testing.assert_array_equal(model.predict(X), reference.predict(X))


def test_make_svm_parameters_and_defaults() -> None:
    assert make_svm("linear_primal").get_params() == {
        "kind": "linear_primal", "C": 1.0, "calibration_cv": 5, "random_state": None,
        "class_weight": None}
    assert make_svm("svc_linear", C=0.25, calibration_cv=3, random_state=7,
                    class_weight="balanced").get_params() == {
        "kind": "svc_linear", "C": 0.25, "calibration_cv": 3, "random_state": 7,
        "class_weight": "balanced"}
    assert CalibratedSVM().get_params() == make_svm("linear_primal").get_params()


def test_calibration_folds_validation() -> None:
    X, y = _three_class(60)
    for bad in (1, 0, 3.0, "5"):
        with pytest.raises(ValueError,
                           match=rf"^calibration_cv must be an integer >= 2, got {bad!r}$"):
            make_svm("linear_primal", calibration_cv=bad).fit(X, y)  # type: ignore[arg-type]
    model = make_svm("linear_primal", calibration_cv=2).fit(X, y)
    assert model.calibrated_.cv.get_n_splits() == 2
    model = make_svm("linear_primal", calibration_cv=np.int64(3)).fit(X, y)  # type: ignore[arg-type]
    assert model.calibrated_.cv.get_n_splits() == 3
    # A smallest class of exactly 2 samples still calibrates, on 2 folds.
    keep = np.concatenate([np.flatnonzero(y == 0)[:2], np.flatnonzero(y != 0)])
    model = make_svm("linear_primal").fit(X[keep], y[keep])
    assert model.calibrated_.cv.get_n_splits() == 2
    with pytest.raises(ValueError, match=r"^CalibratedSVM: probability calibration needs >= 2 "
                                         r"samples of every class, the smallest class has 1$"):
        make_svm("linear_primal").fit(X[keep][1:], y[keep][1:])
    with pytest.raises(ValueError,
                       match=r"^CalibratedSVM needs samples of at least 2 classes; got one class$"):
        make_svm("linear_primal").fit(X, np.zeros(len(X), dtype=int))


def test_calibrated_svm_checks_the_number_of_features() -> None:
    X, y = _three_class(60)
    model = make_svm("linear_primal", calibration_cv=3).fit(X, y)
    with pytest.raises(ValueError,
                       match="X has 5 features, but CalibratedSVM is expecting 6 features"):
        model.predict_proba(X[:, :5])
    assert model.n_features_in_ == 6


@parametrize_with_checks(
    [PrimalLinearSVC(), CalibratedSVM("linear_primal", random_state=0),
     CalibratedSVM("svc_linear", random_state=0)]
)
def test_scikit_learn_conformance(estimator, check) -> None:  # type: ignore[no-untyped-def]
    check(estimator)
