"""Multiclass Balancing Ensemble (MCBE): undersampling + bagging for μ ≥ 1 minority classes.

Paper §III-D, Algorithm 1 (Westny, Frisk, Olofsson, ITSC 2021), a multiclass generalisation of
EasyEnsemble (Liu, Wu, Zhou 2009).
"""

from __future__ import annotations

import dataclasses
import numbers
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np
from joblib import Parallel, delayed
from sklearn.base import BaseEstimator, ClassifierMixin, _fit_context, clone
from sklearn.utils import check_random_state
from sklearn.utils._param_validation import HasMethods, Interval
from sklearn.utils.multiclass import check_classification_targets
from sklearn.utils.validation import check_is_fitted, validate_data

from laneintent.data.schema import N_STATIC_FEATURES
from laneintent.data.split import mean_minority_count
from laneintent.models.linear_scorer import LinearEnsembleScorer
from laneintent.models.prior import parse_prior, prior_corrected
from laneintent.progress import Progress

if TYPE_CHECKING:
    from laneintent.config import AETrainConfig, MCBEConfig
    from laneintent.models.batched import BatchedPipelineScorer

_MAX_SEED = np.iinfo(np.int32).max


def balanced_bag_size(class_counts: Sequence[int]) -> int:
    """Majority samples per bag, ``⌈(1/μ) Σ_j n_j+⌉`` over the μ minority classes.

    The majority class is the largest (the first in ``class_counts`` order on a tie); every
    other class is a minority class. Exact integer ceiling
    (:func:`laneintent.data.split.mean_minority_count`, the rule of the balanced LK count too).
    """
    counts = np.asarray(class_counts, dtype=np.int64)
    if counts.ndim != 1 or len(counts) < 2 or np.any(counts < 1):
        raise ValueError(f"need counts >= 1 of at least 2 classes, got {counts.tolist()}")
    majority = int(np.argmax(counts))
    return mean_minority_count(np.delete(counts, majority).tolist())


def random_state_params(estimator: BaseEstimator) -> dict[str, Any]:
    """Every ``random_state`` parameter of ``estimator`` (nested ones too) with its value, in
    sorted name order: the parameters a member's seeds go to."""
    params = estimator.get_params(deep=True)
    return {key: params[key] for key in sorted(params)
            if key == "random_state" or key.endswith("__random_state")}


def _set_random_states(estimator: BaseEstimator, rng: np.random.RandomState) -> None:
    """Give every ``random_state`` parameter (nested ones too) its own seed from ``rng``.

    Sorted parameter names make the assignment independent of dict order.
    """
    seeds = {key: int(rng.randint(_MAX_SEED)) for key in random_state_params(estimator)}
    if seeds:
        estimator.set_params(**seeds)


def _fit_member(estimator: BaseEstimator, X: Any, y: np.ndarray, bag: np.ndarray) -> Any:
    return estimator.fit(X[bag], y[bag])


def _default_estimator() -> BaseEstimator:
    from laneintent.models.svm import make_svm

    return make_svm("linear_primal")


