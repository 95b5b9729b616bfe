"""Imbalance comparators: what each learner trains on, and the comparison on one test set."""

from __future__ import annotations

import numpy as np
import pytest
from imblearn.under_sampling import RandomUnderSampler

from laneintent.config import EvaluateConfig, ImbalanceConfig, SVMConfig
from laneintent.data.labels import LCL, LCR, LK
from laneintent.experiments.ae_svm import balanced_test_set
from laneintent.experiments.imbalance import (
    REFERENCE,
    balanced_test_and_removed,
    comparator_proba,
    lk_to_mean_minority,
    make_comparators,
    run_imbalance,
    training_composition,
)
from laneintent.models.ensemble import balanced_bag_size
from tests.experiments.test_protocol import synthetic_windows, tiny_config

COUNTS = {LCL: 60, LK: 400, LCR: 30}
MEMBERS = (2, 3)


def blobs(seed: int = 0, spread: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Imbalanced 3-class Gaussian blobs in 5 dimensions, classes overlapping."""
    rng = np.random.default_rng(seed)
    centres = {LCL: [-1.0, 0, 0, 0, 0], LK: [0.0, 0, 0, 0, 0], LCR: [1.0, 0, 0, 0, 0]}
    X = np.concatenate([rng.normal(centres[c], spread, size=(n, 5)) for c, n in COUNTS.items()])
    y = np.concatenate([np.full(n, c) for c, n in COUNTS.items()])
    order = rng.permutation(len(y))
    return X[order].astype(np.float32), y[order]


@pytest.fixture(scope="module")
def fitted() -> tuple[dict[str, tuple[object, int | None]], np.ndarray, np.ndarray]:
    X, y = blobs()
    comparators = make_comparators(SVMConfig(calibration_cv=3),
                                   ImbalanceConfig(members=MEMBERS, smote_neighbours=3), seed=0)
    done: dict[int, object] = {}
    out = {}
    for comparator in comparators:
        if id(comparator.estimator) not in done:
            done[id(comparator.estimator)] = comparator.estimator.fit(X, y)
        out[comparator.name] = (comparator.estimator, comparator.n_members)
    return out, X, y


def composition(fitted, name: str) -> dict:
    estimators, _, y = fitted
    estimator, n_members = estimators[name]
    return training_composition(estimator, y, n_members)


def test_comparators_in_table_order(fitted) -> None:
    names = list(fitted[0])
    assert names == ["no balancing", REFERENCE, "class-weighted SVM", "SMOTE",
                     "EasyEnsemble (2)", "EasyEnsemble (3)", "BalancedBagging (2)",
                     "BalancedBagging (3)", "MCBE (2)", "MCBE (3)"]


def test_no_balancing_and_class_weights_train_on_everything(fitted) -> None:
    everything = {"LCL": 60, "LK": 400, "LCR": 30}
    for name in ("no balancing", "class-weighted SVM"):
        c = composition(fitted, name)
        assert c["per_learner"] == [everything] and c["distinct"] == everything
        assert c["lk_share_used"] == 1.0
    weights = composition(fitted, "class-weighted SVM")["class_weight"]
    assert weights == pytest.approx({"LCL": 490 / 180, "LK": 490 / 1200, "LCR": 490 / 90})
    assert "class_weight" not in composition(fitted, "no balancing")


def test_random_undersampling_is_one_mcbe_bag(fitted) -> None:
    bag = {"LCL": 60, "LK": balanced_bag_size([60, 400, 30]), "LCR": 30}
    assert bag["LK"] == 45
    c = composition(fitted, REFERENCE)
    assert c["per_learner"] == [bag]
    assert c["lk_share_used"] == pytest.approx(45 / 400)
    # The sampler's own resampled y agrees.
    _, X, y = fitted
    _, y_resampled = RandomUnderSampler(sampling_strategy=lk_to_mean_minority,
                                        random_state=0).fit_resample(X, y)
    assert np.bincount(y_resampled).tolist() == [60, 45, 30]


def test_smote_synthesises_lc_windows_up_to_the_lk_count(fitted) -> None:
    c = composition(fitted, "SMOTE")
    assert c["per_learner"] == [{"LCL": 400, "LK": 400, "LCR": 400}]
    assert c["distinct"] == {"LCL": 60, "LK": 400, "LCR": 30}


@pytest.mark.parametrize("k", MEMBERS)
def test_imblearn_ensembles_undersample_every_class_to_the_smallest(fitted, k: int) -> None:
    easy = composition(fitted, f"EasyEnsemble ({k})")
    assert easy["learners"] == k
    assert easy["per_learner"] == [{"LCL": 30, "LK": 30, "LCR": 30}] * k
    assert 30 < easy["distinct"]["LK"] <= 30 * k
    bagging = composition(fitted, f"BalancedBagging ({k})")
    assert bagging["learners"] == k
    # Each bag is a bootstrap sample of everything, then undersampled to its smallest class.
    estimator, _ = fitted[0][f"BalancedBagging ({k})"]
    y = fitted[2]
    for counts, drawn in zip(bagging["per_learner"], estimator.estimators_samples_,
                             strict=True):
        assert len(drawn) == len(y)
        smallest = int(np.bincount(y[drawn], minlength=3).min())
        assert counts == {"LCL": smallest, "LK": smallest, "LCR": smallest}


@pytest.mark.parametrize("k", MEMBERS)
def test_mcbe_keeps_every_lc_window_and_spreads_lk_over_bags(fitted, k: int) -> None:
    c = composition(fitted, f"MCBE ({k})")
    assert c["per_learner"] == [{"LCL": 60, "LK": 45, "LCR": 30}] * k
    estimator, _ = fitted[0][f"MCBE ({k})"]
    y = fitted[2]
    union = np.unique(np.concatenate(estimator.bags_[:k]))
    assert c["distinct"]["LK"] == int(np.sum(y[union] == LK)) > 45
    assert c["lk_share_used"] == pytest.approx(c["distinct"]["LK"] / 400)


def test_probabilities_have_one_column_per_label(fitted) -> None:
    estimators, X, _ = fitted
    for name, (estimator, n_members) in estimators.items():
        proba = comparator_proba(estimator, X[:7], n_members)
        assert proba.shape == (7, 3), name
        np.testing.assert_allclose(proba.sum(axis=1), 1.0, err_msg=name)
    mcbe, _ = estimators["MCBE (3)"]
    np.testing.assert_allclose(comparator_proba(mcbe, X[:7], 2),
                               mcbe.predict_proba(X[:7], n_members=2))


def test_class_weights_raise_minority_recall(fitted) -> None:
    estimators, _, _ = fitted
    X, y = blobs(seed=1)  # fresh windows of the same distribution

    def recall(name: str, code: int) -> float:
        estimator, n = estimators[name]
        predicted = comparator_proba(estimator, X, n).argmax(axis=1)
        return float(np.mean(predicted[y == code] == code))

    for code in (LCL, LCR):
        assert recall("class-weighted SVM", code) > recall("no balancing", code) + 0.2
        assert recall(REFERENCE, code) > recall("no balancing", code) + 0.2


def test_the_test_set_is_the_evaluate_stage_s() -> None:
    _, test = synthetic_windows()
    kept, removed = balanced_test_and_removed(test, seed=7)
    np.testing.assert_array_equal(kept.sequences, balanced_test_set(test, 7, "evaluate").sequences)
    assert len(kept) + len(removed) == len(test) and (removed.labels == LK).all()
    # LK windows were drawn, and another stream draws others: equality above is no accident.
    assert len(removed) > 0
    other = balanced_test_set(test, 7, "generalize-i80")
    assert len(other) == len(kept) and not np.array_equal(other.sequences, kept.sequences)
    assert not np.array_equal(balanced_test_and_removed(test, seed=8)[0].sequences,
                              kept.sequences)


def test_run_imbalance_compares_all_methods_on_one_test_set() -> None:
    train, test = synthetic_windows()
    result = run_imbalance(train, test, tiny_config(), EvaluateConfig(bootstrap_resamples=10),
                           seed=0)
    assert result["method_order"] == list(result["methods"])
    assert result["test"] == {"LCL": 80, "LK": 60, "LCR": 40}  # all LC, LK to their mean
    assert result["removed_test_lk"] == 90 - 60
    assert result["train"] == train.class_counts()
    assert result["encoder"]["training_windows"] == 300
    for name, values in result["methods"].items():
        assert sum(values["multiclass"]["support"].values()) == 180, name
        ci = values["bootstrap"]["adopted_f1"]
        assert ci["low"] <= ci["high"]
        assert 0.0 <= values["lk_recall_removed"] <= 1.0
    reference = result["methods"][REFERENCE]
    assert reference["delta_vs_reference"] == {"accuracy": 0.0, "adopted_f1": 0.0}
    mcbe = result["methods"]["MCBE (3)"]
    assert mcbe["delta_vs_reference"]["accuracy"] == pytest.approx(
        mcbe["multiclass"]["accuracy"] - reference["multiclass"]["accuracy"])
    assert mcbe["training_set"]["learners"] == 3
