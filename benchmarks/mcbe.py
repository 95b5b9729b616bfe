"""Fit time and accuracy of the two MCBE SVM backends on the same bags -> metrics/bench_mcbe.json.

Both ensembles get the same bags (same ``random_state``; checked) of a hard synthetic 3-class
problem shaped like the classifier input of AE-SVM★: 64 continuous features (an encoding of
E = 64) + 7 static one-hot features (vehicle class, left/right lane exists), LK the majority
class (70 %), LCL and LCR 15 % each, overlapping classes with 5 % label noise. Accuracy is
measured on a held-out balanced test set (as the paper's).

``svc_linear`` is the authors' libsvm ``SVC(kernel='linear')`` with Platt probabilities from
5-fold CV (``CalibratedClassifierCV(..., ensemble=False)``, the scikit-learn 1.9 replacement of
``probability=True``); ``linear_primal`` is the fast backend (one-vs-one squared-hinge linear
SVMs solved by primal Newton, same calibration). BLAS is limited to one thread for both, as
libsvm is single-threaded: the speedup compares algorithms, not thread counts. The fast fit is
the median of ``--repeats`` runs; the (slow) libsvm fit runs once.

Keys: ``svc_linear_fit_s``, ``fast_fit_s`` (whole ensemble), ``speedup_vs_svc_linear``,
``accuracy_delta`` (fast - svc_linear), plus the accuracies, the setting and the target
(>= 100x faster within 0.01 accuracy).

Usage::

    python benchmarks/mcbe.py                       # ~2 minutes on 2 cores
    python benchmarks/mcbe.py --samples 8000 --members 1
"""

from __future__ import annotations

import os
import platform
import statistics
import time
from pathlib import Path

import numpy as np
import sklearn
import typer
from sklearn.datasets import make_classification
from threadpoolctl import threadpool_limits

from laneintent.artifacts import write_json
from laneintent.data.labels import CLASS_NAMES, LCL, LCR, LK
from laneintent.models.ensemble import MultiClassBalancingEnsemble
from laneintent.models.svm import make_svm

ROOT = Path(__file__).resolve().parents[1]
app = typer.Typer(add_completion=False, help=__doc__)

TARGET_SPEEDUP = 100.0
TARGET_ACCURACY_DELTA = 0.01