class MultiClassBalancingEnsemble(ClassifierMixin, BaseEstimator):
    """Multiclass Balancing Ensemble: soft-voting bag of classifiers on balanced bags.

    Algorithm 1 of Westny, Frisk and Olofsson, "Vehicle Behavior Prediction and Generalization
    Using Imbalanced Learning Techniques", ITSC 2021 (§III-D). With one majority class (the
    largest) and μ ≥ 1 minority classes of sizes ``n_j+``, every base learner ``M_i``,
    ``i = 1 … β``, is trained on all minority samples together with a fresh random subset of
    the majority class of size ``⌈(1/μ) Σ_j n_j+⌉`` (drawn without replacement within a bag,
    independently across bags). The ensemble predicts the mean of the members' class
    probabilities (soft voting). For two classes this is EasyEnsemble's balanced
    undersampling (Liu, Wu and Zhou, 2009), here with a single learner per bag.

    Parameters
    ----------
    estimator : estimator object, default=None
        The base learner, cloned for every bag; it needs ``predict_proba``. ``None`` uses
        :func:`laneintent.models.svm.make_svm` ``('linear_primal')``, a linear SVM with calibrated
        probabilities. For the paper's per-learner autoencoder pass
        ``Pipeline([("encoder", SequenceEncoder(...)), ("svm", make_svm(...))])``.
    n_estimators : int, default=10
        Number of base learners β (the paper: 1 … 20).
    random_state : int, RandomState instance or None, default=None
        Draws one seed per member, in member order: ``rng.randint(2**31 - 1)`` of
        ``rng = sklearn.utils.check_random_state(random_state)``. Member ``i``'s seed seeds
        ``member_rng = numpy.random.RandomState(seed_i)``, which draws its majority subset,
        ``member_rng.choice(majority_rows, n_majority_per_bag_, replace=False)`` over the
        majority class's row indices in increasing order, and then one seed
        ``member_rng.randint(2**31 - 1)`` for each ``random_state`` parameter of its base
        learner (nested ones too, e.g. ``svm__random_state``) in sorted parameter-name order.
        The bag is the sorted union of all minority rows and that subset. Member ``i`` is
        therefore the same for every ``n_estimators > i``.
    n_jobs : int, default=None
        Members trained in parallel by joblib (``None`` = 1, ``-1`` = all cores).
    verbose : int, default=0
        joblib verbosity.

    Attributes
    ----------
    estimator_ : estimator object
        The (unfitted) base learner the members are cloned from.
    estimators_ : list of estimators
        The fitted members, in bag order.
    bags_ : list of ndarray of shape (n_bag_samples,)
        Training-sample indices of every member's bag, sorted.
    member_seeds_ : ndarray of shape (n_estimators,)
        The seed each member was built from.
    classes_ : ndarray of shape (n_classes,)
        Class labels, sorted; the columns of ``predict_proba``.
    n_classes_ : int
    class_counts_ : ndarray of shape (n_classes,)
        Training samples per class.
    majority_class_ : object
        The label of the largest class.
    n_majority_per_bag_ : int
        ``⌈(1/μ) Σ_j n_j+⌉``.
    training_prior_ : ndarray of shape (n_classes,)
        The class shares of every bag (the prior the members learnt), derived from
        ``class_counts_`` and ``n_majority_per_bag_``: nothing new is stored, so archives of
        any version have it.
    data_prior_ : ndarray of shape (n_classes,)
        The class shares of the whole training set, ``class_counts_ / class_counts_.sum()``.
    n_features_in_ : int
    feature_names_in_ : ndarray of shape (n_features_in_,)
        Only when ``X`` has string column names.

    See Also
    --------
    imblearn.ensemble.EasyEnsembleClassifier : The binary, boosted ancestor.

    Examples
    --------
    >>> from sklearn.datasets import make_classification
    >>> from sklearn.linear_model import LogisticRegression
    >>> X, y = make_classification(300, weights=[0.1, 0.8, 0.1], n_classes=3,
    ...                            n_informative=4, random_state=0)
    >>> mcbe = MultiClassBalancingEnsemble(LogisticRegression(), n_estimators=5,
    ...                                    random_state=0).fit(X, y)
    >>> n_minority = mcbe.class_counts_.sum() - mcbe.class_counts_.max()
    >>> {len(bag) for bag in mcbe.bags_} == {n_minority + mcbe.n_majority_per_bag_}
    True
    >>> mcbe.predict_proba(X[:2], n_members=3).shape
    (2, 3)
    """

    _parameter_constraints: ClassVar[dict[str, list[Any]]] = {
        "estimator": [HasMethods(["fit", "predict_proba"]), None],
        "n_estimators": [Interval(numbers.Integral, 1, None, closed="left")],
        "random_state": ["random_state"],
        "n_jobs": [None, numbers.Integral],
        "verbose": ["verbose"],
    }

    def __init__(
        self,
        estimator: BaseEstimator | None = None,
        n_estimators: int = 10,
        *,
        random_state: int | np.random.RandomState | None = None,
        n_jobs: int | None = None,
        verbose: int = 0,
    ) -> None:
        self.estimator = estimator
        self.n_estimators = n_estimators
        self.random_state = random_state
        self.n_jobs = n_jobs
        self.verbose = verbose

    # The base learner's own parameters are validated by its fit, as in scikit-learn's
    # meta-estimators (BaggingClassifier), hence no skipping of nested validation.
    @_fit_context(prefer_skip_nested_validation=False)
    def fit(self, X: Any, y: Any, *, progress: bool = False) -> MultiClassBalancingEnsemble:
        """Train ``n_estimators`` members on balanced bags (Algorithm 1).

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features)
            Dense numeric features (float32 stays float32).
        y : array-like of shape (n_samples,)
            Class labels, at least two classes.
        progress : bool, default=False
            Report the members as they finish (stderr, :class:`laneintent.progress.Progress`).
        """
        X, y = validate_data(self, X, y)
        check_classification_targets(y)
        self.classes_, y_index = np.unique(y, return_inverse=True)
        self.n_classes_ = len(self.classes_)
        if self.n_classes_ < 2:
            raise ValueError(
                f"{type(self).__name__} needs at least 2 classes in y to balance; "
                f"got 1 class ({self.classes_[0]!r})"
            )
        self.class_counts_ = np.bincount(y_index)
        majority = int(np.argmax(self.class_counts_))
        self.majority_class_ = self.classes_[majority]
        self.n_majority_per_bag_ = balanced_bag_size(self.class_counts_)

        self.estimator_ = (
            _default_estimator() if self.estimator is None else clone(self.estimator)
        )
        self.member_seeds_, draws = self._draw_bags(y_index)
        self.bags_ = []
        jobs = []
        for bag, member_rng in draws:
            self.bags_.append(bag)
            member = clone(self.estimator_)
            _set_random_states(member, member_rng)
            jobs.append(delayed(_fit_member)(member, X, y, bag))
        # A generator (in member order, each as soon as it is fitted): progress follows them.
        fitted = Parallel(n_jobs=self.n_jobs, verbose=self.verbose, return_as="generator")(jobs)
        with Progress("MCBE members", total=len(jobs), unit="members",
                      disable=not progress) as bar:
            self.estimators_ = []
            for member in fitted:
                self.estimators_.append(member)
                bar.update()
        return self

    def _draw_bags(
        self, y_index: np.ndarray
    ) -> tuple[np.ndarray, list[tuple[np.ndarray, np.random.RandomState]]]:
        """Member seeds and, per member, its bag and its random state after the draw.

        ``y_index``: class positions ``(n_samples,)``. The one place bags are drawn, for
        :meth:`fit` and :meth:`planned_bags`.
        """
        counts = np.bincount(y_index)
        majority = int(np.argmax(counts))
        n_majority = balanced_bag_size(counts)
        minority_index = np.flatnonzero(y_index != majority)
        majority_index = np.flatnonzero(y_index == majority)
        rng = check_random_state(self.random_state)
        # One draw per member, sequentially: member i depends only on the first i+1 draws.
        seeds = np.array(
            [rng.randint(_MAX_SEED) for _ in range(self.n_estimators)], dtype=np.int64
        )
        draws = []
        for seed in seeds:
            member_rng = np.random.RandomState(int(seed))
            chosen = member_rng.choice(majority_index, n_majority, replace=False)
            draws.append((np.sort(np.concatenate([minority_index, chosen])), member_rng))
        return seeds, draws

    @property
    def training_prior_(self) -> np.ndarray:
        """Class shares of every bag: all minority rows, ``n_majority_per_bag_`` majority ones.

        Every bag holds the same counts by construction (:meth:`_draw_bags`), so they follow
        from the fitted ``class_counts_`` and ``n_majority_per_bag_`` alone.
        """
        check_is_fitted(self)
        counts = np.asarray(self.class_counts_, dtype=np.float64).copy()
        counts[int(np.argmax(self.class_counts_))] = self.n_majority_per_bag_
        return counts / counts.sum()

    @property
    def data_prior_(self) -> np.ndarray:
        """Class shares of the whole training set the ensemble was fitted on."""
        check_is_fitted(self)
        counts = np.asarray(self.class_counts_, dtype=np.float64)
        return counts / counts.sum()

    def deployment_prior(self, prior: str | Sequence[float] | None) -> np.ndarray | None:
        """The class shares ``prior`` names (:func:`laneintent.models.prior.parse_prior`):
        ``None`` for ``None`` / ``"balanced"`` (no correction), ``data_prior_`` for ``"data"``,
        else the given shares normalised."""
        check_is_fitted(self)
        if prior is None or (isinstance(prior, str) and prior == "balanced"):
            return None  # needs no class counts (an ensemble assembled from fitted members)
        return parse_prior(prior, data_prior=self.data_prior_)

    def correct(self, proba: np.ndarray, prior: str | Sequence[float] | None) -> np.ndarray:
        """Soft-vote probabilities ``proba`` re-weighted from :attr:`training_prior_` to the
        deployment ``prior`` (:meth:`deployment_prior`); ``proba`` itself when balanced."""
        target = self.deployment_prior(prior)
        if target is None:
            return proba
        return prior_corrected(proba, self.training_prior_, target)

    def planned_bags(self, y: Any) -> list[np.ndarray]:
        """The bags :meth:`fit` draws for the labels ``y``, without fitting anything.

        Equal to ``bags_`` after ``fit(X, y)`` for any ``X`` when ``random_state`` is an int
        (``None`` or a ``RandomState`` draws anew each call). Lets a caller compute costly
        features only for the rows some member will see: no other row of ``X`` is read by
        ``fit``.

        Parameters
        ----------
        y : array-like of shape (n_samples,)

        Returns
        -------
        list of ndarray
            ``n_estimators`` sorted row positions into ``y``.
        """
        y = np.asarray(y)
        check_classification_targets(y)
        classes, y_index = np.unique(y, return_inverse=True)
        if len(classes) < 2:
            raise ValueError(f"{type(self).__name__} needs at least 2 classes in y to balance; "
                             f"got {len(classes)}")
        return [bag for bag, _ in self._draw_bags(y_index)[1]]

    def used_members(self, n_members: int | None = None) -> list[Any]:
        """The first ``n_members`` fitted members (all when ``None``), in fitting order.

        Raises
        ------
        ValueError
            If ``n_members`` is not an integer in ``[1, n_estimators]``.
        """
        check_is_fitted(self)
        return self.estimators_[:self._n_members(n_members)]

    def _n_members(self, n_members: int | None) -> int:
        total = len(self.estimators_)
        if n_members is None:
            return total
        if not isinstance(n_members, numbers.Integral) or not 1 <= n_members <= total:
            raise ValueError(f"n_members must be an integer in [1, {total}], got {n_members!r}")
        return int(n_members)

    def _member_proba(self, member: Any, X: Any) -> np.ndarray:
        proba = np.asarray(member.predict_proba(X), dtype=np.float64)
        member_classes = np.asarray(member.classes_)
        if np.array_equal(member_classes, self.classes_):
            return proba
        # A member that dropped a class: its columns go to their places, the rest get 0.
        aligned = np.zeros((proba.shape[0], self.n_classes_))
        aligned[:, np.searchsorted(self.classes_, member_classes)] = proba
        return aligned

    def linear_scorer(self, n_members: int | None = None) -> LinearEnsembleScorer | None:
        """The first ``n_members`` members as one
        :class:`~laneintent.models.linear_scorer.LinearEnsembleScorer`.

        ``None`` unless every one of them is a linear calibrated SVM
        (:class:`~laneintent.models.svm.CalibratedSVM`); its probabilities equal the members' own.
        Build it once to score many small batches fast (e.g. :class:`~laneintent.predictor.
        Predictor`); it does not follow later changes of the members.
        """
        check_is_fitted(self)
        return LinearEnsembleScorer.from_members(self.used_members(n_members), self.classes_)

    def batched_scorer(self, n_members: int | None = None) -> BatchedPipelineScorer | None:
        """The first ``n_members`` per-learner members as one
        :class:`~laneintent.models.batched.BatchedPipelineScorer`: all their encoders in one
        batched pass, all their SVMs in one stacked product.

        ``None`` unless every one of them is ``Pipeline([SequenceEncoder, CalibratedSVM])``
        (linear SVM) of one architecture; its probabilities equal the pipelines' own to float32
        rounding. Like :meth:`linear_scorer`, a snapshot of the members.
        """
        check_is_fitted(self)
        members = self.used_members(n_members)
        from sklearn.pipeline import Pipeline

        if type(members[0]) is not Pipeline:  # torch only for the per-learner placement
            return None
        from laneintent.models.batched import BatchedPipelineScorer

        return BatchedPipelineScorer.from_members(members, self.classes_)

    def _fast_members(self, X: np.ndarray, k: int) -> np.ndarray | None:
        """``(k, N, C)`` from a stacked scorer of the members, ``None`` when none applies."""
        scorer = self.linear_scorer(k)
        if scorer is not None:
            return scorer.predict_proba_members(X)
        batched = self.batched_scorer(k)
        if batched is not None:
            return batched.predict_proba_members(X)
        return None

    def predict_proba_members(self, X: Any, n_members: int | None = None) -> np.ndarray:
        """Class probabilities of each of the first ``n_members`` members.

        Linear calibrated SVM members are scored stacked (:meth:`linear_scorer`), per-learner
        pipelines in one batched pass (:meth:`batched_scorer`), other members one by one.

        Returns
        -------
        ndarray of shape (n_members, n_samples, n_classes)
        """
        check_is_fitted(self)
        X = validate_data(self, X, reset=False)
        k = self._n_members(n_members)
        fast = self._fast_members(X, k)
        if fast is not None:
            return fast
        return np.stack([self._member_proba(m, X) for m in self.estimators_[:k]])

    def predict_proba(self, X: Any, n_members: int | None = None, *,
                      prior: str | Sequence[float] | None = None) -> np.ndarray:
        """Soft vote: the mean class probabilities of the first ``n_members`` members.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features)
        n_members : int, default=None
            Score the ensemble of the first ``n_members`` members (all when ``None``),
            identical to an ensemble fitted with ``n_estimators=n_members`` and the same
            ``random_state``, without retraining.
        prior : {None, "balanced", "data"} or sequence of float, default=None
            Deployment class shares: the soft vote is re-weighted from the bags' prior
            (:attr:`training_prior_`) to this one by Bayes' rule (:meth:`correct`).
            ``None`` / ``"balanced"``: unchanged (the prior the paper's balanced test sets
            are scored under); ``"data"``: the training set's class shares.

        Returns
        -------
        ndarray of shape (n_samples, n_classes)
            Columns in ``classes_`` order.
        """
        check_is_fitted(self)
        self.deployment_prior(prior)  # a bad prior fails before any scoring
        return self.correct(self._soft_vote(X, n_members), prior)

    def _soft_vote(self, X: Any, n_members: int | None) -> np.ndarray:
        X = validate_data(self, X, reset=False)
        k = self._n_members(n_members)
        scorer = self.linear_scorer(k)
        if scorer is not None:
            return scorer.predict_proba(X)
        batched = self.batched_scorer(k)
        if batched is not None:
            return batched.soft_vote(batched.predict_proba_members(X))
        total = np.zeros((X.shape[0], self.n_classes_))
        for member in self.estimators_[:k]:
            total += self._member_proba(member, X)
        return total / k

    def predict(self, X: Any, n_members: int | None = None, *,
                prior: str | Sequence[float] | None = None) -> np.ndarray:
        """The class of highest (``prior``-corrected) soft-vote probability, ``(n_samples,)``."""
        proba = self.predict_proba(X, n_members=n_members, prior=prior)
        return self.classes_[np.argmax(proba, axis=1)]


