"""CLI tests of ``stages/train_mcbe.py`` on the tiny windows of :mod:`tests.stages.tiny`."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pyarrow.csv as pacsv
import pytest

from laneintent.cli import app as cli
from laneintent.data.labels import LCL, LCR, LK
from laneintent.models.archive import load_ensemble
from tests.stages import tiny


@pytest.fixture(scope="module")
def trained(tmp_path_factory: pytest.TempPathFactory) -> tiny.Trained:
    return tiny.train_models(tmp_path_factory.mktemp("train_mcbe"))


def training_counts() -> dict[int, int]:
    """Training windows per class of both sites, counted from the arrays written."""
    labels = np.concatenate([train.labels for train, _ in tiny.all_windows().values()])
    return {code: int(np.sum(labels == code)) for code in (LCL, LK, LCR)}


def predictions(models: Path, windows: Path, out: Path) -> np.ndarray:
    """``(N, 3)`` probabilities of ``laneintent predict`` for a window file."""
    result = tiny.invoke(cli, "predict", "--models", models, "--windows", windows, "--out", out)
    assert result.exit_code == 0, result.output
    table = pacsv.read_csv(out)
    return np.stack([table[f"p_{name}"].to_numpy() for name in ("LCL", "LK", "LCR")], axis=1)


def test_members_and_bags_as_algorithm_1(trained: tiny.Trained) -> None:
    counts = training_counts()
    assert counts == {LCL: 319, LK: 540, LCR: 240}  # the tiny set: odd LC total on purpose
    # LK per bag = ceil(mean LC class count): ceil((319 + 240) / 2) = 280, not 279.
    n_lk = math.ceil((counts[LCL] + counts[LCR]) / 2)
    assert n_lk == 280
    bag_size = counts[LCL] + counts[LCR] + n_lk
    n_members = tiny.MCBE["n_estimators"]

    ensemble = load_ensemble(trained.mcbe)
    assert len(ensemble.estimators_) == n_members
    assert [len(bag) for bag in ensemble.bags_] == [bag_size] * n_members

    manifest = json.loads((trained.mcbe / "ensemble.json").read_text())
    assert manifest["n_estimators"] == n_members
    assert manifest["bag_sizes"] == [bag_size] * n_members
    assert manifest["n_majority_per_bag"] == n_lk
    assert manifest["class_counts"] == [counts[LCL], counts[LK], counts[LCR]]
    assert manifest["n_features_in"] == tiny.EMBEDDING + 7  # static_features: true

    metrics = json.loads(trained.mcbe_metrics.read_text())
    assert metrics["training_windows"] == {"LCL": 319, "LK": 540, "LCR": 240}
    assert metrics["n_members"] == n_members
    assert metrics["bag_size"] == bag_size
    assert metrics["bag_class_counts"] == {"LCL": 319, "LK": n_lk, "LCR": 240}
    # Each bag draws its own LK windows: together more than one bag's, at most all of them.
    assert n_lk < metrics["lk_windows_used_by_any_member"] <= counts[LK]
    assert (metrics["encoder_placement"], metrics["static_features"], metrics["svm"]) == (
        "shared", True, "linear_primal")

    model = json.loads((trained.mcbe / "model.json").read_text())
    assert model["sites"] == list(tiny.SITES)
    assert model["mcbe"]["n_estimators"] == n_members
    assert model["train_ae"]["model"]["embedding"] == tiny.EMBEDDING


def test_same_seed_same_predictions(trained: tiny.Trained, tmp_path: Path) -> None:
    models = trained.mcbe.parent
    window_file = trained.windows / "i80.parquet"
    first = predictions(models, window_file, tmp_path / "first.csv")
    assert first.shape == (550 + 210, 3)
    np.testing.assert_allclose(first.sum(axis=1), 1.0, atol=1e-6)

    again = tmp_path / "again" / "models"
    (again / "ae").mkdir(parents=True)
    (again / "ae" / "autoencoder.safetensors").write_bytes(
        (trained.ae / "autoencoder.safetensors").read_bytes())
    result = tiny.train_mcbe(trained.windows, again / "ae", again / "mcbe",
                             tmp_path / "again.json", trained.params)
    assert result.exit_code == 0, result.output
    assert ((again / "mcbe" / "ensemble.skops").read_bytes()
            == (trained.mcbe / "ensemble.skops").read_bytes())
    np.testing.assert_array_equal(predictions(again, window_file, tmp_path / "again.csv"), first)

    other = tmp_path / "other" / "models"
    (other / "ae").mkdir(parents=True)
    (other / "ae" / "autoencoder.safetensors").write_bytes(
        (trained.ae / "autoencoder.safetensors").read_bytes())
    params = tiny.write_params(tmp_path / "seed1.yaml",
                               base={"seed": 1, "sites": list(tiny.SITES)})
    result = tiny.train_mcbe(trained.windows, other / "ae", other / "mcbe",
                             tmp_path / "other.json", params)
    assert result.exit_code == 0, result.output
    assert not np.array_equal(predictions(other, window_file, tmp_path / "other.csv"), first)


def test_bad_params_and_missing_autoencoder(trained: tiny.Trained, tmp_path: Path) -> None:
    params = tiny.write_params(tmp_path / "params.yaml", mcbe={"n_estimators": 0})
    out, metrics = tmp_path / "mcbe", tmp_path / "train_mcbe.json"
    result = tiny.train_mcbe(trained.windows, trained.ae, out, metrics, params)
    assert result.exit_code == 1
    assert "mcbe.n_estimators" in tiny.last_error_line(result)
    assert not out.exists() and not metrics.exists()

    missing = tmp_path / "no_ae"
    result = tiny.train_mcbe(trained.windows, missing, out, metrics, trained.params)
    assert result.exit_code == 1
    assert tiny.last_error_line(result) == (
        f"error: {missing / 'autoencoder.safetensors'}: autoencoder checkpoint not found")
    assert not out.exists() and not metrics.exists()
