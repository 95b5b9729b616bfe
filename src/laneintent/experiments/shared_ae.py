"""The ``shared`` placement's autoencoder: one, trained on all training windows (``train_ae``).

Kept apart from :mod:`laneintent.experiments.ae_svm` (the classifier side) so that training
the autoencoder imports no SVM or ensemble code: the ``train_ae`` stage depends on none of it
and a change there does not retrain the autoencoder.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from laneintent.config import AETrainConfig
from laneintent.data.split import rng_for
from laneintent.models.autoencoder import LSTMAutoencoder
from laneintent.models.scaling import ZScoreScaler
from laneintent.models.training import EpochCallback, TrainingHistory, fit_autoencoder

if TYPE_CHECKING:
    from laneintent.data.windows.io import WindowSet


def train_autoencoder(windows: WindowSet, config: AETrainConfig, seed: int,
                      callback: EpochCallback | None = None, progress: bool = True
                      ) -> tuple[LSTMAutoencoder, ZScoreScaler, TrainingHistory]:
    """The ``shared`` autoencoder on the given (training) windows, validated by vehicle.

    At most ``config.max_windows`` windows (a seeded random subset) when that is set.
    """
    if config.max_windows and len(windows) > config.max_windows:
        chosen = rng_for(seed, "autoencoder", "subset").choice(
            len(windows), size=config.max_windows, replace=False)
        windows = windows.take(np.sort(chosen))
    return fit_autoencoder(windows.sequences, config.model, config.training,
                           int(rng_for(seed, "autoencoder").integers(2**31 - 1)),
                           groups=windows.vehicles, callback=callback, progress=progress)
