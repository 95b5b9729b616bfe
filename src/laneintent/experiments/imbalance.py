"""Imbalance comparators: how much of MCBE's gain comes from using all LK windows (beyond paper).

The paper's MCBE (§III-D, Algorithm 1) spreads the whole majority class over its base learners.
To tell that apart from balancing as such, every comparator here gets the same input — one
autoencoder encoding of all training windows (dense LC windows, every LK window, both sites),
with the static one-hot features appended (AE-SVM★, by default) — the same SVM
(:func:`laneintent.models.svm.make_svm`), and the same balanced test set (LK discarded at random to
the
mean LC class count, as the authors'); only the handling of the class imbalance differs:

``no balancing``
    One SVM on the imbalanced training set as it comes.
``random undersampling``
    One SVM on all LC windows and a random LK subset of the mean LC class count — exactly one
    MCBE bag (imbalanced-learn ``RandomUnderSampler``); the paper's single-learner AE-SVM.
``class-weighted SVM``
    One SVM on everything, each class's errors weighted by ``n / (3 n_class)``
    (``class_weight='balanced'``).
``SMOTE``
    One SVM after imbalanced-learn's SMOTE has synthesised LC windows up to the LK count.
``EasyEnsemble (k)``, ``BalancedBagging (k)``
    imbalanced-learn's ensembles with the same SVM as the estimator of each bag (no AdaBoost):
    their default ``sampling_strategy='auto'`` undersamples *every* class to the smallest one
    (LCR), and BalancedBagging bootstraps each bag before undersampling it.
``MCBE (k)``
    :class:`~laneintent.models.ensemble.MultiClassBalancingEnsemble`, scored with its first ``k``
    members.

For each: multiclass precision/recall per class and accuracy, the adopted measures, 95 %
bootstrap intervals of accuracy and adopted F1 resampling test vehicles
(:func:`laneintent.evaluation.summary.bootstrap_summary`), the recall on the LK test windows
discarded
to balance the test set, and what each learner was trained on — per-learner class counts and
the distinct real training windows all learners together saw (``lk_share_used``: the share of
the LK training windows that reached any learner), which is the quantity the question is about.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from imblearn.ensemble import BalancedBaggingClassifier, EasyEnsembleClassifier
from imblearn.over_sampling import SMOTE
from imblearn.pipeline import Pipeline
from imblearn.under_sampling import RandomUnderSampler
from sklearn.utils.class_weight import compute_class_weight

from laneintent.config import BaselinesConfig, EvaluateConfig, ImbalanceConfig, SVMConfig
from laneintent.data.labels import CLASS_NAMES, LK, N_CLASSES
from laneintent.data.split import balanced_lk_count, rng_for, seeded_balance
from laneintent.data.windows.io import WindowSet
from laneintent.evaluation.summary import bootstrap_summary, classification_summary
from laneintent.experiments.protocol import aligned_proba, derive_seed
from laneintent.models.encoder import SequenceEncoder, flatten_windows
from laneintent.models.ensemble import MultiClassBalancingEnsemble
from laneintent.models.svm import make_svm
from laneintent.models.training import fit_autoencoder

REFERENCE = "random undersampling"
"""The comparator every other one is measured against (``delta_vs_reference``)."""

Log = Callable[[str], None]


def lk_to_mean_minority(y: np.ndarray) -> dict[int, int]:
    """``RandomUnderSampler`` strategy of one MCBE bag: LK down to the mean LC class count."""
    return {LK: balanced_lk_count(y)}


@dataclass
class Comparator:
    """One way of handling the imbalance: a display name, an unfitted estimator, and — for
    ensembles scored with a prefix of their members — how many members count.

    Comparators with the same ``estimator`` object (MCBE at several member counts) are fitted
    once.
    """

    name: str
    estimator: Any
    n_members: int | None = None


def make_comparators(svm: SVMConfig, config: ImbalanceConfig, seed: int) -> list[Comparator]:
    """The comparators of the module docstring, in table order, unfitted.

    Every random choice (samplers, bags, SVM calibration folds) is seeded from ``seed``.
    """

    def base(purpose: str, **options: Any) -> Any:
        return make_svm(svm.kind, C=svm.C, calibration_cv=svm.calibration_cv,
                        random_state=derive_seed(seed, "svm", purpose), **options)

    def sampler_seed(purpose: str) -> int:
        return derive_seed(seed, "sampler", purpose)

    comparators = [
        Comparator("no balancing", base("none")),
        Comparator(REFERENCE, Pipeline([
            ("sampler", RandomUnderSampler(sampling_strategy=lk_to_mean_minority,
                                           random_state=sampler_seed("rus"))),
            ("svm", base("rus"))])),
        Comparator("class-weighted SVM", base("weighted", class_weight="balanced")),
        Comparator("SMOTE", Pipeline([
            ("sampler", SMOTE(k_neighbors=config.smote_neighbours,
                              random_state=sampler_seed("smote"))),
            ("svm", base("smote"))])),
    ]
    for k in config.members:
        comparators.append(Comparator(f"EasyEnsemble ({k})", EasyEnsembleClassifier(
            n_estimators=k, estimator=base("easy"), n_jobs=config.n_jobs,
            random_state=sampler_seed("easy"))))
    for k in config.members:
        comparators.append(Comparator(f"BalancedBagging ({k})", BalancedBaggingClassifier(
            estimator=base("bagging"), n_estimators=k, n_jobs=config.n_jobs,
            random_state=sampler_seed("bagging"))))
    mcbe = MultiClassBalancingEnsemble(base("mcbe"), n_estimators=max(config.members),
                                       n_jobs=config.n_jobs, random_state=sampler_seed("mcbe"))
    comparators += [Comparator(f"MCBE ({k})", mcbe, k) for k in config.members]
    return comparators


def _counts(labels: np.ndarray) -> dict[str, int]:
    counts = np.bincount(np.asarray(labels, dtype=np.int64), minlength=N_CLASSES)
    return {name: int(counts[code]) for code, name in enumerate(CLASS_NAMES)}


def training_composition(estimator: Any, y: np.ndarray,
                         n_members: int | None = None) -> dict[str, object]:
    """What a fitted comparator's learners were trained on.

    Returns ``per_learner`` (class counts of each learner's training set, synthetic SMOTE
    windows and bootstrap repeats included), ``distinct`` (distinct real training windows that
    reached any learner, per class) and ``lk_share_used`` (``distinct LK / all LK`` of ``y``);
    a class-weighted SVM adds its ``class_weight`` per class.
    """
    y = np.asarray(y, dtype=np.int64)
    bags: list[np.ndarray] | None = None
    extra: dict[str, object] = {}
    if isinstance(estimator, MultiClassBalancingEnsemble):
        bags = list(estimator.bags_[:n_members])
    elif isinstance(estimator, (EasyEnsembleClassifier, BalancedBaggingClassifier)):
        bags = [np.asarray(drawn)[member.steps[0][1].sample_indices_]
                for member, drawn in zip(estimator.estimators_[:n_members],
                                         estimator.estimators_samples_[:n_members],
                                         strict=True)]
    elif isinstance(estimator, Pipeline):
        sampler = estimator.steps[0][1]
        if hasattr(sampler, "sample_indices_"):
            bags = [np.asarray(sampler.sample_indices_)]
        else:  # an over-sampler: every real window plus the synthesised ones
            generated = np.zeros(N_CLASSES, dtype=np.int64)
            for code, n in sampler.sampling_strategy_.items():
                generated[int(code)] = n
            total = np.bincount(y, minlength=N_CLASSES) + generated
            per_learner = [{name: int(total[c]) for c, name in enumerate(CLASS_NAMES)}]
            distinct = _counts(y)
    else:
        bags = [np.arange(len(y))]
        weight = getattr(estimator, "class_weight", None)
        if weight is not None:
            classes = np.unique(y)
            values = compute_class_weight(weight, classes=classes, y=y)
            extra["class_weight"] = {CLASS_NAMES[c]: float(v) for c, v in zip(classes, values,
                                                                              strict=True)}
    if bags is not None:
        per_learner = [_counts(y[bag]) for bag in bags]
        distinct = _counts(y[np.unique(np.concatenate(bags))])
    n_lk = int(np.sum(y == LK))
    return {"learners": len(per_learner), "per_learner": per_learner, "distinct": distinct,
            "lk_share_used": distinct["LK"] / n_lk if n_lk else 0.0, **extra}


def comparator_proba(estimator: Any, X: np.ndarray, n_members: int | None) -> np.ndarray:
    """``(N, 3)`` class probabilities of a fitted comparator (MCBE: its first ``n_members``)."""
    if n_members is None:
        return aligned_proba(estimator, X)
    return aligned_proba(estimator, X, n_members=n_members)


def fit_encoder(train: WindowSet, config: BaselinesConfig, seed: int, *,
                progress: bool = False) -> SequenceEncoder:
    """The comparators' one autoencoder, on ``imbalance.encoder_windows`` random training
    windows (all when 0), passing the static features through if ``static_features``."""
    n = config.imbalance.encoder_windows
    subset = np.arange(len(train))
    if 0 < n < len(train):
        subset = np.sort(rng_for(seed, "imbalance", "encoder").choice(len(train), n,
                                                                       replace=False))
    model, scaler, history = fit_autoencoder(
        train.sequences[subset], config.encoder, config.encoder_training,
        derive_seed(seed, "imbalance", "autoencoder"), groups=train.vehicles[subset],
        progress=progress)
    n_static = train.static.shape[1] if config.imbalance.static_features else 0
    return SequenceEncoder.from_autoencoder(model, scaler, n_static=n_static,
                                            training=config.encoder_training, history=history)


def encode(encoder: SequenceEncoder, windows: WindowSet) -> np.ndarray:
    """Classifier input ``(N, E [+ 7])`` of ``windows``."""
    if len(windows) == 0:
        return np.zeros((0, encoder.autoencoder_config_.embedding + encoder.n_static),
                        dtype=np.float32)
    static = windows.static if encoder.n_static else None
    return encoder.transform(flatten_windows(windows.sequences, static))


def balanced_test_and_removed(test_windows: WindowSet, seed: int) -> tuple[WindowSet, WindowSet]:
    """The ``evaluate`` stage's balanced test set, and the LK windows it leaves out.

    :func:`laneintent.data.split.seeded_balance` with purpose ``"evaluate"``, the call behind
    :func:`laneintent.experiments.ae_svm.balanced_test_set` in the ``evaluate`` stage, so the
    comparators are scored on the windows of ``metrics/evaluate.json``.
    """
    kept, removed = seeded_balance(test_windows.labels, seed, "evaluate")
    return test_windows.take(kept), test_windows.take(removed)


def run_imbalance(train_windows: WindowSet, test_windows: WindowSet, config: BaselinesConfig,
                  measures: EvaluateConfig, seed: int, *, progress: bool = False,
                  log: Log | None = None) -> dict[str, object]:
    """Every comparator on the same encoding and test set: what ``metrics/imbalance.json`` holds.

    ``train_windows``: all training windows of all sites (imbalanced, as ``preprocess`` left
    them); ``test_windows``: all test windows, balanced here as the ``evaluate`` stage does
    (LK discarded at random to the mean LC class count, with its random stream, so the test
    set is that of ``metrics/evaluate.json``; the discarded ones give ``lk_recall_removed``).
    ``measures``: the critical TTLC and the bootstrap settings (the ``evaluate`` section).
    """
    test, removed_test = balanced_test_and_removed(test_windows, seed)
    started = time.perf_counter()
    encoder = fit_encoder(train_windows, config, seed, progress=progress)
    x_train, x_test = encode(encoder, train_windows), encode(encoder, test)
    x_removed = encode(encoder, removed_test)
    y_train = train_windows.labels
    history = encoder.history_
    encoder_report = {
        "embedding": config.encoder.embedding,
        "static_features": config.imbalance.static_features,
        "training_windows": min(len(train_windows), config.imbalance.encoder_windows or
                                len(train_windows)),
        "epochs": len(history.train_loss) if history is not None else 0,
        "fit_s": round(time.perf_counter() - started, 2),
    }
    if log is not None:
        log(f"imbalance: encoder fitted and {len(x_train) + len(x_test) + len(x_removed)} "
            f"windows encoded in {encoder_report['fit_s']} s")
    score_seed = derive_seed(seed, "imbalance", "bootstrap")
    fitted: dict[int, tuple[Any, float]] = {}
    methods: dict[str, dict[str, object]] = {}
    for comparator in make_comparators(config.svm, config.imbalance, seed):
        key = id(comparator.estimator)
        if key not in fitted:
            started = time.perf_counter()
            comparator.estimator.fit(x_train, y_train)
            fitted[key] = (comparator.estimator, time.perf_counter() - started)
        estimator, fit_s = fitted[key]
        proba = comparator_proba(estimator, x_test, comparator.n_members)
        proba_removed = comparator_proba(estimator, x_removed, comparator.n_members)
        summary = classification_summary(test.labels, proba, test.ttlc, measures)
        methods[comparator.name] = {
            **summary,
            "bootstrap": bootstrap_summary(test.labels, proba, test.ttlc, test.vehicles,
                                           measures, score_seed),
            "lk_recall_removed": (float(np.mean(proba_removed.argmax(axis=1) == LK))
                                  if len(proba_removed) else 0.0),
            "training_set": training_composition(estimator, y_train, comparator.n_members),
            "fit_s": round(fit_s, 2),
        }
        if log is not None:
            m = methods[comparator.name]
            log(f"imbalance: {comparator.name}: accuracy {m['multiclass']['accuracy']:.3f}, "
                f"adopted F1 {m['adopted']['f1']:.3f} ({m['fit_s']} s)")
    reference = methods[REFERENCE]
    for values in methods.values():
        values["delta_vs_reference"] = {
            "accuracy": values["multiclass"]["accuracy"] - reference["multiclass"]["accuracy"],
            "adopted_f1": values["adopted"]["f1"] - reference["adopted"]["f1"],
        }
    return {
        "encoder": encoder_report,
        "train": _counts(y_train),
        "test": test.class_counts(),
        "removed_test_lk": len(removed_test),
        "reference": REFERENCE,
        "method_order": list(methods),
        "methods": methods,
    }
