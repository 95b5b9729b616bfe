"""The shared model-building steps of the AE-SVM stages (:mod:`laneintent.experiments.ae_svm`)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
import torch

from laneintent.config import AETrainConfig, AutoencoderConfig, MCBEConfig, SVMConfig
from laneintent.data.labels import LCL, LCR, LK
from laneintent.data.split import rng_for
from laneintent.experiments.ae_svm import (
    bag_input,
    balanced_test_set,
    classifier_input,
    fit_ensemble,
    member_probabilities,
    member_probabilities_of_settings,
    refit_for_static_setting,
    shared_encoder,
)
from laneintent.models.autoencoder import LSTMAutoencoder
from laneintent.models.checkpoints import save_autoencoder
from laneintent.models.ensemble import make_mcbe
from laneintent.models.scaling import ZScoreScaler
from tests.stages.tiny import synthetic_windows

EMBEDDING = 4
AE = AETrainConfig(model=AutoencoderConfig(embedding=EMBEDDING))
SMALL_AE = replace(AE, training=replace(AE.training, epochs=1))


def mcbe(**changes: object) -> MCBEConfig:
    return MCBEConfig(**{"n_estimators": 3, "svm": SVMConfig(calibration_cv=2), **changes})


@pytest.fixture(scope="module")
def windows():
    return synthetic_windows(n_lk=4)


@pytest.fixture(scope="module")
def autoencoder(windows) -> tuple[LSTMAutoencoder, ZScoreScaler]:
    """An untrained (seeded) autoencoder: the steps only need some fixed encoder."""
    torch.manual_seed(0)
    return LSTMAutoencoder(AE.model).eval(), ZScoreScaler.fit(windows[0].sequences)


def test_classifier_input_appends_the_static_features_iff_asked(windows, autoencoder) -> None:
    train, _ = windows
    n = len(train)
    with_static, without = mcbe(static_features=True), mcbe(static_features=False)
    x_static = classifier_input(train, with_static, shared_encoder(*autoencoder, with_static, AE))
    x_plain = classifier_input(train, without, shared_encoder(*autoencoder, without, AE))
    assert x_static.shape == (n, EMBEDDING + 7)
    assert x_plain.shape == (n, EMBEDDING)
    # The same encoding, then the 7 one-hot static features unchanged.
    np.testing.assert_allclose(x_static[:, :EMBEDDING], x_plain, rtol=1e-6)
    np.testing.assert_array_equal(x_static[:, EMBEDDING:], train.static)
    assert np.ptp(x_plain, axis=0).min() > 0  # a real encoding, not constants

    # per_learner: the flat windows (T·F = 720 columns) that each member's encoder reads.
    flat = classifier_input(train, mcbe(encoder_placement="per_learner"), None)
    flat_plain = classifier_input(
        train, mcbe(encoder_placement="per_learner", static_features=False), None)
    assert flat.shape == (n, 720 + 7) and flat_plain.shape == (n, 720)
    np.testing.assert_array_equal(flat_plain, train.sequences.reshape(n, -1))
    np.testing.assert_array_equal(flat[:, 720:], train.static)
    with pytest.raises(ValueError, match="needs the trained encoder"):
        classifier_input(train, with_static, None)


def test_member_probabilities_are_distributions(windows, autoencoder) -> None:
    train, test = windows
    config = mcbe()
    encoder = shared_encoder(*autoencoder, config, AE)
    ensemble = fit_ensemble(train, config, AE, encoder, seed=0)
    proba = member_probabilities(ensemble, test, config, encoder)
    assert proba.shape == (3, len(test), 3)
    np.testing.assert_allclose(proba.sum(axis=2), 1.0, atol=1e-9)
    assert (proba >= 0).all()
    # The first k members alone are the first k rows of the full stack.
    np.testing.assert_array_equal(member_probabilities(ensemble, test, config, encoder, 2),
                                  proba[:2])
    # Seeded: the same seed refits the same members, another seed other ones.
    again = fit_ensemble(train, config, AE, encoder, seed=0)
    np.testing.assert_array_equal(member_probabilities(again, test, config, encoder), proba)
    other = fit_ensemble(train, config, AE, encoder, seed=1)
    assert not np.array_equal(member_probabilities(other, test, config, encoder), proba)


def test_bag_input_encodes_only_bag_rows_and_fits_the_same_members(windows,
                                                                  autoencoder) -> None:
    train, test = windows
    config = mcbe()
    encoder = shared_encoder(*autoencoder, config, AE)
    ensemble = make_mcbe(config, AE, random_state=11)
    used = np.unique(np.concatenate(ensemble.planned_bags(train.labels)))
    assert 0 < len(used) < len(train)
    rows = bag_input(ensemble, train, config, encoder)
    full = classifier_input(train, config, encoder)
    np.testing.assert_array_equal(rows[used], full[used])  # bit for bit: batches do not matter
    unused = np.setdiff1d(np.arange(len(train)), used)
    assert not rows[unused].any()
    # fit_ensemble (bag rows only) gives the members a fit on every row would.
    fitted = fit_ensemble(train, config, AE, encoder, seed=0)
    by_hand = make_mcbe(config, AE, random_state=int(rng_for(0, "mcbe").integers(2**31 - 1)))
    by_hand.fit(full, train.labels)
    np.testing.assert_array_equal(member_probabilities(fitted, test, config, encoder),
                                  by_hand.predict_proba_members(
                                      classifier_input(test, config, encoder)))
    # per_learner members read the flat windows: all of them, unchanged.
    flat = mcbe(encoder_placement="per_learner")
    np.testing.assert_array_equal(bag_input(ensemble, train, flat, None),
                                  classifier_input(train, flat, None))


def test_balanced_test_set_cuts_only_lk_to_the_mean_lc_count() -> None:
    _, test = synthetic_windows(n_lcl=8, n_lcr=4, n_lk=12)
    # Test vehicles: 2 LCL, 1 LCR (40 windows each) and 3 LK (30 each).
    balanced = balanced_test_set(test, seed=0)
    counts = balanced.class_counts()
    assert counts == {"LCL": 80, "LK": math.ceil((80 + 40) / 2), "LCR": 40}
    lc = test.labels != LK
    np.testing.assert_array_equal(balanced.sequences[balanced.labels != LK], test.sequences[lc])
    same = balanced_test_set(test, seed=0)
    np.testing.assert_array_equal(same.sequences, balanced.sequences)
    other = balanced_test_set(test, seed=0, purpose="another")
    assert not np.array_equal(other.sequences, balanced.sequences)
    assert set(np.unique(balanced.labels)) == {LCL, LK, LCR}


def _per_learner(static: bool, warm_start: bool) -> MCBEConfig:
    config = mcbe(encoder_placement="per_learner", static_features=static)
    return replace(config, per_learner=replace(config.per_learner, warm_start=warm_start,
                                               epochs=1, max_windows=150))


def _svm_state(ensemble) -> list[np.ndarray]:
    return [np.asarray(value) for member in ensemble.estimators_
            for value in vars(member.named_steps["svm"]).values()
            if isinstance(value, np.ndarray)]


@pytest.mark.parametrize("from_static", [False, True])
def test_refit_for_static_setting_equals_the_direct_fit_of_that_setting(
        windows, autoencoder, tmp_path, from_static) -> None:
    train, test = windows
    checkpoint = tmp_path / "autoencoder.safetensors"
    save_autoencoder(checkpoint, *autoencoder)
    source, target = _per_learner(from_static, True), _per_learner(not from_static, True)
    fitted = fit_ensemble(train, source, SMALL_AE, None, seed=3, warm_start=checkpoint)
    direct = fit_ensemble(train, target, SMALL_AE, None, seed=3, warm_start=checkpoint)
    derived = refit_for_static_setting(fitted, train, target, SMALL_AE, checkpoint)

    assert derived.n_features_in_ == direct.n_features_in_ == 720 + (7 if target.static_features
                                                                     else 0)
    for mine, theirs in zip(derived.estimators_, direct.estimators_, strict=True):
        assert mine.get_params(deep=True)["svm__random_state"] == \
            theirs.get_params(deep=True)["svm__random_state"]
        assert mine.named_steps["encoder"].n_static == theirs.named_steps["encoder"].n_static
        for a, b in zip(mine.named_steps["encoder"].encoder_.state_dict().values(),
                        theirs.named_steps["encoder"].encoder_.state_dict().values(),
                        strict=True):
            assert torch.equal(a, b)
    for a, b in zip(_svm_state(derived), _svm_state(direct), strict=True):
        np.testing.assert_array_equal(a, b)
    # Bit for bit, through the ensemble's own scoring and through the shared encodings.
    expected = member_probabilities(direct, test, target, None)
    np.testing.assert_array_equal(member_probabilities(derived, test, target, None), expected)
    both = member_probabilities_of_settings([fitted, derived], test, [source, target])
    np.testing.assert_array_equal(both[1], expected)
    np.testing.assert_array_equal(both[0], member_probabilities(fitted, test, source, None))
    # The static setting matters: the two settings' members score differently.
    assert not np.array_equal(both[0], both[1])
    # The fitted ensemble is left as it was.
    assert fitted.n_features_in_ == 720 + (7 if from_static else 0)


def test_member_probabilities_of_settings_scores_other_encoders_on_their_own(
        windows, autoencoder, tmp_path) -> None:
    train, test = windows
    plain, star = _per_learner(False, False), _per_learner(True, False)
    a = fit_ensemble(train, plain, SMALL_AE, None, seed=3)
    b = fit_ensemble(train, star, SMALL_AE, None, seed=4)  # other seeds: other encoders
    assert not a.batched_scorer().encoders.same_encoders(b.batched_scorer().encoders)
    both = member_probabilities_of_settings([a, b], test, [plain, star])
    np.testing.assert_array_equal(both[0], member_probabilities(a, test, plain, None))
    np.testing.assert_array_equal(both[1], member_probabilities(b, test, star, None))


def test_refit_for_static_setting_is_for_fitted_per_learner_ensembles(windows,
                                                                     autoencoder) -> None:
    train, _ = windows
    config = mcbe()
    fitted = fit_ensemble(train, config, AE, shared_encoder(*autoencoder, config, AE), seed=0)
    with pytest.raises(ValueError, match="per_learner placement"):
        refit_for_static_setting(fitted, train, config, AE)
    per_learner = fit_ensemble(train, _per_learner(False, False), SMALL_AE, None, seed=0)
    with pytest.raises(ValueError, match="fitted on"):
        refit_for_static_setting(per_learner, train.take(np.arange(len(train) - 1)),
                                 _per_learner(True, False), SMALL_AE)
