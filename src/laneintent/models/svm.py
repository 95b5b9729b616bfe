"""SVM base classifiers of the MCBE behind one factory, :func:`make_svm` (paper §III-C).

Two backends with the same multiclass scheme (one-vs-one linear SVMs, votes + confidences as
in libsvm's ``decision_function_shape='ovr'``) and the same probabilities (Platt sigmoids fitted
on cross-validated decision values, normalised over classes):

``svc_linear``
    The authors' classifier, scikit-learn's libsvm ``SVC(kernel='linear')``. The authors used
    ``SVC(probability=True)``, deprecated in scikit-learn 1.9; the replacement scikit-learn
    recommends, ``CalibratedClassifierCV(SVC(), ensemble=False)``, is used instead. Its cost
    grows about with n² (hours per base learner at the paper's ~100k windows per bag).
``linear_primal``
    The same linear one-vs-one SVM with the squared hinge loss and an unpenalised intercept,
    solved exactly in the primal by Newton's method (:class:`PrimalLinearSVC`). Cost grows
    linearly with n (``O(n d²)`` per Newton step, ~5 steps): one binary problem of 100k x 519
    took ~10 s on 2 cores, about a minute or two per base learner at paper scale.

Both expose ``predict_proba`` with columns in ``classes_`` order (the label codes of
:mod:`laneintent.data.labels` sorted: LCL, LK, LCR).
"""

from __future__ import annotations

import contextlib
import dataclasses
import warnings
from collections.abc import Sequence
from typing import Any, Literal, get_args

import numpy as np
import scipy.linalg
import scipy.special
from sklearn.base import BaseEstimator, ClassifierMixin, clone
from sklearn.calibration import CalibratedClassifierCV, _SigmoidCalibration
from sklearn.exceptions import ConvergenceWarning
from sklearn.model_selection import StratifiedKFold
from sklearn.svm import SVC
from sklearn.utils.class_weight import compute_sample_weight
from sklearn.utils.multiclass import check_classification_targets
from sklearn.utils.validation import _check_sample_weight, check_is_fitted, validate_data
from threadpoolctl import ThreadpoolController

SVMKind = Literal["svc_linear", "linear_primal"]
SVM_KINDS: tuple[str, ...] = get_args(SVMKind)

_SINGLE_THREAD_MAX_VALUES = 2_000_000
"""Below this many values in X, BLAS runs single-threaded: for small Newton systems thread
start-up costs more than it saves, and much more on a loaded machine."""

_controllers: list[ThreadpoolController] = []


def _single_threaded_blas() -> contextlib.AbstractContextManager[object]:
    # One controller for the process: building one scans the loaded libraries (milliseconds).
    if not _controllers:
        _controllers.append(ThreadpoolController())
    return _controllers[0].limit(limits=1, user_api="blas")


