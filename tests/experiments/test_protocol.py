"""The paper's undersampling protocol: sparse LC windows, LK balancing, removed LK aside."""

from __future__ import annotations

import math

import numpy as np
import pytest

from laneintent.config import (
    AutoencoderConfig,
    BaselinesConfig,
    EvaluateConfig,
    ImbalanceConfig,
    MLPHeadConfig,
    SocialPoolingCNNConfig,
    SocialPoolingLSTMConfig,
    SVMConfig,
    TrainingConfig,
    VanillaCNNConfig,
)
from laneintent.data.labels import LCL, LCR, LK
from laneintent.data.windows.io import WindowSet
from laneintent.errors import DataError
from laneintent.evaluation.metrics import adopted_metrics
from laneintent.experiments.protocol import (
    fit_network,
    join_protocol_parts,
    run_protocol,
    score_model,
    sparse_lc_mask,
    undersample,
    undersample_split,
)


def synthetic_windows(n_lcl: int = 6, n_lcr: int = 4, n_lk: int = 12, lk_per_vehicle: int = 30,
                      *, seed: int = 0, site: str = "us101") -> tuple[WindowSet, WindowSet]:
    """Train and test windows shaped like ``preprocess`` output, with a learnable signal.

    Every LC vehicle contributes its 40 windows of TTLC 0.1 ... 4.0 s, every LK vehicle
    ``lk_per_vehicle`` LK windows (TTLC 6 s). Vehicles ``0, 4, 8, ...`` of each kind are test
    vehicles. The lateral velocity ``v_y`` leans left before an LCL and right before an LCR.
    """
    rng = np.random.default_rng(seed)
    parts: dict[bool, list[tuple]] = {False: [], True: []}
    vehicle_id = 0
    for code, n_vehicles in ((LCL, n_lcl), (LCR, n_lcr), (LK, n_lk)):
        for k in range(n_vehicles):
            vehicle_id += 1
            n = 40 if code != LK else lk_per_vehicle
            ttlc = np.round(np.arange(1, 41) / 10, 1) if code != LK else np.full(n, 6.0)
            seq = rng.normal(size=(n, 20, 36)).astype(np.float32)
            seq[:, :, :4] += 2.0 * (code - 1)  # y, d_y, v_y, v_x lean to the side
            static = np.zeros((n, 7), np.float32)
            static[:, [1, 4, 6]] = 1.0
            key = f"{site}/rec/{vehicle_id}"
            parts[k % 4 == 0].append((seq, static, np.full(n, code, np.int64),
                                      ttlc.astype(np.float64), np.full(n, key), np.full(n, site)))

    def join(items: list[tuple]) -> WindowSet:
        return WindowSet(*(np.concatenate([item[i] for item in items]) for i in range(6)))

    return join(parts[False]), join(parts[True])


def tiny_config(**changes: object) -> BaselinesConfig:
    """Sizes that train in a fraction of a second."""
    head = MLPHeadConfig(hidden=(8,), batch_norm=(True,), dropout=(0.0,))
    training = TrainingConfig(epochs=2, batch_size=64, device="cpu", patience=1)
    config = BaselinesConfig(
        vcnn=VanillaCNNConfig(head=head),
        sp_lstm=SocialPoolingLSTMConfig(tv_hidden=4, sv_hidden=2, social=4, head=head),
        sp_cnn=SocialPoolingCNNConfig(channels=2, tv_hidden=4, sv_hidden=2, social=4,
                                      head=head),
        training=training,
        encoder=AutoencoderConfig(embedding=4),
        encoder_training=TrainingConfig(epochs=5, batch_size=32, learning_rate=1e-2,
                                        device="cpu", patience=2),
        svm=SVMConfig(calibration_cv=2),
        imbalance=ImbalanceConfig(encoder_windows=300, members=(2, 3), smote_neighbours=2),
    )
    return BaselinesConfig(**{**config.__dict__, **changes})


