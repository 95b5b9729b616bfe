"""The shared autoencoder step: the seeded window subset, and no classifier code imported."""

from __future__ import annotations

import subprocess
import sys
from dataclasses import replace

import numpy as np

from laneintent.config import AETrainConfig, AutoencoderConfig, TrainingConfig
from laneintent.data.split import rng_for
from laneintent.experiments.shared_ae import train_autoencoder
from tests.experiments.test_protocol import synthetic_windows

CONFIG = AETrainConfig(model=AutoencoderConfig(embedding=3),
                       training=TrainingConfig(epochs=1, batch_size=64, device="cpu"),
                       max_windows=50)


def test_max_windows_trains_on_a_seeded_subset_of_the_windows() -> None:
    train, _ = synthetic_windows(n_lcl=2, n_lcr=2, n_lk=4, lk_per_vehicle=10)
    assert len(train) > 50
    _, scaler, history = train_autoencoder(train, CONFIG, seed=5, progress=False)
    chosen = np.sort(rng_for(5, "autoencoder", "subset").choice(len(train), size=50,
                                                                 replace=False))
    rows = train.sequences[chosen].reshape(-1, 36).astype(np.float64)
    np.testing.assert_allclose(scaler.mean, rows.mean(axis=0), rtol=1e-12)
    np.testing.assert_allclose(scaler.scale, rows.std(axis=0), rtol=1e-9)
    assert len(history.train_loss) == 1
    _, everything, _ = train_autoencoder(train, replace(CONFIG, max_windows=0), seed=5,
                                         progress=False)
    all_rows = train.sequences.reshape(-1, 36).astype(np.float64)
    np.testing.assert_allclose(everything.mean, all_rows.mean(axis=0), rtol=1e-12)
    assert not np.allclose(everything.mean, scaler.mean)


def test_importing_it_loads_no_svm_or_ensemble_code() -> None:
    code = ("import sys, laneintent.experiments.shared_ae, laneintent.models.checkpoints; "
            "print([m for m in sys.modules if m.endswith(('svm', 'ensemble'))])")
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True,
                         text=True).stdout
    assert out.strip() == "[]"
