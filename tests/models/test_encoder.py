"""SequenceEncoder: input layout, static pass-through, both encoder placements in the MCBE."""

from __future__ import annotations

import copy

import numpy as np
import pytest
import torch
from sklearn.base import clone
from sklearn.pipeline import Pipeline

from laneintent.config import AutoencoderConfig, TrainingConfig
from laneintent.models.encoder import SequenceEncoder, flatten_windows
from laneintent.models.ensemble import MultiClassBalancingEnsemble
from laneintent.models.svm import make_svm
from laneintent.models.training import fit_autoencoder

T, F, S = 6, 4, 3
ARCHITECTURE = AutoencoderConfig(n_features=F, seq_len=T, embedding=5)
TRAINING = TrainingConfig(epochs=3, batch_size=16, learning_rate=1e-2, device="cpu")


def _windows(n: int = 60, seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    y = rng.choice(3, size=n, p=[0.2, 0.6, 0.2])
    sequences = rng.standard_normal((n, T, F)).astype(np.float32)
    sequences[:, :, 0] += np.linspace(0, 1, T) * (y[:, None] - 1) * 3.0  # lateral drift
    static = np.eye(S, dtype=np.float32)[rng.integers(0, S, n)]
    return sequences, static, y


def test_flatten_windows_layout() -> None:
    sequences, static, _ = _windows(5)
    flat = flatten_windows(sequences, static)
    assert flat.shape == (5, T * F + S) and flat.dtype == np.float32
    for t in range(T):
        for f in range(F):
            np.testing.assert_array_equal(flat[:, t * F + f], sequences[:, t, f])
    np.testing.assert_array_equal(flat[:, T * F:], static)
    np.testing.assert_array_equal(flatten_windows(sequences), flat[:, :T * F])
    with pytest.raises(ValueError, match=r"static features of shape \(5, S\)"):
        flatten_windows(sequences, static[:4])


def test_transform_is_encoding_then_static_columns() -> None:
    sequences, static, _ = _windows()
    X = flatten_windows(sequences, static)
    encoder = SequenceEncoder(ARCHITECTURE, TRAINING, n_static=S, random_state=0).fit(X)
    Z = encoder.transform(X)
    assert Z.shape == (len(X), 5 + S) and Z.dtype == np.float32
    np.testing.assert_array_equal(Z[:, 5:], static)
    with torch.no_grad():
        expected = encoder.encoder_(torch.from_numpy(encoder.scaler_.transform(sequences)))
    np.testing.assert_allclose(Z[:, :5], expected.numpy(), rtol=1e-5, atol=1e-6)
    # The scaler saw the windows only, never the static columns.
    np.testing.assert_allclose(encoder.scaler_.mean, sequences.reshape(-1, F).mean(axis=0),
                               rtol=1e-5, atol=1e-6)
    assert encoder.n_features_in_ == T * F + S
    names = encoder.get_feature_names_out()
    assert list(names[:2]) == ["encoding0", "encoding1"] and names[-1] == "static2"


@pytest.mark.parametrize("n_static", [S, 0])
def test_encode_equals_transform_of_the_flattened_windows(n_static: int) -> None:
    sequences, static, _ = _windows()
    static = static if n_static else None
    encoder = SequenceEncoder(ARCHITECTURE, TRAINING, n_static=n_static,
                              random_state=0).fit(flatten_windows(sequences, static))
    expected = encoder.transform(flatten_windows(sequences, static))
    np.testing.assert_array_equal(encoder.encode(sequences, static), expected)
    # One window alone (LSTM kernels round by batch size, so against transform of one row).
    first = None if static is None else static[:1]
    np.testing.assert_array_equal(encoder.encode(sequences[:1], first),
                                  encoder.transform(flatten_windows(sequences[:1], first)))
    np.testing.assert_array_equal(
        encoder.encode(sequences.astype(np.float64), static, device=torch.device("cpu")),
        expected)
    with pytest.raises(ValueError, match=r"expected sequences of shape \(N, 6, 4\)"):
        encoder.encode(sequences[:, 1:], static)
    with pytest.raises(ValueError, match="static features of shape"):
        encoder.encode(sequences, np.zeros((len(sequences), n_static + 1), np.float32))
    broken = sequences.copy()
    broken[3, 2, 1] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        encoder.encode(broken, static)


def test_three_dimensional_input_without_static_features() -> None:
    sequences, _, _ = _windows()
    encoder = SequenceEncoder(ARCHITECTURE, TRAINING, random_state=1).fit(sequences)
    np.testing.assert_array_equal(encoder.transform(sequences),
                                  encoder.transform(flatten_windows(sequences)))
    refit = SequenceEncoder(ARCHITECTURE, TRAINING, random_state=1).fit(
        flatten_windows(sequences))
    np.testing.assert_array_equal(refit.transform(sequences), encoder.transform(sequences))
    with pytest.raises(ValueError, match="n_static=3"):
        SequenceEncoder(ARCHITECTURE, TRAINING, n_static=3).fit(sequences)


def test_wrong_column_count_is_refused() -> None:
    sequences, static, _ = _windows()
    with pytest.raises(ValueError, match=r"expected 27 columns \(6 steps x 4 features \+ 3"):
        SequenceEncoder(ARCHITECTURE, TRAINING, n_static=S).fit(flatten_windows(sequences))
    fitted = SequenceEncoder(ARCHITECTURE, TRAINING, n_static=S).fit(
        flatten_windows(sequences, static))
    with pytest.raises(ValueError, match="27 features"):
        fitted.transform(flatten_windows(sequences))


def test_from_autoencoder_matches_the_trained_model() -> None:
    sequences, static, _ = _windows()
    model, scaler, history = fit_autoencoder(sequences, ARCHITECTURE, TRAINING, seed=3,
                                             progress=False)
    encoder = SequenceEncoder.from_autoencoder(model, scaler, n_static=S, history=history)
    Z = encoder.transform(flatten_windows(sequences, static))
    with torch.no_grad():
        expected = model.encode(torch.from_numpy(scaler.transform(sequences))).numpy()
    np.testing.assert_allclose(Z[:, :5], expected, rtol=1e-5, atol=1e-6)
    # fit() with the same seed trains the same autoencoder.
    fitted = SequenceEncoder(ARCHITECTURE, TRAINING, n_static=S, random_state=3).fit(
        flatten_windows(sequences, static))
    np.testing.assert_array_equal(fitted.transform(flatten_windows(sequences, static)), Z)


def test_copies_and_clones() -> None:
    sequences, static, _ = _windows()
    X = flatten_windows(sequences, static)
    encoder = SequenceEncoder(ARCHITECTURE, TRAINING, n_static=S, random_state=0).fit(X)
    copied = copy.deepcopy(encoder)  # through __getstate__/__setstate__: arrays, dicts
    np.testing.assert_array_equal(copied.transform(X), encoder.transform(X))
    assert copied.autoencoder == ARCHITECTURE and copied.history_.train_loss == \
        encoder.history_.train_loss
    fresh = clone(encoder)
    assert fresh.get_params() == encoder.get_params() and not hasattr(fresh, "encoder_")


def test_the_saved_state_holds_no_wall_clock() -> None:
    import skops.io as sio

    from laneintent.models.archive import _canonical_skops  # what save_ensemble writes

    sequences, static, _ = _windows()
    X = flatten_windows(sequences, static)
    encoder = SequenceEncoder(ARCHITECTURE, TRAINING, n_static=S, random_state=0).fit(X)
    assert encoder.history_.seconds > 0  # the fit measured its own time ...
    archives = []
    for seconds in (1.5, 1234.5):  # ... which must not reach the archive
        encoder.history_.seconds = seconds
        assert "seconds" not in encoder.__getstate__()["history_"]
        archives.append(_canonical_skops(sio.dumps(encoder)))
    assert archives[0] == archives[1]
    copied = copy.deepcopy(encoder)
    assert copied.history_.seconds == 0.0
    assert copied.history_.train_loss == encoder.history_.train_loss
    assert encoder.history_.seconds == 1234.5  # the fitted object keeps its clock


def _per_learner(n_jobs: int | None) -> MultiClassBalancingEnsemble:
    member = Pipeline([
        ("encoder", SequenceEncoder(ARCHITECTURE, TRAINING, n_static=S)),
        ("svm", make_svm("linear_primal", calibration_cv=3)),
    ])
    return MultiClassBalancingEnsemble(member, n_estimators=2, random_state=0, n_jobs=n_jobs)


def test_per_learner_placement_trains_one_autoencoder_per_bag() -> None:
    sequences, static, y = _windows(90)
    X = flatten_windows(sequences, static)
    model = _per_learner(None).fit(X, y)
    encoders = [member.named_steps["encoder"] for member in model.estimators_]
    assert encoders[0].random_state != encoders[1].random_state
    for encoder, bag in zip(encoders, model.bags_, strict=True):
        # Each autoencoder is fitted on its own bag's windows only.
        np.testing.assert_allclose(encoder.scaler_.mean,
                                   sequences[bag].reshape(-1, F).mean(axis=0), rtol=1e-5,
                                   atol=1e-6)
    assert not torch.equal(encoders[0].encoder_.lstm.weight_ih_l0,
                           encoders[1].encoder_.lstm.weight_ih_l0)
    assert model.predict_proba(X).shape == (90, 3)


@pytest.mark.slow
def test_per_learner_members_in_worker_processes_equal_sequential() -> None:
    # loky workers import torch (seconds); members are pickled there and back and train with
    # fewer torch threads: same autoencoders, same probabilities.
    sequences, static, y = _windows(90)
    X = flatten_windows(sequences, static)
    serial = _per_learner(None).fit(X, y)
    parallel = _per_learner(2).fit(X, y)
    np.testing.assert_array_equal(parallel.predict_proba(X), serial.predict_proba(X))


def test_shared_placement_fits_the_ensemble_on_encodings() -> None:
    sequences, static, y = _windows(90)
    X = flatten_windows(sequences, static)
    encoder = SequenceEncoder(ARCHITECTURE, TRAINING, n_static=S, random_state=0).fit(X)
    ensemble = MultiClassBalancingEnsemble(make_svm("linear_primal", calibration_cv=3),
                                           n_estimators=2, random_state=0)
    ensemble.fit(encoder.transform(X), y)
    predictor = Pipeline([("encoder", encoder), ("mcbe", ensemble)])  # both already fitted
    np.testing.assert_array_equal(predictor.predict_proba(X),
                                  ensemble.predict_proba(encoder.transform(X)))
    assert ensemble.n_features_in_ == 5 + S


def _checkpoint(tmp_path, sequences: np.ndarray):
    from laneintent.models.checkpoints import save_autoencoder

    model, scaler, history = fit_autoencoder(sequences, ARCHITECTURE, TRAINING, seed=1,
                                             progress=False)
    path = tmp_path / "autoencoder.safetensors"
    save_autoencoder(path, model, scaler, history)
    return path, model, scaler


def test_initial_checkpoint_fine_tunes_the_shared_autoencoder(tmp_path) -> None:
    sequences, _, _ = _windows(90)
    path, model, scaler = _checkpoint(tmp_path, sequences)
    bag = sequences[:40] + 0.5  # other statistics than the checkpoint's training windows
    # A vanishing learning rate: the fine-tuned encoder is the checkpoint's, scale included.
    frozen = TrainingConfig(epochs=1, batch_size=16, learning_rate=1e-12, device="cpu")
    tuned = SequenceEncoder(ARCHITECTURE, frozen, initial_checkpoint=str(path),
                            random_state=3).fit(bag)
    np.testing.assert_array_equal(tuned.scaler_.mean, scaler.mean)
    for name, tensor in model.encoder.state_dict().items():
        torch.testing.assert_close(tuned.encoder_.state_dict()[name], tensor, rtol=0,
                                   atol=1e-6)
    fresh = SequenceEncoder(ARCHITECTURE, frozen, random_state=3).fit(bag)
    assert not np.allclose(fresh.scaler_.mean, scaler.mean)
    # A real learning rate moves the weights away from the checkpoint.
    moved = SequenceEncoder(ARCHITECTURE, TRAINING, initial_checkpoint=str(path),
                            random_state=3).fit(bag)
    assert not torch.allclose(moved.encoder_.lstm.weight_ih_l0, model.encoder.lstm.weight_ih_l0)


def test_max_windows_trains_on_a_seeded_subset() -> None:
    sequences, _, _ = _windows(90)
    subset = SequenceEncoder(ARCHITECTURE, TRAINING, max_windows=30, random_state=5)
    subset.fit(sequences)
    again = SequenceEncoder(ARCHITECTURE, TRAINING, max_windows=30, random_state=5)
    again.fit(sequences)
    full = SequenceEncoder(ARCHITECTURE, TRAINING, random_state=5).fit(sequences)
    # The scaler is fitted on the windows trained on: 30 of them, not all 90.
    np.testing.assert_array_equal(subset.scaler_.mean, again.scaler_.mean)
    assert not np.allclose(subset.scaler_.mean, full.scaler_.mean)
    chosen = np.sort(np.random.default_rng(5).choice(90, size=30, replace=False))
    np.testing.assert_allclose(subset.scaler_.mean,
                               sequences[chosen].reshape(-1, F).mean(axis=0), rtol=1e-5,
                               atol=1e-6)


def test_make_mcbe_per_learner_warm_start_wires_the_checkpoint(tmp_path) -> None:
    from laneintent.config import AETrainConfig, MCBEConfig, PerLearnerConfig
    from laneintent.models.ensemble import make_mcbe

    config = MCBEConfig(encoder_placement="per_learner", n_estimators=2,
                        per_learner=PerLearnerConfig(warm_start=True, epochs=1,
                                                     max_windows=50))
    ae = AETrainConfig(model=ARCHITECTURE, training=TRAINING)
    with pytest.raises(ValueError, match="checkpoint"):
        make_mcbe(config, ae)
    ensemble = make_mcbe(config, ae, warm_start=str(tmp_path / "ae.safetensors"))
    encoder = ensemble.estimator.named_steps["encoder"]
    assert encoder.initial_checkpoint == str(tmp_path / "ae.safetensors")
    assert encoder.training.epochs == 1 and encoder.max_windows == 50
    cold = make_mcbe(MCBEConfig(encoder_placement="per_learner",
                                per_learner=PerLearnerConfig(warm_start=False)), ae)
    cold_encoder = cold.estimator.named_steps["encoder"]
    assert cold_encoder.initial_checkpoint is None and cold_encoder.training.epochs == 3