# ---------------------------------------------------------------------------------------------
# data selection


def test_sparse_lc_keeps_every_stride_th_window_from_the_change_back() -> None:
    ttlc = np.round(np.arange(1, 41) / 10, 1).astype(np.float32)  # float32 as stored
    labels = np.full(40, LCL)
    kept = sparse_lc_mask(labels, ttlc, 5)
    np.testing.assert_allclose(ttlc[kept], [0.1, 0.6, 1.1, 1.6, 2.1, 2.6, 3.1, 3.6])
    assert sparse_lc_mask(labels, ttlc, 1).all()
    assert sparse_lc_mask(np.full(3, LK), np.full(3, 6.0), 7).all()  # LK always kept
    with pytest.raises(ValueError):
        sparse_lc_mask(labels, ttlc, 0)


def test_undersample_split_counts_exactly() -> None:
    # Two LCL events and one LCR event of 40 windows each, 200 LK windows.
    ttlc = np.concatenate([np.round(np.arange(1, 41) / 10, 1)] * 3 + [np.full(200, 6.0)])
    labels = np.array([LCL] * 80 + [LCR] * 40 + [LK] * 200)
    kept, removed = undersample_split(labels, ttlc, 5, np.random.default_rng(0))
    # 8 of 40 windows per event survive the stride: 16 LCL, 8 LCR -> 12 LK.
    assert np.bincount(labels[kept], minlength=3).tolist() == [16, 12, 8]
    assert len(removed) == 188 and (labels[removed] == LK).all()
    assert np.intersect1d(kept, removed).size == 0
    dropped = np.setdiff1d(np.arange(len(labels)), np.concatenate([kept, removed]))
    assert len(dropped) == 96 and (labels[dropped] != LK).all()


def test_undersample_balances_both_splits_and_keeps_removed_lk() -> None:
    train, test = synthetic_windows()
    sets = undersample(train, test, 5, seed=0)
    # Train: 4 LCL, 3 LCR vehicles (x 8 sparse windows), 9 LK vehicles x 30 windows.
    assert sets.train.class_counts() == {"LCL": 32, "LK": 28, "LCR": 24}
    assert sets.test.class_counts() == {"LCL": 16, "LK": math.ceil((16 + 8) / 2), "LCR": 8}
    assert len(sets.removed_train) == 9 * 30 - 28
    assert len(sets.removed_test) == 3 * 30 - 12
    assert (sets.removed_train.labels == LK).all() and (sets.removed_test.labels == LK).all()
    # Removed windows are other windows than the kept ones (each window's features differ).
    for kept, removed in ((sets.train, sets.removed_train), (sets.test, sets.removed_test)):
        kept_rows = {row.tobytes() for row in kept.sequences[kept.labels == LK]}
        assert not any(row.tobytes() in kept_rows for row in removed.sequences)
    # The test vehicles stay test vehicles.
    assert set(sets.test.vehicles) | set(sets.removed_test.vehicles) <= set(test.vehicles)
    assert not set(sets.train.vehicles) & set(sets.test.vehicles)
    summary = sets.summary()
    assert summary["removed_lk"] == {"train": 242, "test": 78}
    assert summary["sparse_lc_dropped"] == {"train": 7 * 32, "test": 3 * 32}
    again = undersample(train, test, 5, seed=0)
    np.testing.assert_array_equal(again.train.sequences, sets.train.sequences)


# ---------------------------------------------------------------------------------------------
# models and scores


def test_fit_network_is_seeded_and_returns_probabilities() -> None:
    from laneintent.models.baselines import VanillaCNN

    train, test = synthetic_windows(n_lk=4)
    config = tiny_config()

    def fit(seed: int):
        return fit_network(lambda: VanillaCNN(config.vcnn), train.sequences, train.labels,
                           train.vehicles, config.training, seed)

    proba = fit(0).predict_proba(test.sequences)
    assert proba.shape == (len(test), 3)
    np.testing.assert_allclose(proba.sum(axis=1), 1.0)
    np.testing.assert_array_equal(proba, fit(0).predict_proba(test.sequences))
    assert not np.array_equal(proba, fit(1).predict_proba(test.sequences))
    assert fit(0).predict_proba(test.sequences[:0]).shape == (0, 3)


