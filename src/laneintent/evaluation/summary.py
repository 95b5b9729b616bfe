"""Evaluate an ensemble's member probabilities: everything ``metrics/evaluate.json`` holds.

The evaluate and generalize stages both call :func:`evaluate_members`; they differ only in
which windows they pass.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from laneintent.config import EvaluateConfig
from laneintent.data.labels import CLASS_NAMES
from laneintent.evaluation.events import event_bootstrap, event_outcomes, event_summary
from laneintent.evaluation.metrics import (
    adopted_counts,
    adopted_from_counts,
    adopted_metrics,
    bootstrap_interval,
    brier_score,
    confusion,
    detection_curve,
    earliest_detection_s,
    expected_calibration_error,
    multiclass_from_confusion,
    reliability,
)

if TYPE_CHECKING:
    from laneintent.data.windows.io import WindowSet


def ensemble_proba(member_proba: np.ndarray, n_members: int | None = None) -> np.ndarray:
    """Soft vote of the first ``n_members`` members: ``(B, N, C)`` → ``(N, C)``."""
    return member_proba[:n_members].mean(axis=0)


def classification_summary(y_true: np.ndarray, proba: np.ndarray, ttlc: np.ndarray,
                           settings: EvaluateConfig) -> dict[str, object]:
    """Multiclass and adopted measures of one probability matrix ``(N, C)``."""
    y_pred = proba.argmax(axis=1)
    matrix = confusion(y_true, y_pred)
    return {
        "multiclass": multiclass_from_confusion(matrix),
        "adopted": adopted_metrics(y_true, y_pred, ttlc, settings.critical_ttlc_s),
        "confusion": matrix.astype(int).tolist(),
    }


def bootstrap_summary(y_true: np.ndarray, proba: np.ndarray, ttlc: np.ndarray,
                      groups: np.ndarray, settings: EvaluateConfig,
                      seed: int) -> dict[str, dict[str, float]]:
    """95 % (``bootstrap_level``) intervals of accuracy and adopted F1, resampling vehicles."""
    y_pred = proba.argmax(axis=1)
    correct = y_pred == y_true

    def accuracy(weights: np.ndarray) -> float:
        return float(np.sum(weights * correct) / np.sum(weights))

    def adopted_f1(weights: np.ndarray) -> float:
        counts = adopted_counts(y_true, y_pred, ttlc, settings.critical_ttlc_s, weights)
        return adopted_from_counts(counts)["f1"]

    common = {"n_resamples": settings.bootstrap_resamples, "level": settings.bootstrap_level}
    return {
        "accuracy": bootstrap_interval(accuracy, groups, seed=seed, **common),
        "adopted_f1": bootstrap_interval(adopted_f1, groups, seed=seed + 1, **common),
    }


def evaluate_members(
    y_true: np.ndarray,
    member_proba: np.ndarray,
    ttlc: np.ndarray,
    groups: np.ndarray,
    settings: EvaluateConfig,
    seed: int,
) -> dict[str, object]:
    """All measures of an ensemble on one test set.

    Parameters
    ----------
    y_true
        ``(N,)`` label codes (0 LCL, 1 LK, 2 LCR).
    member_proba
        ``(B, N, 3)`` class probabilities of each of the ``B`` members.
    ttlc
        ``(N,)`` time to lane change in seconds (LK: 6 s).
    groups
        ``(N,)`` vehicle keys; bootstrap resamples whole vehicles.
    settings
        Measure settings.
    seed
        Chooses the "one random member" of the calibration and detection comparisons and seeds
        the bootstrap.
    """
    y_true = np.asarray(y_true, dtype=np.int64)
    n_members = member_proba.shape[0]
    rng = np.random.default_rng(seed)
    one_member = int(rng.integers(n_members))
    full = ensemble_proba(member_proba)
    single = member_proba[one_member]

    by_members = []
    for k in range(1, n_members + 1):
        summary = classification_summary(y_true, ensemble_proba(member_proba, k), ttlc, settings)
        by_members.append({"n_members": k, "multiclass": summary["multiclass"],
                           "adopted": summary["adopted"]})

    curves = {}
    for name, proba in (("member", single), ("ensemble", full)):
        curve = detection_curve(y_true, proba, ttlc, settings.ttlc_bin_s, settings.horizon_s)
        curves[name] = {**curve, "earliest_detection_s": earliest_detection_s(curve)}

    summary = classification_summary(y_true, full, ttlc, settings)
    return {
        "n_members": n_members,
        "n_windows": int(len(y_true)),
        "class_counts": {name: int(np.sum(y_true == code))
                         for code, name in enumerate(CLASS_NAMES)},
        **summary,
        "by_members": by_members,
        "calibration": {
            "ensemble": {
                "ece": expected_calibration_error(y_true, full, settings.calibration_bins),
                "brier": brier_score(y_true, full),
                "reliability": reliability(y_true, full, settings.calibration_bins),
            },
            "member": {
                "index": one_member,
                "ece": expected_calibration_error(y_true, single, settings.calibration_bins),
                "brier": brier_score(y_true, single),
                "reliability": reliability(y_true, single, settings.calibration_bins),
            },
        },
        "detection": {"member_index": one_member, **curves},
        "bootstrap": bootstrap_summary(y_true, full, ttlc, groups, settings, seed),
    }


def lane_change_event_measures(windows: WindowSet, y_pred: np.ndarray,
                               settings: EvaluateConfig, thresholds_s: tuple[float, ...],
                               seed: int) -> dict[str, object]:
    """:func:`~laneintent.evaluation.events.event_summary` with bootstrap intervals over
    vehicles."""
    outcomes = event_outcomes(windows.event_keys(), windows.vehicles, windows.labels, y_pred,
                              windows.ttlc)
    return {
        **event_summary(outcomes, thresholds_s),
        "bootstrap": event_bootstrap(outcomes, thresholds_s,
                                     n_resamples=settings.bootstrap_resamples,
                                     level=settings.bootstrap_level, seed=seed + 3),
    }
