"""The ensemble archive (skops + manifest, no pickle) and the ``model.json`` of a models dir."""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path

import numpy as np
import pytest
import torch
from sklearn.linear_model import LogisticRegression
from sklearn.pipeline import Pipeline

from laneintent.config import (
    AETrainConfig,
    AutoencoderConfig,
    MCBEConfig,
    PreprocessConfig,
    TrainingConfig,
)
from laneintent.errors import DataError
from laneintent.models.archive import load_ensemble, save_ensemble, write_manifest
from laneintent.models.encoder import SequenceEncoder, flatten_windows
from laneintent.models.ensemble import MultiClassBalancingEnsemble
from laneintent.models.svm import make_svm
from tests.models.test_checkpoints import _windows


class OwnClassifier(LogisticRegression):
    """A type no allow-list knows."""


def test_ensemble_round_trip_gives_identical_probabilities(tmp_path: Path) -> None:
    sequences, y = _windows(90)
    X = flatten_windows(sequences)
    ensemble = MultiClassBalancingEnsemble(make_svm("linear_primal", calibration_cv=3),
                                           n_estimators=3, random_state=0).fit(X, y)
    save_ensemble(tmp_path / "mcbe", ensemble)
    loaded = load_ensemble(tmp_path / "mcbe")
    np.testing.assert_array_equal(loaded.predict_proba(X), ensemble.predict_proba(X))
    np.testing.assert_array_equal(loaded.predict_proba(X, n_members=2),
                                  ensemble.predict_proba(X, n_members=2))
    for bag, loaded_bag in zip(ensemble.bags_, loaded.bags_, strict=True):
        np.testing.assert_array_equal(bag, loaded_bag)
    manifest = json.loads((tmp_path / "mcbe" / "ensemble.json").read_text())
    assert manifest["n_estimators"] == 3 and manifest["classes"] == [0, 1, 2]
    assert manifest["bag_sizes"] == [len(b) for b in ensemble.bags_]
    assert manifest["types_outside_default_trust"] == []


def test_ensemble_archive_bytes_are_reproducible(tmp_path: Path) -> None:
    """The same ensemble gives the same archive (and DVC hash) even as other Python objects:
    skops' id()-based names and zip timestamps do not leak into the file."""
    sequences, y = _windows(60)
    X = flatten_windows(sequences)
    ensemble = MultiClassBalancingEnsemble(make_svm("linear_primal", calibration_cv=3),
                                           n_estimators=2, random_state=0).fit(X, y)
    save_ensemble(tmp_path / "first", ensemble)
    copy = load_ensemble(tmp_path / "first")
    save_ensemble(tmp_path / "second", copy)
    first = (tmp_path / "first" / "ensemble.skops").read_bytes()
    assert first == (tmp_path / "second" / "ensemble.skops").read_bytes()
    np.testing.assert_array_equal(load_ensemble(tmp_path / "second").predict_proba(X),
                                  ensemble.predict_proba(X))


def test_per_learner_ensemble_round_trip(tmp_path: Path) -> None:
    sequences, y = _windows(90)
    X = flatten_windows(sequences)
    member = Pipeline([
        ("encoder", SequenceEncoder(AutoencoderConfig(n_features=4, seq_len=6, embedding=3),
                                    TrainingConfig(epochs=2, device="cpu"))),
        ("svm", make_svm("svc_linear", calibration_cv=3)),
    ])
    ensemble = MultiClassBalancingEnsemble(member, n_estimators=2, random_state=1).fit(X, y)
    save_ensemble(tmp_path, ensemble)
    loaded = load_ensemble(tmp_path)
    np.testing.assert_array_equal(loaded.predict_proba(X), ensemble.predict_proba(X))
    encoder = loaded.estimators_[0].named_steps["encoder"]
    assert isinstance(encoder.encoder_, torch.nn.Module)
    assert encoder.autoencoder == AutoencoderConfig(n_features=4, seq_len=6, embedding=3)


def test_untrusted_types_and_tampering_are_refused(tmp_path: Path) -> None:
    sequences, y = _windows(60)
    X = flatten_windows(sequences)
    ensemble = MultiClassBalancingEnsemble(OwnClassifier(), 2, random_state=0).fit(X, y)
    save_ensemble(tmp_path, ensemble)
    own = f"{OwnClassifier.__module__}.OwnClassifier"
    manifest = json.loads((tmp_path / "ensemble.json").read_text())
    assert manifest["types_outside_default_trust"] == [own]
    with pytest.raises(DataError, match=f"refusing to load untrusted type '{own}'"):
        load_ensemble(tmp_path)
    loaded = load_ensemble(tmp_path, trusted=[own])
    np.testing.assert_array_equal(loaded.predict_proba(X), ensemble.predict_proba(X))
    archive = tmp_path / "ensemble.skops"
    archive.write_bytes(archive.read_bytes()[:-10] + b"0123456789")
    with pytest.raises(DataError, match="SHA-256 differs"):
        load_ensemble(tmp_path, trusted=[own])
    with pytest.raises(DataError, match="manifest not found"):
        load_ensemble(tmp_path / "nowhere")


def test_model_manifest_records_the_training_configurations(tmp_path: Path) -> None:
    mcbe = MCBEConfig(n_estimators=4, static_features=False)
    train_ae = AETrainConfig(model=AutoencoderConfig(embedding=6), max_windows=10)
    preprocess = PreprocessConfig(lk_keep=0.5)
    write_manifest(tmp_path, mcbe=mcbe, train_ae=train_ae, preprocess=preprocess,
                   sites=("us101", "i80"))
    manifest = json.loads((tmp_path / "model.json").read_text())
    assert manifest["sites"] == ["us101", "i80"]
    assert manifest["classes"] == ["LCL", "LK", "LCR"]
    assert manifest["mcbe"]["n_estimators"] == 4 and manifest["mcbe"]["static_features"] is False
    assert manifest["train_ae"]["model"]["embedding"] == 6
    assert manifest["train_ae"]["max_windows"] == 10
    assert manifest["preprocess"]["lk_keep"] == 0.5
    assert manifest["preprocess"] == json.loads(json.dumps(asdict(preprocess)))
