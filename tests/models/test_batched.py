"""The batched per-learner path equals the members' own pipelines, one after the other."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from sklearn.linear_model import LogisticRegression
from sklearn.pipeline import Pipeline
from sklearn.preprocessing import StandardScaler

from laneintent.config import AutoencoderConfig, TrainingConfig
from laneintent.models.autoencoder import LSTMAutoencoder
from laneintent.models.batched import BatchedPipelineScorer, StackedEncoders
from laneintent.models.encoder import SequenceEncoder, flatten_windows
from laneintent.models.ensemble import MultiClassBalancingEnsemble
from laneintent.models.linear_scorer import LinearEnsembleScorer
from laneintent.models.scaling import ZScoreScaler
from laneintent.models.svm import make_svm

# Float32 LSTMs: the fused nn.LSTM kernel and the batched recurrence sum in other orders. The
# tolerances hold on any x86-64 BLAS (differences seen here: ~1e-7 relative on encodings).
ENCODING_TOLERANCE = {"rtol": 1e-5, "atol": 1e-6}
PROBABILITY_TOLERANCE = {"rtol": 1e-6, "atol": 1e-7}
TRAINING = TrainingConfig(device="cpu")


def _encoder(config: AutoencoderConfig, seed: int, n_static: int = 0) -> SequenceEncoder:
    """A fitted encoder with random weights and its own z-score statistics."""
    torch.manual_seed(seed)
    model = LSTMAutoencoder(config)
    rng = np.random.default_rng(seed)
    scaler = ZScoreScaler(rng.normal(0, 1, config.n_features),
                          rng.uniform(0.5, 2.0, config.n_features))
    return SequenceEncoder.from_autoencoder(model, scaler, n_static=n_static, training=TRAINING)


def _windows(config: AutoencoderConfig, n: int, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).normal(0, 1.5, (n, config.seq_len, config.n_features)
                                              ).astype(np.float32)


@pytest.mark.parametrize("config", [
    AutoencoderConfig(n_features=5, seq_len=7, embedding=6),
    AutoencoderConfig(n_features=5, seq_len=7, embedding=6, layers=2, linear_bottleneck=False),
    AutoencoderConfig(n_features=4, seq_len=3, embedding=3, layers=3, dropout=0.3),
])
def test_stacked_encoders_equal_each_members_lstm(config: AutoencoderConfig) -> None:
    encoders = [_encoder(config, seed) for seed in range(4)]
    stacked = StackedEncoders.from_encoders(encoders)
    assert stacked is not None and stacked.n_members == 4
    windows = _windows(config, 50)
    got = stacked.encode(windows)
    assert got.shape == (4, 50, config.embedding) and got.dtype == np.float32
    for m, encoder in enumerate(encoders):
        np.testing.assert_allclose(got[m], encoder.transform(windows), **ENCODING_TOLERANCE)
    # The members differ: a path that used one member's weights or statistics for all fails.
    assert np.abs(got[0] - got[1]).max() > 1e-2
    # One window, and chunks smaller than the input, give the same encodings.
    np.testing.assert_allclose(stacked.encode(windows[:1]), got[:, :1], **ENCODING_TOLERANCE)


def test_stacked_encoders_chunk_large_inputs(monkeypatch: pytest.MonkeyPatch) -> None:
    import laneintent.models.batched as batched

    config = AutoencoderConfig(n_features=5, seq_len=7, embedding=6)
    stacked = StackedEncoders.from_encoders([_encoder(config, s) for s in range(2)])
    windows = _windows(config, 23)  # below STACKED_MAX_WINDOWS: the stacked recurrence
    whole = stacked.encode(windows)
    monkeypatch.setattr(batched, "_CHUNK_ROWS", 2 * 5)  # 5 windows a chunk
    np.testing.assert_allclose(stacked.encode(windows), whole, **ENCODING_TOLERANCE)


def test_large_batches_run_each_members_own_encoder(monkeypatch: pytest.MonkeyPatch) -> None:
    import laneintent.models.batched as batched

    config = AutoencoderConfig(n_features=5, seq_len=7, embedding=6)
    encoders = [_encoder(config, s) for s in range(3)]
    stacked = StackedEncoders.from_encoders(encoders)
    windows = _windows(config, batched.STACKED_MAX_WINDOWS + 1)
    big = stacked.encode(windows)
    for m, encoder in enumerate(encoders):  # the members' own values, bit for bit
        np.testing.assert_array_equal(big[m], encoder.transform(windows))
    # ... and the stacked recurrence agrees with them on the same windows.
    monkeypatch.setattr(batched, "STACKED_MAX_WINDOWS", len(windows))
    np.testing.assert_allclose(stacked.encode(windows), big, **ENCODING_TOLERANCE)


def test_stacked_encoders_decline_mixed_architectures_and_other_modules() -> None:
    small = AutoencoderConfig(n_features=5, seq_len=7, embedding=6)
    other = AutoencoderConfig(n_features=5, seq_len=7, embedding=8)
    assert StackedEncoders.from_encoders([_encoder(small, 0), _encoder(other, 1)]) is None
    assert StackedEncoders.from_encoders([]) is None
    assert StackedEncoders.from_encoders([_encoder(small, 0), object()]) is None
    assert StackedEncoders.from_encoders([SequenceEncoder(small)]) is None  # unfitted


def _pipelines(config: AutoencoderConfig, n_static: int, n_members: int = 3,
               ) -> tuple[list[Pipeline], np.ndarray, np.ndarray]:
    """Fitted per-learner members, each SVM on its own encoder's output of its own half."""
    windows = _windows(config, 240, seed=5)
    rng = np.random.default_rng(6)
    static = rng.integers(0, 2, (240, n_static)).astype(np.float32)
    rows = flatten_windows(windows, static if n_static else None)
    y = np.where(windows[:, -1, 0] > 0.8, 2, np.where(windows[:, -1, 0] < -0.8, 0, 1))
    members = []
    for seed in range(n_members):
        encoder = _encoder(config, 10 + seed, n_static)
        half = rng.choice(len(y), len(y) // 2, replace=False)
        svm = make_svm("linear_primal", C=0.5, calibration_cv=3, random_state=seed)
        svm.fit(encoder.transform(rows[half]), y[half])
        members.append(Pipeline([("encoder", encoder), ("svm", svm)]))
    return members, rows, y


@pytest.mark.parametrize("n_static", [0, 3])
def test_batched_scorer_equals_the_pipelines(n_static: int) -> None:
    config = AutoencoderConfig(n_features=5, seq_len=7, embedding=6)
    members, rows, y = _pipelines(config, n_static)
    scorer = BatchedPipelineScorer.from_members(members, np.unique(y))
    assert scorer is not None
    expected = np.stack([m.predict_proba(rows) for m in members])
    np.testing.assert_allclose(scorer.predict_proba_members(rows), expected,
                               **PROBABILITY_TOLERANCE)
    np.testing.assert_allclose(scorer.predict_proba_members(rows, 2), expected[:2],
                               **PROBABILITY_TOLERANCE)
    # 240 rows run member by member; 40 the stacked recurrence.
    np.testing.assert_allclose(scorer.predict_proba_members(rows[:40]), expected[:, :40],
                               **PROBABILITY_TOLERANCE)
    sequences = rows[:, :35].reshape(-1, 7, 5)
    np.testing.assert_allclose(
        scorer.predict_windows_members(sequences, rows[:, 35:] if n_static else None),
        expected, **PROBABILITY_TOLERANCE)
    np.testing.assert_allclose(scorer.soft_vote(expected), expected.mean(axis=0), atol=1e-15)
    with pytest.raises(ValueError, match=r"n_members must be an integer in \[1, 3\], got 4"):
        scorer.predict_proba_members(rows, 4)
    with pytest.raises(ValueError, match="static features of shape"):
        scorer.predict_windows_members(sequences, np.zeros((len(rows), n_static + 1)))
    with pytest.raises(ValueError, match="NaN or infinity"):
        bad = sequences.copy()
        bad[0, 0, 0] = np.nan
        scorer.predict_windows_members(bad, rows[:, 35:] if n_static else None)


def test_ensemble_of_pipelines_predicts_through_the_batched_path(
        monkeypatch: pytest.MonkeyPatch) -> None:
    config = AutoencoderConfig(n_features=5, seq_len=7, embedding=6)
    members, rows, y = _pipelines(config, 2)
    ensemble = MultiClassBalancingEnsemble(members[0], n_estimators=3)
    # A fitted ensemble, its members set directly (fitting would train autoencoders).
    ensemble.estimators_ = members
    ensemble.classes_ = np.unique(y)
    ensemble.n_classes_ = 3
    ensemble.n_features_in_ = rows.shape[1]
    assert ensemble.batched_scorer() is not None and ensemble.linear_scorer() is None
    expected = np.stack([m.predict_proba(rows) for m in members])
    np.testing.assert_allclose(ensemble.predict_proba_members(rows), expected,
                               **PROBABILITY_TOLERANCE)
    np.testing.assert_allclose(ensemble.predict_proba(rows, n_members=2),
                               expected[:2].mean(axis=0), **PROBABILITY_TOLERANCE)
    # The path is the batched one: no member pipeline is asked.
    for member in members:
        monkeypatch.setattr(member, "predict_proba", None)
    ensemble.predict_proba(rows)


def test_batched_scorer_declines_what_it_cannot_reproduce() -> None:
    config = AutoencoderConfig(n_features=5, seq_len=7, embedding=6)
    members, rows, y = _pipelines(config, 0, n_members=2)
    classes = np.unique(y)
    assert BatchedPipelineScorer.from_members([], classes) is None
    logistic = Pipeline([("encoder", members[0].steps[0][1]),
                         ("svm", LogisticRegression().fit(members[0][:-1].transform(rows), y))])
    assert BatchedPipelineScorer.from_members([members[0], logistic], classes) is None
    assert BatchedPipelineScorer.from_members([members[0].steps[1][1]], classes) is None
    scaled = Pipeline([("scale", StandardScaler().fit(rows)), ("svm", members[0].steps[1][1])])
    assert BatchedPipelineScorer.from_members([scaled], classes) is None


def test_linear_scorer_scores_each_members_own_rows() -> None:
    config = AutoencoderConfig(n_features=5, seq_len=7, embedding=6)
    members, rows, y = _pipelines(config, 0)
    svms = [m.steps[1][1] for m in members]
    scorer = LinearEnsembleScorer.from_members(svms, np.unique(y))
    own = np.stack([m[:-1].transform(rows) for m in members])
    got = scorer.predict_proba_members(own)
    for m, svm in enumerate(svms):
        np.testing.assert_allclose(got[m], svm.predict_proba(own[m]), **PROBABILITY_TOLERANCE)
    with pytest.raises(ValueError, match=r"expected X of shape \(N, 6\) or \(2, N, 6\)"):
        scorer.predict_proba_members(own, 2)


def test_scoring_given_encodings_equals_scoring_the_windows() -> None:
    config = AutoencoderConfig(n_features=5, seq_len=7, embedding=6)
    members, rows, y = _pipelines(config, 3)
    scorer = BatchedPipelineScorer.from_members(members, np.unique(y))
    sequences = rows[:, :35].reshape(-1, 7, 5)
    static = rows[:, 35:]
    encodings = scorer.encoders.encode(sequences)
    np.testing.assert_array_equal(scorer.score_encodings(encodings, static),
                                  scorer.predict_windows_members(sequences, static))
    np.testing.assert_array_equal(scorer.score_encodings(encodings, static, 2),
                                  scorer.predict_windows_members(sequences, static, 2))
    with pytest.raises(ValueError, match=r"^expected encodings of shape \(>= 3, N, 6\), "
                                         r"got \(2, 240, 6\)$"):
        scorer.score_encodings(encodings[:2], static)
    with pytest.raises(ValueError, match=r"got \(3, 240, 5\)$"):
        scorer.score_encodings(encodings[:, :, :5], static)
    with pytest.raises(ValueError, match=r"^expected static columns of shape \(240, 3\), "
                                         r"got \(240, 2\)$"):
        scorer.score_encodings(encodings, static[:, :2])
    with pytest.raises(ValueError, match=r"got \(239, 3\)$"):
        scorer.score_encodings(encodings, static[:-1])


def test_same_encoders_compares_weights_and_statistics() -> None:
    config = AutoencoderConfig(n_features=5, seq_len=7, embedding=6)
    encoders = [_encoder(config, seed) for seed in (1, 2)]
    stacked = StackedEncoders.from_encoders(encoders)
    copies = [encoder.with_static_columns(3) for encoder in encoders]
    assert stacked.same_encoders(StackedEncoders.from_encoders(copies))
    assert not stacked.same_encoders(StackedEncoders.from_encoders(encoders[:1]))
    assert not stacked.same_encoders(StackedEncoders.from_encoders(encoders[::-1]))
    other_config = AutoencoderConfig(n_features=5, seq_len=8, embedding=6)
    assert not stacked.same_encoders(
        StackedEncoders.from_encoders([_encoder(other_config, 1), _encoder(other_config, 2)]))
    shifted = [_encoder(config, 1), _encoder(config, 2)]
    shifted[1].scaler_ = ZScoreScaler(shifted[1].scaler_.mean + 1e-3, shifted[1].scaler_.scale)
    assert not stacked.same_encoders(StackedEncoders.from_encoders(shifted))
    scaled = [_encoder(config, 1), _encoder(config, 2)]
    scaled[0].scaler_ = ZScoreScaler(scaled[0].scaler_.mean, scaled[0].scaler_.scale * 2)
    assert not stacked.same_encoders(StackedEncoders.from_encoders(scaled))
    nudged = [_encoder(config, 1), _encoder(config, 2)]
    with torch.no_grad():
        nudged[1].encoder_.lstm.weight_hh_l0[0, 0] += 1e-4
    assert not stacked.same_encoders(StackedEncoders.from_encoders(nudged))
    # The copy keeps everything but the static column count.
    assert copies[0].n_static == 3 and copies[0].n_features_in_ == 35 + 3
    assert encoders[0].n_static == 0 and encoders[0].n_features_in_ == 35
    np.testing.assert_array_equal(copies[0].encode(_windows(config, 4), np.ones((4, 3)))[:, :6],
                                  encoders[0].encode(_windows(config, 4)))
