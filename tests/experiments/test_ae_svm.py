"""The shared model-building steps of the AE-SVM stages (:mod:`laneintent.experiments.ae_svm`)."""

from __future__ import annotations

import math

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
    shared_encoder,
)
from laneintent.models.autoencoder import LSTMAutoencoder
from laneintent.models.ensemble import make_mcbe
from laneintent.models.scaling import ZScoreScaler
from tests.stages.tiny import synthetic_windows

EMBEDDING = 4
AE = AETrainConfig(model=AutoencoderConfig(embedding=EMBEDDING))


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
