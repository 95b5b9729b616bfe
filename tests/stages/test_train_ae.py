"""CLI tests of ``stages/train_ae.py`` on the tiny window directory of :mod:`tests.stages.tiny`."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from laneintent.models.checkpoints import AUTOENCODER_FILE, load_autoencoder
from tests.stages import tiny


@pytest.fixture(scope="module")
def windows(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tiny.write_windows(tmp_path_factory.mktemp("train_ae") / "windows")


def tsv_column(path: Path, name: str) -> list[float]:
    with path.open() as handle:
        return [float(row[name]) for row in csv.DictReader(handle, delimiter="\t")]


def test_checkpoint_history_and_live_metrics(windows: Path, tmp_path: Path) -> None:
    params = tiny.write_params(tmp_path / "params.yaml")
    out, live = tmp_path / "ae", tmp_path / "live"
    result = tiny.train_ae(windows, out, live, params)
    assert result.exit_code == 0, result.output
    model, scaler, history = load_autoencoder(out / AUTOENCODER_FILE)
    assert model.config.embedding == tiny.EMBEDDING
    # The z-scores come from every training window of both sites and no test window.
    train = np.concatenate([part.sequences for part, _ in tiny.all_windows().values()])
    assert len(train) == 1099  # us101 lost one LCL window
    np.testing.assert_allclose(scaler.mean, train.reshape(-1, 36).mean(axis=0, dtype=float),
                               rtol=1e-6, atol=1e-9)
    # epochs = 3 with patience 5: every epoch runs, no early stop.
    assert len(history.train_loss) == len(history.val_loss) == 3
    assert not history.stopped_early
    assert 0 <= history.best_epoch < 3
    # DVCLive: one step per epoch, the same losses as the checkpoint's history.
    summary = json.loads((live / "metrics.json").read_text())
    assert summary["step"] == 2
    assert summary["train_loss"] == pytest.approx(history.train_loss[-1])
    assert summary["val_loss"] == pytest.approx(history.val_loss[-1])
    plots = live / "plots" / "metrics"
    assert tsv_column(plots / "train_loss.tsv", "train_loss") == pytest.approx(history.train_loss)
    assert tsv_column(plots / "val_loss.tsv", "step") == [0, 1, 2]


def test_same_params_same_bytes_other_seed_other_bytes(windows: Path, tmp_path: Path) -> None:
    params = tiny.write_params(tmp_path / "params.yaml")
    files = []
    for run in ("a", "b"):
        result = tiny.train_ae(windows, tmp_path / run, tmp_path / f"live_{run}", params)
        assert result.exit_code == 0, result.output
        files.append((tmp_path / run / AUTOENCODER_FILE).read_bytes())
    assert files[0] == files[1]
    other = tiny.write_params(tmp_path / "other.yaml", base={"seed": 1, "sites": list(tiny.SITES)})
    result = tiny.train_ae(windows, tmp_path / "c", tmp_path / "live_c", other)
    assert result.exit_code == 0, result.output
    assert (tmp_path / "c" / AUTOENCODER_FILE).read_bytes() != files[0]


def test_patience_stops_training_early(windows: Path, tmp_path: Path) -> None:
    training = {**tiny.TRAIN_AE["training"], "epochs": 50, "patience": 1}
    params = tiny.write_params(tmp_path / "params.yaml",
                               train_ae={**tiny.TRAIN_AE, "training": training})
    result = tiny.train_ae(windows, tmp_path / "ae", tmp_path / "live", params)
    assert result.exit_code == 0, result.output
    _, _, history = load_autoencoder(tmp_path / "ae" / AUTOENCODER_FILE)
    # Stopped after exactly `patience` epochs without a better validation loss.
    assert history.stopped_early
    assert len(history.train_loss) == history.best_epoch + 1 + 1 < 50
    assert min(history.val_loss) == history.val_loss[history.best_epoch]
    steps = tsv_column(tmp_path / "live" / "plots" / "metrics" / "train_loss.tsv", "step")
    assert len(steps) == len(history.train_loss)


@pytest.mark.parametrize(("train_ae", "key"), [
    ({"training": {"epochs": 0}}, "train_ae.training.epochs"),
    ({"model": {"embeding": 8}}, "train_ae.model.embeding"),
    ({"max_windows": -1}, "train_ae.max_windows"),
])
def test_bad_params_fail_with_the_key_and_no_output(windows: Path, tmp_path: Path,
                                                    train_ae: dict, key: str) -> None:
    params = tiny.write_params(tmp_path / "params.yaml", train_ae=train_ae)
    out, live = tmp_path / "models" / "ae", tmp_path / "metrics" / "train_ae"
    result = tiny.train_ae(windows, out, live, params)
    assert result.exit_code == 1
    assert "Traceback" not in result.output
    line = tiny.last_error_line(result)
    assert line.startswith("error: ") and key in line
    assert not out.exists() and not live.exists()
    assert not (tmp_path / "models").exists() and not (tmp_path / "metrics").exists()


def test_missing_windows_fail_with_the_file(tmp_path: Path) -> None:
    empty = tmp_path / "windows"
    empty.mkdir()
    out = tmp_path / "ae"
    result = tiny.train_ae(empty, out, tmp_path / "live", tiny.write_params(tmp_path / "p.yaml"))
    assert result.exit_code == 1
    assert tiny.last_error_line(result) == (
        f"error: {empty / 'us101.parquet'}: window file not found (run the preprocess stage)")
    assert not out.exists()