def fit_squared_hinge(
    X: np.ndarray,
    y: np.ndarray,
    C: float,
    *,
    tol: float = 1e-6,
    max_iter: int = 100,
    sample_weight: np.ndarray | None = None,
) -> tuple[np.ndarray, float, int, bool]:
    """Binary linear SVM with squared hinge loss, solved in the primal by Newton's method.

    Minimises ``0.5 ||w||² + C Σ_i max(0, 1 - y_i (x_i·w + b))²`` over ``w`` and the
    *unpenalised* intercept ``b`` (as libsvm's SVC; liblinear's ``LinearSVC`` penalises it).
    The objective is convex and piecewise quadratic, so Newton's method with the generalised
    Hessian ``I + 2C [X_A 1]ᵀ[X_A 1]`` over the active set ``A`` (samples inside the margin)
    and an Armijo line search reaches the exact minimiser in a handful of steps: once a full
    step leaves the active set unchanged, the point is optimal.

    Parameters
    ----------
    X
        ``(n, d)`` samples.
    y
        ``(n,)`` targets in {-1, +1}.
    C
        Inverse regularisation strength, > 0.
    tol
        Stop when the gradient norm falls below ``tol`` times its initial value.
    max_iter
        Newton steps at most.
    sample_weight
        ``(n,)`` positive per-sample factors of ``C`` (libsvm's ``class_weight``: ``C_i = C
        w_i``); ``None`` = all 1.

    Returns
    -------
    w, b, n_iter, converged
        ``(d,)`` weights, intercept, Newton steps taken, whether ``tol`` was reached.
    """
    X = np.asarray(X, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    weight = None if sample_weight is None else np.asarray(sample_weight, dtype=np.float64)
    d = X.shape[1]
    w = np.zeros(d)
    b = 0.0

    def evaluate(w: np.ndarray, b: float) -> tuple[float, np.ndarray, float, np.ndarray]:
        residual = 1.0 - y * (X @ w + b)
        active = residual > 0
        scaled = residual[active] if weight is None else weight[active] * residual[active]
        weighted = y[active] * scaled
        value = 0.5 * float(w @ w) + C * float(scaled @ residual[active])
        grad_w = w - 2.0 * C * (X[active].T @ weighted)
        grad_b = -2.0 * C * float(weighted.sum())
        return value, grad_w, grad_b, active

    value, grad_w, grad_b, active = evaluate(w, b)
    initial_norm = float(np.sqrt(grad_w @ grad_w + grad_b**2))
    if initial_norm == 0.0:
        return w, b, 0, True
    for step_count in range(1, max_iter + 1):
        X_active = X[active]
        n_active = X_active.shape[0]
        hessian = np.empty((d + 1, d + 1))
        if weight is None:
            hessian[:d, :d] = (2.0 * C) * (X_active.T @ X_active)
            column_sums = (2.0 * C) * X_active.sum(axis=0)
            weight_sum = float(n_active)
        else:
            weight_active = weight[active]
            hessian[:d, :d] = (2.0 * C) * (X_active.T @ (weight_active[:, None] * X_active))
            column_sums = (2.0 * C) * (weight_active @ X_active)
            weight_sum = float(weight_active.sum())
        hessian[:d, :d][np.diag_indices(d)] += 1.0
        hessian[:d, d] = column_sums
        hessian[d, :d] = column_sums
        # No sample in the margin leaves b unconstrained (gradient 0): a tiny ridge keeps H
        # positive definite without moving the solution.
        hessian[d, d] = 2.0 * C * weight_sum + (1e-12 if n_active == 0 else 0.0)
        gradient = np.append(grad_w, grad_b)
        direction = -scipy.linalg.solve(hessian, gradient, assume_a="pos")
        slope = float(gradient @ direction)
        t = 1.0
        while True:
            new = evaluate(w + t * direction[:d], b + t * direction[d])
            if new[0] <= value + 1e-4 * t * slope or t < 1e-10:
                break
            t *= 0.5
        w = w + t * direction[:d]
        b = b + t * direction[d]
        same_active_set = t == 1.0 and np.array_equal(new[3], active)
        value, grad_w, grad_b, active = new
        norm = float(np.sqrt(grad_w @ grad_w + grad_b**2))
        if same_active_set or norm <= tol * initial_norm:
            return w, b, step_count, True
    return w, b, max_iter, False


def _ovo_votes(decisions: np.ndarray, pairs: np.ndarray, n_classes: int) -> np.ndarray:
    """One-vs-one decisions ``(N, P)`` → ``(N, n_classes)`` votes + scaled confidences.

    The aggregation of libsvm's ``decision_function_shape='ovr'``: each pair ``(i, j)`` gives a
    vote to ``j`` when its decision is positive, else to ``i``; the summed confidences, squashed
    into (-1/3, 1/3), only break ties between equal vote counts.
    """
    votes = np.zeros((decisions.shape[0], n_classes))
    confidence = np.zeros_like(votes)
    for k, (i, j) in enumerate(pairs):
        positive = decisions[:, k] > 0
        votes[:, j] += positive
        votes[:, i] += ~positive
        confidence[:, j] += decisions[:, k]
        confidence[:, i] -= decisions[:, k]
    return votes + confidence / (3.0 * (np.abs(confidence) + 1.0))


class PrimalLinearSVC(ClassifierMixin, BaseEstimator):
    """Linear one-vs-one SVM (squared hinge, unpenalised intercept) solved by primal Newton.

    For every pair of classes ``(i, j)``, ``i < j``, a binary SVM separates ``j`` (positive)
    from ``i`` by :func:`fit_squared_hinge`, as libsvm's ``SVC`` does with the hinge loss. The
    cost of a fit is ``O(n d²)`` per Newton step (a few steps), against libsvm's ``O(n²)``
    or worse, so it stays practical at the paper's ~100k windows per bag.

    Parameters
    ----------
    C : float, default=1.0
        Inverse regularisation strength.
    tol : float, default=1e-6
        Relative gradient-norm tolerance of the Newton solver.
    max_iter : int, default=100
        Newton steps at most per pair; a :class:`~sklearn.exceptions.ConvergenceWarning`
        when reached.

    Attributes
    ----------
    classes_ : ndarray of shape (n_classes,)
    pairs_ : ndarray of shape (n_pairs, 2)
        Class indices ``(i, j)`` of each binary problem.
    coef_ : ndarray of shape (n_pairs, n_features)
    intercept_ : ndarray of shape (n_pairs,)
    n_iter_ : ndarray of shape (n_pairs,)
        Newton steps per pair.
    n_features_in_ : int
    """

    def __init__(self, C: float = 1.0, *, tol: float = 1e-6, max_iter: int = 100) -> None:
        self.C = C
        self.tol = tol
        self.max_iter = max_iter

    def fit(self, X: np.ndarray, y: np.ndarray,
            sample_weight: np.ndarray | None = None) -> PrimalLinearSVC:
        """Fit one binary SVM per pair of classes; ``X`` ``(N, d)``, ``y`` ``(N,)``.

        ``sample_weight`` ``(N,)`` multiplies ``C`` per sample (as ``SVC``'s).
        """
        X, y = validate_data(self, X, y, dtype=np.float64)
        if sample_weight is not None:
            sample_weight = _check_sample_weight(sample_weight, X, dtype=np.float64)
        check_classification_targets(y)
        if not self.C > 0:
            raise ValueError(f"C must be > 0, got {self.C!r}")
        self.classes_, y_index = np.unique(y, return_inverse=True)
        n_classes = len(self.classes_)
        if n_classes < 2:
            raise ValueError(
                f"{type(self).__name__} needs samples of at least 2 classes; got 1 class"
            )
        self.pairs_ = np.array(
            [(i, j) for i in range(n_classes) for j in range(i + 1, n_classes)], dtype=np.intp
        )
        coefs, intercepts, steps = [], [], []
        small = X.size <= _SINGLE_THREAD_MAX_VALUES
        with _single_threaded_blas() if small else contextlib.nullcontext():
            for i, j in self.pairs_:
                w, b, n_iter = self._fit_pair(X, y_index, i, j, sample_weight)
                coefs.append(w)
                intercepts.append(b)
                steps.append(n_iter)
        self.coef_ = np.array(coefs)
        self.intercept_ = np.array(intercepts)
        self.n_iter_ = np.array(steps)
        return self

    def _fit_pair(
        self, X: np.ndarray, y_index: np.ndarray, i: int, j: int,
        sample_weight: np.ndarray | None = None,
    ) -> tuple[np.ndarray, float, int]:
        """Binary SVM of class ``j`` (+1) against class ``i`` (-1)."""
        mask = (y_index == i) | (y_index == j)
        target = np.where(y_index[mask] == j, 1.0, -1.0)
        weight = None if sample_weight is None else sample_weight[mask]
        w, b, n_iter, converged = fit_squared_hinge(
            X[mask], target, float(self.C), tol=self.tol, max_iter=self.max_iter,
            sample_weight=weight,
        )
        if not converged:
            warnings.warn(
                f"{type(self).__name__}: Newton solver for classes "
                f"({self.classes_[i]!r}, {self.classes_[j]!r}) did not reach tol="
                f"{self.tol} in {self.max_iter} steps",
                ConvergenceWarning,
                stacklevel=3,
            )
        return w, b, n_iter

    def decision_function(self, X: np.ndarray) -> np.ndarray:
        """``(N,)`` signed distances for 2 classes (positive = ``classes_[1]``), else
        ``(N, n_classes)`` one-vs-one votes + confidences (libsvm's ``'ovr'`` shape)."""
        check_is_fitted(self)
        X = validate_data(self, X, reset=False, dtype=np.float64)
        decisions = X @ self.coef_.T + self.intercept_
        if len(self.classes_) == 2:
            return decisions[:, 0]
        return _ovo_votes(decisions, self.pairs_, len(self.classes_))

    def predict(self, X: np.ndarray) -> np.ndarray:
        """``(N,)`` predicted labels."""
        scores = self.decision_function(X)
        if scores.ndim == 1:
            return self.classes_[(scores > 0).astype(np.intp)]
        return self.classes_[np.argmax(scores, axis=1)]


class CalibratedSVM(ClassifierMixin, BaseEstimator):
    """A linear SVM backend with Platt-calibrated class probabilities.

    Fits ``CalibratedClassifierCV(base, method='sigmoid', ensemble=False)`` with stratified,
    shuffled ``calibration_cv``-fold cross-validation for the sigmoids (what libsvm's
    ``probability=True`` does internally; fewer folds when the smallest class has fewer
    samples), then refits ``base`` on all samples. ``base`` is
    ``SVC(kernel='linear', C=C)`` for ``kind='svc_linear'`` or ``PrimalLinearSVC(C=C)`` for
    ``kind='linear_primal'``. ``C`` is a parameter of this object itself, so a grid search over
    an ensemble of these uses ``estimator__C``.

    Parameters
    ----------
    kind : {'svc_linear', 'linear_primal'}, default='linear_primal'
    C : float, default=1.0
        SVM inverse regularisation strength.
    calibration_cv : int, default=5
        Folds for the cross-validated decision values the sigmoids are fitted on.
    random_state : int, RandomState or None, default=None
        Shuffles the calibration folds.
    class_weight : dict, 'balanced' or None, default=None
        Per-class weights of the training samples (``'balanced'``: ``n / (n_classes n_c)``),
        in the SVM (a per-sample factor of ``C``, as ``SVC(class_weight=...)``) and in the
        sigmoid fit alike — weighting the SVM alone would be undone by the calibration.

    Attributes
    ----------
    calibrated_ : CalibratedClassifierCV
    classes_ : ndarray of shape (n_classes,)
    n_features_in_ : int
    """

    def __init__(
        self,
        kind: SVMKind = "linear_primal",
        C: float = 1.0,
        *,
        calibration_cv: int = 5,
        random_state: int | np.random.RandomState | None = None,
        class_weight: dict | str | None = None,
    ) -> None:
        self.kind = kind
        self.C = C
        self.calibration_cv = calibration_cv
        self.random_state = random_state
        self.class_weight = class_weight

    def _base_estimator(self) -> BaseEstimator:
        if self.kind == "svc_linear":
            return SVC(kernel="linear", C=self.C)
        if self.kind == "linear_primal":
            return PrimalLinearSVC(C=self.C)
        raise ValueError(f"unknown SVM kind {self.kind!r} (expected one of {SVM_KINDS})")

    def fit(self, X: np.ndarray, y: np.ndarray) -> CalibratedSVM:
        """Fit the SVM and its probability calibration; ``X`` ``(N, d)``, ``y`` ``(N,)``."""
        X, y = validate_data(self, X, y)
        check_classification_targets(y)
        base = self._base_estimator()
        _, counts = np.unique(y, return_counts=True)
        if len(counts) < 2:
            raise ValueError(
                f"{type(self).__name__} needs samples of at least 2 classes; got one class"
            )
        if not isinstance(self.calibration_cv, (int, np.integer)) or self.calibration_cv < 2:
            raise ValueError(f"calibration_cv must be an integer >= 2, got "
                             f"{self.calibration_cv!r}")
        # Stratified folds cannot outnumber the samples of the smallest class.
        n_folds = min(int(self.calibration_cv), int(counts.min()))
        if n_folds < 2:
            raise ValueError(
                f"{type(self).__name__}: probability calibration needs >= 2 samples of every "
                f"class, the smallest class has {counts.min()}"
            )
        folds = StratifiedKFold(n_splits=n_folds, shuffle=True, random_state=self.random_state)
        weight = (None if self.class_weight is None
                  else compute_sample_weight(self.class_weight, y))
        self.calibrated_ = CalibratedClassifierCV(
            clone(base), method="sigmoid", cv=folds, ensemble=False
        ).fit(X, y, sample_weight=weight)
        self.classes_ = self.calibrated_.classes_
        return self

    def predict_proba(self, X: np.ndarray) -> np.ndarray:
        """``(N, n_classes)`` probabilities, columns in ``classes_`` order, rows sum to 1."""
        check_is_fitted(self)
        X = validate_data(self, X, reset=False)
        return self.calibrated_.predict_proba(X)

    def predict(self, X: np.ndarray) -> np.ndarray:
        """``(N,)`` the most probable class."""
        proba = self.predict_proba(X)
        return self.classes_[np.argmax(proba, axis=1)]


def make_svm(
    kind: SVMKind,
    *,
    C: float = 1.0,
    calibration_cv: int = 5,
    random_state: int | np.random.RandomState | None = None,
    class_weight: dict | str | None = None,
) -> CalibratedSVM:
    """The MCBE base classifier of backend ``kind`` (see the module docstring).

    Parameters
    ----------
    kind
        ``'svc_linear'`` (the authors' libsvm SVC, O(n²)) or ``'linear_primal'`` (fast).
    C
        SVM inverse regularisation strength.
    calibration_cv
        Folds for the Platt calibration (libsvm: 5).
    random_state
        Seed of the calibration folds; the ensemble overwrites it per member.
    class_weight
        Per-class factor of ``C`` (``'balanced'``: ``n / (n_classes n_c)``); ``None`` = 1.
    """
    if kind not in SVM_KINDS:
        raise ValueError(f"unknown SVM kind {kind!r} (expected one of {SVM_KINDS})")
    return CalibratedSVM(kind, C, calibration_cv=calibration_cv, random_state=random_state,
                         class_weight=class_weight)


@dataclasses.dataclass(frozen=True)
class _LinearMembers:
    """Members of one output layout, their arrays stacked (see :class:`LinearEnsembleScorer`)."""

    members: np.ndarray
    """``(g,)`` indices of these members in the ensemble, increasing."""
    weights: tuple[np.ndarray, ...]
    """``g`` one-vs-one weights ``(P, d)``, sign: positive = class ``j`` of pair ``(i, j)``."""
    intercepts: tuple[np.ndarray, ...]
    """``g`` intercepts ``(P,)``."""
    slopes: np.ndarray
    """``(g, K)`` sigmoid ``a`` per member and score column (``K = 1`` for 2 classes)."""
    offsets: np.ndarray
    """``(g, K)`` sigmoid ``b``."""
    pairs: np.ndarray
    """``(P, 2)`` class indices ``(i, j)`` of the binary problems (unused for 2 classes)."""
    n_member_classes: int
    score_columns: np.ndarray
    """``(K,)`` member-probability column each calibrated score goes to."""
    ensemble_columns: np.ndarray
    """``(n_member_classes,)`` ensemble column of each member class."""


def _linear_decision(base: BaseEstimator) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """``(P, d)`` weights, ``(P,)`` intercepts and ``(P, 2)`` pairs of a fitted linear
    one-vs-one SVM, signed so that ``X @ W.T + b > 0`` votes for class ``j`` of pair
    ``(i, j)`` (for 2 classes: the binary decision function); ``None`` for other models."""
    if type(base) is PrimalLinearSVC:
        return (np.asarray(base.coef_, dtype=np.float64),
                np.asarray(base.intercept_, dtype=np.float64), np.asarray(base.pairs_))
    if type(base) is SVC and base.kernel == "linear" and base.decision_function_shape == "ovr":
        n_classes = len(base.classes_)
        coef = np.asarray(base.coef_, dtype=np.float64)
        intercept = np.asarray(base.intercept_, dtype=np.float64)
        pairs = np.array([(i, j) for i in range(n_classes) for j in range(i + 1, n_classes)],
                         dtype=np.intp)
        if n_classes == 2:
            # Binary: coef_/intercept_ are already flipped to give decision_function.
            return coef, intercept, pairs
        # libsvm's pair decision is positive for class i; decision_function negates it.
        return -coef, -intercept, pairs
    return None


def _calibrated_parts(member: Any) -> tuple[Any, list[Any], np.ndarray] | None:
    """Base SVM, sigmoid calibrators and classes of a fitted :class:`CalibratedSVM` whose
    probabilities :class:`LinearEnsembleScorer` reproduces; ``None`` otherwise."""
    if type(member) is not CalibratedSVM or not hasattr(member, "calibrated_"):
        return None
    calibrated = member.calibrated_
    if (type(calibrated) is not CalibratedClassifierCV or calibrated.method != "sigmoid"
            or len(calibrated.calibrated_classifiers_) != 1):
        return None
    inner = calibrated.calibrated_classifiers_[0]
    classes = np.asarray(inner.classes)
    if (inner.method != "sigmoid"
            or not all(type(c) is _SigmoidCalibration for c in inner.calibrators)
            or not np.array_equal(np.asarray(inner.estimator.classes_), classes)
            or len(inner.calibrators) != (1 if len(classes) == 2 else len(classes))):
        return None
    return inner.estimator, list(inner.calibrators), classes


class LinearEnsembleScorer:
    """Class probabilities of an ensemble of linear calibrated SVMs, with a few array ops.

    Reproduces, for every member, ``CalibratedSVM.predict_proba`` — scikit-learn 1.9's
    ``CalibratedClassifierCV(method='sigmoid', ensemble=False)`` over a linear one-vs-one SVM
    (:class:`PrimalLinearSVC` or ``SVC(kernel='linear')``) — without its per-call validation
    and per-member overhead: all members' parameters are extracted once, so scoring ``N``
    rows is one small matrix product per member (the member's own), then, for all members
    at once, the one-vs-one votes of libsvm's ``'ovr'`` shape, the Platt
    sigmoids ``1 / (1 + exp(a s + b))`` and scikit-learn's normalisation (binary:
    ``p_0 = 1 - p_1``; multiclass: divide by the row sum, uniform where it is 0; its clipping
    of values in ``(1, 1 + 1e-5]`` to 1 never applies to these). The operations are those of
    scikit-learn and of :class:`PrimalLinearSVC`, so for it the probabilities are bit for bit
    the members'; for ``SVC`` the decision values round differently at the 1e-15 level
    (libsvm sums kernel terms over the support vectors, here its ``coef_`` is used).

    Build with :meth:`from_members`, which returns ``None`` when some member is of another
    kind; callers then use the members' own ``predict_proba``.
    """

    def __init__(self, groups: list[_LinearMembers], n_members: int, n_classes: int,
                 n_features: int) -> None:
        self.groups = groups
        self.n_members = n_members
        self.n_classes = n_classes
        self.n_features = n_features

    @classmethod
    def from_members(cls, members: Sequence[Any],
                     classes: np.ndarray) -> LinearEnsembleScorer | None:
        """Stack fitted members; ``classes`` ``(C,)`` sorted, the columns of the output.

        Members whose classes are a subset of ``classes`` (a member that never saw a class)
        put 0 in the missing columns, as :class:`~laneintent.models.ensemble.
        MultiClassBalancingEnsemble` does. ``None`` when a member is not a fitted
        :class:`CalibratedSVM` over a linear SVM with sigmoid calibration.
        """
        classes = np.asarray(classes)
        layouts: dict[tuple[int, ...], list[tuple[int, np.ndarray, np.ndarray, np.ndarray,
                                                  np.ndarray, np.ndarray]]] = {}
        n_features = None
        for index, member in enumerate(members):
            parts = _calibrated_parts(member)
            if parts is None:
                return None
            base, calibrators, member_classes = parts
            decision = _linear_decision(base)
            if decision is None:
                return None
            weights, intercepts, pairs = decision
            if n_features is None:
                n_features = weights.shape[1]
            columns = np.searchsorted(classes, member_classes)
            if (weights.shape[1] != n_features or np.any(columns >= len(classes))
                    or not np.array_equal(classes[columns], member_classes)):
                return None
            slopes = np.array([float(c.a_) for c in calibrators])
            offsets = np.array([float(c.b_) for c in calibrators])
            layouts.setdefault(tuple(columns.tolist()), []).append(
                (index, weights, intercepts, pairs, slopes, offsets))
        if n_features is None:  # no members
            return None
        groups = []
        for columns, entries in layouts.items():
            n_member_classes = len(columns)
            groups.append(_LinearMembers(
                members=np.array([e[0] for e in entries], dtype=np.intp),
                weights=tuple(e[1] for e in entries),
                intercepts=tuple(e[2] for e in entries),
                slopes=np.stack([e[4] for e in entries]),
                offsets=np.stack([e[5] for e in entries]),
                pairs=entries[0][3],
                n_member_classes=n_member_classes,
                # Binary: the one calibrated score is that of class 1, p_0 = 1 - p_1.
                score_columns=(np.array([1]) if n_member_classes == 2
                               else np.arange(n_member_classes)),
                ensemble_columns=np.array(columns, dtype=np.intp),
            ))
        return cls(groups, len(members), len(classes), int(n_features))

    def predict_proba_members(self, X: np.ndarray, n_members: int | None = None) -> np.ndarray:
        """``(k, N, C)`` probabilities of the first ``k = n_members`` members (all: ``None``).

        ``X`` ``(N, d)`` numeric, not validated beyond its shape (callers validate).
        """
        k = self.n_members if n_members is None else n_members
        if not isinstance(k, (int, np.integer)) or not 1 <= k <= self.n_members:
            raise ValueError(f"n_members must be an integer in [1, {self.n_members}], "
                             f"got {n_members!r}")
        k = int(k)
        X = np.asarray(X, dtype=np.float64)
        if X.ndim != 2 or X.shape[1] != self.n_features:
            raise ValueError(f"expected X of shape (N, {self.n_features}), got {X.shape}")
        out = np.zeros((k, X.shape[0], self.n_classes))
        for group in self.groups:
            g = int(np.searchsorted(group.members, k))  # members of this group among the k
            if g == 0:
                continue
            # One product per member, as the member computes it (PrimalLinearSVC's
            # decision_function): the same BLAS call, so the same rounding, for any N.
            decisions = np.stack([X @ weights.T + intercepts for weights, intercepts
                                  in zip(group.weights[:g], group.intercepts[:g],
                                         strict=True)], axis=1)
            if group.n_member_classes == 2:
                scores = decisions
            else:
                scores = _ovo_votes_stacked(decisions, group.pairs, group.n_member_classes)
            # _SigmoidCalibration.predict: expit(-(a * T + b)), column by column.
            calibrated = scipy.special.expit(-(group.slopes[:g] * scores + group.offsets[:g]))
            proba = np.zeros((X.shape[0], g, group.n_member_classes))
            proba[:, :, group.score_columns] = calibrated
            if group.n_member_classes == 2:
                proba[:, :, 0] = 1.0 - proba[:, :, 1]
            else:
                denominator = np.sum(proba, axis=2)[:, :, np.newaxis]
                uniform = np.full_like(proba, 1 / group.n_member_classes)
                proba = np.divide(proba, denominator, out=uniform, where=denominator != 0)
            # scikit-learn then sets values in (1, 1 + 1e-5] to 1; none occur here: sigmoids
            # and 1 - p_1 lie in [0, 1], and p / (sum of non-negatives including p) <= 1.
            placed = np.zeros((g, X.shape[0], self.n_classes))
            placed[:, :, group.ensemble_columns] = proba.transpose(1, 0, 2)
            out[group.members[:g]] = placed
        return out

    def predict_proba(self, X: np.ndarray, n_members: int | None = None) -> np.ndarray:
        """``(N, C)`` soft vote: the mean over the first ``n_members`` members.

        Summed member after member, as :meth:`~laneintent.models.ensemble.
        MultiClassBalancingEnsemble.predict_proba` does, so the rounding is the same.
        """
        members = self.predict_proba_members(X, n_members)
        total = np.zeros(members.shape[1:])
        for proba in members:
            total += proba
        return total / len(members)


def _ovo_votes_stacked(decisions: np.ndarray, pairs: np.ndarray, n_classes: int) -> np.ndarray:
    """:func:`_ovo_votes` of several members at once: ``(N, g, P)`` → ``(N, g, n_classes)``.

    The same operations in the same order per element, so the values are identical.
    """
    votes = np.zeros((*decisions.shape[:2], n_classes))
    confidence = np.zeros_like(votes)
    for k, (i, j) in enumerate(pairs):
        positive = decisions[:, :, k] > 0
        votes[:, :, j] += positive
        votes[:, :, i] += ~positive
        confidence[:, :, j] += decisions[:, :, k]
        confidence[:, :, i] -= decisions[:, :, k]
    return votes + confidence / (3.0 * (np.abs(confidence) + 1.0))