def test_score_model_lk_recall_on_the_removed_windows() -> None:
    _, test = synthetic_windows(n_lcl=4, n_lcr=4, n_lk=4)
    rng = np.random.default_rng(0)
    proba = rng.dirichlet(np.ones(3), size=len(test))
    one_hot = np.eye(3)
    removed = {"train": one_hot[[LK, LK, LK, LCL]], "test": one_hot[[LK, LCR]]}
    scores = score_model(proba, test, removed, EvaluateConfig(bootstrap_resamples=20), seed=0)
    assert scores["lk_recall"] == pytest.approx(4 / 6)
    assert scores["lk_recall_by_split"] == {"train": 0.75, "test": 0.5}
    expected = adopted_metrics(test.labels, proba.argmax(axis=1), test.ttlc)
    for key in ("precision", "recall", "f1", "accuracy"):
        assert scores[key] == pytest.approx(expected[key])
    interval = scores["bootstrap"]["adopted_f1"]
    assert interval["low"] <= interval["high"] and interval["n_resamples"] == 20


def test_run_protocol_trains_and_scores_all_five_models() -> None:
    train, test = synthetic_windows()
    result = run_protocol(train, test, tiny_config(), EvaluateConfig(bootstrap_resamples=10),
                          seed=0)
    assert list(result["models"]) == ["V-CNN", "SP-LSTM", "SP-CNN", "AE-SVM", "AE-SVM*"]
    assert result["protocol"]["train"] == {"LCL": 32, "LK": 28, "LCR": 24}
    for scores in result["models"].values():
        for key in ("precision", "recall", "f1", "accuracy", "lk_recall"):
            assert 0.0 <= scores[key] <= 1.0
        assert sum(map(sum, scores["confusion"])) == 16 + 12 + 8
    # The v_y signal is strong: the SVMs on top of the encoder find it.
    assert result["models"]["AE-SVM"]["accuracy"] > 0.5


def test_protocol_parts_run_apart_join_to_the_whole_protocol() -> None:
    train, test = synthetic_windows()
    measures = EvaluateConfig(bootstrap_resamples=10)
    whole = run_protocol(train, test, tiny_config(), measures, seed=3)
    # The stage's order of parts: AE-SVMs first in their own process, networks in another.
    parts = [run_protocol(train, test, tiny_config(), measures, seed=3, parts=(part,))
             for part in ("ae_svms", "networks")]
    assert list(parts[0]["models"]) == ["AE-SVM", "AE-SVM*"]
    assert list(parts[1]["models"]) == ["V-CNN", "SP-LSTM", "SP-CNN"]
    joined = join_protocol_parts(parts)
    assert list(joined["models"]) == list(whole["models"])

    def without_times(report: dict) -> dict:
        return {name: {k: v for k, v in scores.items() if k != "fit_s"}
                for name, scores in report["models"].items()}

    assert without_times(joined) == without_times(whole)
    assert joined["protocol"] == whole["protocol"]
    other = {**parts[1], "protocol": {**parts[1]["protocol"], "train": {"LCL": 1}}}
    with pytest.raises(ValueError, match="different training or test sets"):
        join_protocol_parts([parts[0], other])
    with pytest.raises(ValueError, match="protocol parts"):
        run_protocol(train, test, tiny_config(), measures, seed=3, parts=("svm",))


def test_run_protocol_needs_both_kinds_of_windows() -> None:
    train, test = synthetic_windows()
    only_lk = train.take(np.flatnonzero(train.labels == LK))
    with pytest.raises(DataError, match="balanced train set needs LK and LC windows"):
        run_protocol(only_lk, test, tiny_config(), EvaluateConfig(), seed=0)
