"""The autoencoder checkpoint (safetensors): round trip, reproducible bytes, errors."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import safetensors.torch
import torch

from laneintent.config import AutoencoderConfig, TrainingConfig
from laneintent.errors import DataError
from laneintent.models.checkpoints import load_autoencoder, save_autoencoder
from laneintent.models.training import fit_autoencoder


def _windows(n: int = 60, T: int = 6, F: int = 4, seed: int = 0
             ) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    y = rng.choice(3, size=n, p=[0.2, 0.6, 0.2])
    sequences = rng.standard_normal((n, T, F)).astype(np.float32)
    sequences[:, :, 0] += (y[:, None] - 1) * np.linspace(0, 2, T)
    return sequences, y


# -- autoencoder ----------------------------------------------------------------------------


def test_autoencoder_checkpoint_round_trip(tmp_path: Path) -> None:
    sequences, _ = _windows()
    architecture = AutoencoderConfig(n_features=4, seq_len=6, embedding=5, layers=2,
                                     linear_bottleneck=False, decoder_width=3)
    model, scaler, history = fit_autoencoder(
        sequences, architecture, TrainingConfig(epochs=2, device="cpu"), seed=0,
        progress=False)
    path = tmp_path / "ae" / "autoencoder.safetensors"
    save_autoencoder(path, model, scaler, history)
    loaded, loaded_scaler, loaded_history = load_autoencoder(path)
    assert loaded.config == architecture
    x = torch.from_numpy(scaler.transform(sequences))
    with torch.no_grad():
        torch.testing.assert_close(loaded(x), model(x), rtol=0, atol=0)
        torch.testing.assert_close(loaded.encode(x), model.encode(x), rtol=0, atol=0)
    np.testing.assert_array_equal(loaded_scaler.mean, scaler.mean)
    np.testing.assert_array_equal(loaded_scaler.scale, scaler.scale)
    assert loaded_history is not None and loaded_history.train_loss == history.train_loss
    # Plain safetensors, readable by anyone: weights + metadata, no code.
    metadata = safetensors.safe_open(str(path), framework="pt").metadata()
    assert json.loads(metadata["config"])["embedding"] == 5
    assert not list(tmp_path.glob("ae/*.tmp"))


def test_autoencoder_checkpoint_bytes_are_reproducible(tmp_path: Path) -> None:
    """The same weights give the same file (and DVC hash), whatever order safetensors' hash map
    puts the metadata in."""
    sequences, _ = _windows(n=40)
    architecture = AutoencoderConfig(n_features=4, seq_len=6, embedding=3)
    model, scaler, history = fit_autoencoder(
        sequences, architecture, TrainingConfig(epochs=1, device="cpu"), seed=0, progress=False)
    files = [tmp_path / f"{k}.safetensors" for k in range(6)]
    for k, path in enumerate(files):
        history.seconds = 10.0 + k  # another run's wall time
        save_autoencoder(path, model, scaler, history)
    assert len({path.read_bytes() for path in files}) == 1
    header_size = int.from_bytes(files[0].read_bytes()[:8], "little")
    assert header_size % 8 == 0
    _, _, loaded_history = load_autoencoder(files[0])
    assert loaded_history is not None and loaded_history.train_loss == history.train_loss


def test_autoencoder_checkpoint_errors(tmp_path: Path) -> None:
    with pytest.raises(DataError, match="checkpoint not found"):
        load_autoencoder(tmp_path / "missing.safetensors")
    garbage = tmp_path / "garbage.safetensors"
    garbage.write_bytes(b"not a safetensors file at all")
    with pytest.raises(DataError, match=r"garbage\.safetensors: not a safetensors file"):
        load_autoencoder(garbage)
    foreign = tmp_path / "foreign.safetensors"
    safetensors.torch.save_file({"w": torch.zeros(2)}, str(foreign), metadata={"format": "x"})
    with pytest.raises(DataError, match="not a laneintent autoencoder checkpoint"):
        load_autoencoder(foreign)
    # Weights that do not fit the recorded architecture.
    sequences, _ = _windows()
    model, scaler, _ = fit_autoencoder(
        sequences, AutoencoderConfig(n_features=4, seq_len=6, embedding=5),
        TrainingConfig(epochs=1, device="cpu"), seed=0, progress=False)
    path = tmp_path / "ae.safetensors"
    save_autoencoder(path, model, scaler)
    tensors = safetensors.torch.load_file(str(path))
    metadata = safetensors.safe_open(str(path), framework="pt").metadata()
    metadata["config"] = metadata["config"].replace('"embedding": 5', '"embedding": 6')
    safetensors.torch.save_file(tensors, str(path), metadata=metadata)
    with pytest.raises(DataError, match="weights do not match the architecture"):
        load_autoencoder(path)