def hard_three_class(n_samples: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """``(n, 71)`` float32 features (64 continuous + 7 one-hot) and labels LCL/LK/LCR.

    The continuous part is ``make_classification`` with 12 informative and 8 redundant
    features, 2 clusters per class, class separation 0.7 and 5 % flipped labels; the static
    part correlates with the label as on a highway: a lane change to the left is rare without
    a left lane, one to the right without a right lane.
    """
    rng = np.random.default_rng(seed)
    continuous, y = make_classification(
        n_samples=n_samples, n_features=64, n_informative=12, n_redundant=8, n_classes=3,
        n_clusters_per_class=2, class_sep=0.7, flip_y=0.05, weights=[0.15, 0.70, 0.15],
        random_state=seed,
    )
    # make_classification's class 1 is the 70 % one: exactly LK's code.
    assert (LCL, LK, LCR) == (0, 1, 2)
    vehicle_class = rng.choice(3, size=n_samples, p=[0.02, 0.90, 0.08])
    left_exists = rng.random(n_samples) < np.where(y == LCL, 0.98, 0.75)
    right_exists = rng.random(n_samples) < np.where(y == LCR, 0.98, 0.75)
    static = np.zeros((n_samples, 7), dtype=np.float32)
    rows = np.arange(n_samples)
    static[rows, vehicle_class] = 1.0
    static[rows, 3 + left_exists.astype(int)] = 1.0
    static[rows, 5 + right_exists.astype(int)] = 1.0
    return np.hstack([continuous.astype(np.float32), static]), y


def balanced_test_split(y: np.ndarray, per_class: int, seed: int
                        ) -> tuple[np.ndarray, np.ndarray]:
    """Indices ``(train, test)``: ``per_class`` random test samples of every class."""
    rng = np.random.default_rng(seed)
    test = np.sort(np.concatenate([
        rng.choice(np.flatnonzero(y == code), per_class, replace=False)
        for code in np.unique(y)
    ]))
    return np.setdiff1d(np.arange(len(y)), test), test


def _timed_fit(kind: str, X: np.ndarray, y: np.ndarray, members: int, seed: int
               ) -> tuple[MultiClassBalancingEnsemble, float]:
    ensemble = MultiClassBalancingEnsemble(make_svm(kind), n_estimators=members,
                                           random_state=seed)
    started = time.perf_counter()
    ensemble.fit(X, y)
    return ensemble, time.perf_counter() - started


@app.command()
def main(
    samples: int = typer.Option(12000, help="Samples generated (train + test)."),
    test_per_class: int = typer.Option(400, help="Balanced test samples per class."),
    members: int = typer.Option(2, help="Ensemble members (same bags for both backends)."),
    repeats: int = typer.Option(5, help="Runs of the fast fit (median reported)."),
    seed: int = typer.Option(0, help="Data, split and bag seed."),
    out: Path = typer.Option(ROOT / "metrics" / "bench_mcbe.json", help="Output JSON."),
) -> None:
    """Run the benchmark and write the JSON."""
    X, y = hard_three_class(samples, seed)
    train, test = balanced_test_split(y, test_per_class, seed)
    with threadpool_limits(1, user_api="blas"):
        fast_times = []
        for _ in range(repeats):
            fast, seconds = _timed_fit("linear_primal", X[train], y[train], members, seed)
            fast_times.append(seconds)
        svc, svc_seconds = _timed_fit("svc_linear", X[train], y[train], members, seed)
    for fast_bag, svc_bag in zip(fast.bags_, svc.bags_, strict=True):
        if not np.array_equal(fast_bag, svc_bag):
            raise RuntimeError("the two backends were not fitted on the same bags")
    fast_seconds = statistics.median(fast_times)
    fast_accuracy = float(np.mean(fast.predict(X[test]) == y[test]))
    svc_accuracy = float(np.mean(svc.predict(X[test]) == y[test]))
    speedup = svc_seconds / fast_seconds
    delta = fast_accuracy - svc_accuracy
    train_counts = np.bincount(y[train], minlength=3)
    result = {
        "svc_linear_fit_s": round(svc_seconds, 3),
        "fast_fit_s": round(fast_seconds, 4),
        "speedup_vs_svc_linear": round(speedup, 1),
        "accuracy_delta": round(delta, 4),
        "svc_linear_accuracy": round(svc_accuracy, 4),
        "fast_accuracy": round(fast_accuracy, 4),
        "fast_fit_s_runs": [round(t, 4) for t in fast_times],
        "mean_abs_probability_difference": round(float(np.mean(np.abs(
            fast.predict_proba(X[test]) - svc.predict_proba(X[test])))), 4),
        "meets_target": bool(speedup >= TARGET_SPEEDUP and abs(delta) <= TARGET_ACCURACY_DELTA),
        "target": {"speedup_at_least": TARGET_SPEEDUP,
                   "abs_accuracy_delta_at_most": TARGET_ACCURACY_DELTA},
        "setting": {
            "data": "hard synthetic 3-class: make_classification(64 features, 12 informative, "
                    "8 redundant, 2 clusters/class, class_sep 0.7, flip_y 0.05) + 7 one-hot "
                    "static features correlated with the label",
            "n_features": int(X.shape[1]),
            "train_class_counts": {CLASS_NAMES[k]: int(train_counts[k]) for k in range(3)},
            "test_per_class": test_per_class,
            "members": members,
            "bag_size": len(fast.bags_[0]),
            "fast_kind": "linear_primal",
            "svm_C": 1.0,
            "calibration": "sigmoid, 5-fold stratified CV, ensemble=False",
            "blas_threads": 1,
            "fast_timing": f"median of {repeats} runs",
            "svc_linear_timing": "one run",
            "seed": seed,
            "cpu_count": os.cpu_count(),
            "machine": platform.machine(),
            "python": platform.python_version(),
            "sklearn": sklearn.__version__,
        },
    }
    write_json(result, out)
    typer.echo(
        f"svc_linear {svc_seconds:.2f} s, linear_primal {fast_seconds:.3f} s "
        f"({speedup:.0f}x); accuracy {svc_accuracy:.4f} vs {fast_accuracy:.4f} "
        f"(delta {delta:+.4f}) -> {out}"
    )


if __name__ == "__main__":
    app()