def make_mcbe(
    config: MCBEConfig,
    autoencoder: AETrainConfig | None = None,
    *,
    random_state: int | None = None,
    warm_start: str | None = None,
) -> MultiClassBalancingEnsemble:
    """The ensemble of a ``train_mcbe`` configuration, unfitted.

    ``shared`` placement: members are SVMs; fit on ``SequenceEncoder.transform`` output
    (``(N, E + S)``). ``per_learner``: members are ``Pipeline([encoder, svm])`` with an
    autoencoder from ``autoencoder`` (the ``train_ae`` section, required) and
    ``n_static = 7`` or 0 after ``config.static_features``; fit on
    :func:`~laneintent.models.encoder.flatten_windows` rows. With ``config.per_learner.warm_start``
    each member's autoencoder fine-tunes the checkpoint ``warm_start`` (required then) for
    ``config.per_learner.epochs`` epochs on at most ``config.per_learner.max_windows`` windows
    of its bag.
    """
    from laneintent.models.svm import make_svm

    svm = make_svm(
        config.svm.kind, C=config.svm.C, calibration_cv=config.svm.calibration_cv
    )
    estimator: BaseEstimator = svm
    if config.encoder_placement == "per_learner":
        if autoencoder is None:
            raise ValueError("per_learner placement needs the autoencoder configuration")
        from sklearn.pipeline import Pipeline

        from laneintent.models.encoder import SequenceEncoder

        options = config.per_learner
        training = autoencoder.training
        if options.warm_start:
            if warm_start is None:
                raise ValueError("per_learner.warm_start needs the shared autoencoder's "
                                 "checkpoint (warm_start=...)")
            training = dataclasses.replace(training, epochs=options.epochs)
        encoder = SequenceEncoder(
            autoencoder.model,
            training,
            n_static=N_STATIC_FEATURES if config.static_features else 0,
            initial_checkpoint=str(warm_start) if options.warm_start else None,
            max_windows=options.max_windows,
        )
        estimator = Pipeline([("encoder", encoder), ("svm", svm)])
    return MultiClassBalancingEnsemble(
        estimator,
        config.n_estimators,
        random_state=random_state,
        n_jobs=config.n_jobs,
    )
