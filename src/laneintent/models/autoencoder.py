"""LSTM autoencoder: the sequence feature extractor of the AE-SVM model (paper §III-C, Fig. 3).

The encoder reads a window of ``T`` time steps with ``F`` features (``(N, T, F)`` = 20 x 36 in the
paper) and returns the final hidden state of its top LSTM layer, optionally followed by a linear
``E → E`` layer (as in the authors' code), as the encoding ``(N, E)``. The decoder repeats the
encoding ``T`` times, runs an LSTM of width ``decoder_width x E`` (authors: 2E) over it and maps
every step back to ``F`` features with a linear layer. After training only the encoder is used.

:class:`AutoencoderConfig` is defined with the other parameter sections in
:mod:`laneintent.config` (so ``params.yaml`` parsing needs no torch) and re-exported here.
"""

from __future__ import annotations

import torch
from torch import nn

from laneintent.config import AutoencoderConfig

__all__ = ["AutoencoderConfig", "LSTMAutoencoder", "LSTMDecoder", "LSTMEncoder"]


def _check_sequences(x: torch.Tensor, config: AutoencoderConfig) -> None:
    expected = (config.seq_len, config.n_features)
    if x.ndim != 3 or tuple(x.shape[1:]) != expected:
        raise ValueError(
            f"expected sequences of shape (N, {expected[0]}, {expected[1]}), "
            f"got {tuple(x.shape)}"
        )


class LSTMEncoder(nn.Module):
    """Sequences ``(N, T, F)`` → encodings ``(N, E)``: LSTM final hidden state (+ linear)."""

    def __init__(self, config: AutoencoderConfig) -> None:
        super().__init__()
        self.config = config
        self.lstm = nn.LSTM(
            config.n_features,
            config.embedding,
            num_layers=config.layers,
            batch_first=True,
            dropout=config.dropout if config.layers > 1 else 0.0,
        )
        self.bottleneck: nn.Module = (
            nn.Linear(config.embedding, config.embedding)
            if config.linear_bottleneck
            else nn.Identity()
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """``(N, T, F)`` → ``(N, E)``."""
        _check_sequences(x, self.config)
        _, (hidden, _) = self.lstm(x)
        return self.bottleneck(hidden[-1])


class LSTMDecoder(nn.Module):
    """Encodings ``(N, E)`` → reconstructed sequences ``(N, T, F)``."""

    def __init__(self, config: AutoencoderConfig) -> None:
        super().__init__()
        self.config = config
        width = config.decoder_width * config.embedding
        self.lstm = nn.LSTM(
            config.embedding,
            width,
            num_layers=config.layers,
            batch_first=True,
            dropout=config.dropout if config.layers > 1 else 0.0,
        )
        self.output = nn.Linear(width, config.n_features)

    def forward(self, z: torch.Tensor) -> torch.Tensor:
        """``(N, E)`` → ``(N, T, F)``: the encoding fed at every one of the ``T`` steps."""
        if z.ndim != 2 or z.shape[1] != self.config.embedding:
            raise ValueError(
                f"expected encodings of shape (N, {self.config.embedding}), got {tuple(z.shape)}"
            )
        repeated = z.unsqueeze(1).repeat(1, self.config.seq_len, 1)
        steps, _ = self.lstm(repeated)
        return self.output(steps)


class LSTMAutoencoder(nn.Module):
    """The LSTM autoencoder of paper §III-C, built from an :class:`AutoencoderConfig`.

    Parameters
    ----------
    config
        Architecture: ``n_features`` F, ``seq_len`` T, ``embedding`` E, ``layers``,
        ``linear_bottleneck``, ``decoder_width``, ``dropout``.

    Examples
    --------
    >>> model = LSTMAutoencoder(AutoencoderConfig(embedding=8))
    >>> x = torch.zeros(4, 20, 36)
    >>> tuple(model.encode(x).shape), tuple(model(x).shape)
    ((4, 8), (4, 20, 36))
    """

    def __init__(self, config: AutoencoderConfig) -> None:
        super().__init__()
        self.config = config
        self.encoder = LSTMEncoder(config)
        self.decoder = LSTMDecoder(config)

    def encode(self, x: torch.Tensor) -> torch.Tensor:
        """``(N, T, F)`` (z-scored) → ``(N, E)`` encodings."""
        return self.encoder(x)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """``(N, T, F)`` → ``(N, T, F)`` reconstruction."""
        return self.decoder(self.encoder(x))
