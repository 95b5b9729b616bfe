"""Neural network modules (``nn.Module`` only: no training code, no files), built from configs.

``autoencoder``: the LSTM autoencoder of paper §III-C. Training lives in
:mod:`laneintent.training`, checkpoints in :mod:`laneintent.artifacts_models`.
"""

from laneintent.models.autoencoder import (
    AutoencoderConfig,
    LSTMAutoencoder,
    LSTMDecoder,
    LSTMEncoder,
)

__all__ = ["AutoencoderConfig", "LSTMAutoencoder", "LSTMDecoder", "LSTMEncoder"]
