"""The paper's comparison networks: V-CNN, SP-LSTM and SP-CNN (paper §IV-A), and their MLP head.

Every model maps a z-scored window ``(N, T, 36)`` to class logits ``(N, 3)`` (columns in
:mod:`laneintent.data.labels` order: LCL, LK, LCR; train with ``nn.CrossEntropyLoss``, take
``softmax`` for probabilities). The 36 features per step are, in storage order
(:data:`laneintent.data.schema.FEATURE_NAMES`): the target vehicle's ``y, d_y, v_y, v_x`` (columns
0-3), then for each of the 8 surrounding-vehicle slots of :data:`laneintent.data.schema.SV_SLOTS`
its ``dx, dy, dvx, dvy`` relative to the TV (columns ``4 + 4 s`` … ``7 + 4 s`` of slot ``s``).

Social pooling (SP-LSTM, SP-CNN)
    The paper adopts both from Alahi et al.'s Social LSTM. There, the hidden states of the
    neighbours in each cell of a grid around the TV are summed into a pooling tensor, which a
    linear layer + ReLU embeds. Here the 8 slots *are* such a grid: 3 x 3 cells around the TV
    (rows ahead / beside / behind, columns left lane / own lane / right lane, the centre being
    the TV itself), each holding exactly one vehicle (preprocess fills an empty slot with a
    synthetic vehicle). The per-cell sum is therefore that vehicle's encoding, and the pooling
    tensor is the 8 encodings in slot order, embedded by ``Linear(8 E_sv → social)`` + ReLU.
    A convolutional social pooling (Deo & Trivedi) was not chosen: a 3 x 3 grid leaves a
    convolution nothing to slide over except weight sharing between cells, which would blur the
    left/right distinction the classifier needs most. SV encoders share their weights across
    slots, as the LSTMs of all pedestrians do in Social LSTM.

Configurations live in :mod:`laneintent.config` (so ``params.yaml`` parsing needs no torch)
and are re-exported here. Training is :func:`laneintent.models.training.train_model`; no training
code
here.
"""

from __future__ import annotations

import torch
from torch import nn

from laneintent.config import (
    MLPHeadConfig,
    SocialPoolingCNNConfig,
    SocialPoolingLSTMConfig,
    VanillaCNNConfig,
)
from laneintent.data.labels import N_CLASSES
from laneintent.data.schema import N_FEATURES, SV_FEATURES, SV_SLOTS, TV_FEATURES

__all__ = [
    "MLPHead",
    "MLPHeadConfig",
    "SocialPoolingCNN",
    "SocialPoolingCNNConfig",
    "SocialPoolingLSTM",
    "SocialPoolingLSTMConfig",
    "VanillaCNN",
    "VanillaCNNConfig",
    "split_window",
]

N_TV = len(TV_FEATURES)
N_SV = len(SV_FEATURES)
N_SLOTS = len(SV_SLOTS)

def _check_windows(x: torch.Tensor, seq_len: int) -> None:
    if x.ndim != 3 or tuple(x.shape[1:]) != (seq_len, N_FEATURES):
        raise ValueError(f"expected windows of shape (N, {seq_len}, {N_FEATURES}), "
                         f"got {tuple(x.shape)}")


def split_window(x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Windows ``(N, T, 36)`` → TV features ``(N, T, 4)`` and SV features ``(N, 8, T, 4)``."""
    tv = x[:, :, :N_TV]
    sv = x[:, :, N_TV:].reshape(x.shape[0], x.shape[1], N_SLOTS, N_SV).permute(0, 2, 1, 3)
    return tv, sv


def _activation(name: str, width: int) -> nn.Module:
    if name == "rrelu":
        return nn.RReLU(0.1, 0.3)  # the authors' bounds
    if name == "prelu":
        return nn.PReLU(width)
    if name == "relu":
        return nn.ReLU()
    raise ValueError(f"unknown activation {name!r} (expected rrelu, prelu or relu)")


class MLPHead(nn.Module):
    """Features ``(N, in_features)`` → class logits ``(N, n_classes)``.

    Per hidden layer ``i``: ``Linear`` → ``BatchNorm1d`` (if ``config.batch_norm[i]``) →
    activation → ``Dropout(config.dropout[i])`` (if > 0); then a final ``Linear``.
    """

    def __init__(self, in_features: int, config: MLPHeadConfig,
                 n_classes: int = N_CLASSES) -> None:
        super().__init__()
        self.config = config
        layers: list[nn.Module] = []
        width = in_features
        for hidden, batch_norm, dropout in zip(config.hidden, config.batch_norm,
                                               config.dropout, strict=True):
            layers.append(nn.Linear(width, hidden))
            if batch_norm:
                layers.append(nn.BatchNorm1d(hidden))
            layers.append(_activation(config.activation, hidden))
            if dropout > 0:
                layers.append(nn.Dropout(dropout))
            width = hidden
        layers.append(nn.Linear(width, n_classes))
        self.layers = nn.Sequential(*layers)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """``(N, in_features)`` → ``(N, n_classes)`` logits."""
        return self.layers(x)


class VanillaCNN(nn.Module):
    """V-CNN: one 1-D convolution over the TV's 4 features, then the MLP head.

    ``(N, T, 36)`` → TV features ``(N, 4, T)`` → ``Conv1d(4 → C, k, padding k // 2)`` → ReLU →
    ``(N, C·T)`` → :class:`MLPHead` → ``(N, 3)`` logits. Not interaction-aware: the SV columns
    are ignored.

    Examples
    --------
    >>> model = VanillaCNN(VanillaCNNConfig())
    >>> tuple(model(torch.zeros(8, 20, 36)).shape)
    (8, 3)
    """

    def __init__(self, config: VanillaCNNConfig) -> None:
        super().__init__()
        self.config = config
        self.conv = nn.Conv1d(N_TV, config.channels, config.kernel_size,
                              padding=config.kernel_size // 2)
        self.head = MLPHead(config.channels * config.seq_len, config.head)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """``(N, T, 36)`` → ``(N, 3)`` logits."""
        _check_windows(x, self.config.seq_len)
        tv, _ = split_window(x)
        features = torch.relu(self.conv(tv.transpose(1, 2)))
        return self.head(features.flatten(1))


class _LSTMEncoder(nn.Module):
    """``(B, T, 4)`` → final hidden state ``(B, H)``."""

    def __init__(self, hidden: int) -> None:
        super().__init__()
        self.lstm = nn.LSTM(N_SV, hidden, batch_first=True)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        _, (hidden, _) = self.lstm(x)
        return hidden[-1]


class _ConvEncoder(nn.Module):
    """``(B, T, 4)`` → ``Conv1d`` → ReLU → flatten → ``Linear`` → ReLU → ``(B, H)``."""

    def __init__(self, seq_len: int, channels: int, kernel_size: int, hidden: int) -> None:
        super().__init__()
        self.conv = nn.Conv1d(N_SV, channels, kernel_size, padding=kernel_size // 2)
        self.project = nn.Linear(channels * seq_len, hidden)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        features = torch.relu(self.conv(x.transpose(1, 2)))
        return torch.relu(self.project(features.flatten(1)))


class _SocialPoolingNet(nn.Module):
    """TV encoder + shared SV encoder + social pooling (see the module docstring) + head."""

    def __init__(self, seq_len: int, tv_encoder: nn.Module, sv_encoder: nn.Module,
                 tv_hidden: int, sv_hidden: int, social: int, head: MLPHeadConfig) -> None:
        super().__init__()
        self.seq_len = seq_len
        self.tv_encoder = tv_encoder
        self.sv_encoder = sv_encoder
        self.pool = nn.Sequential(nn.Linear(N_SLOTS * sv_hidden, social), nn.ReLU())
        self.head = MLPHead(tv_hidden + social, head)

    def social_embedding(self, x: torch.Tensor) -> torch.Tensor:
        """``(N, T, 36)`` → the pooled SV embedding ``(N, social)``."""
        _, sv = split_window(x)
        n = sv.shape[0]
        states = self.sv_encoder(sv.reshape(n * N_SLOTS, self.seq_len, N_SV))
        return self.pool(states.reshape(n, -1))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """``(N, T, 36)`` → ``(N, 3)`` logits."""
        _check_windows(x, self.seq_len)
        tv, _ = split_window(x)
        return self.head(torch.cat([self.tv_encoder(tv), self.social_embedding(x)], dim=1))


class SocialPoolingLSTM(_SocialPoolingNet):
    """SP-LSTM: LSTM encoders of the TV and (shared) of the 8 SVs, social pooling, MLP head.

    ``(N, T, 36)`` → TV state ``(N, tv_hidden)`` ‖ social embedding ``(N, social)`` of the SV
    states ``(N, 8, sv_hidden)`` → :class:`MLPHead` → ``(N, 3)`` logits.

    Examples
    --------
    >>> model = SocialPoolingLSTM(SocialPoolingLSTMConfig())
    >>> tuple(model(torch.zeros(8, 20, 36)).shape)
    (8, 3)
    """

    def __init__(self, config: SocialPoolingLSTMConfig) -> None:
        super().__init__(config.seq_len, _LSTMEncoder(config.tv_hidden),
                         _LSTMEncoder(config.sv_hidden), config.tv_hidden, config.sv_hidden,
                         config.social, config.head)
        self.config = config


class SocialPoolingCNN(_SocialPoolingNet):
    """SP-CNN: the SP-LSTM with 1-D CNN encoders (``Conv1d`` → ReLU → ``Linear`` → ReLU).

    ``(N, T, 36)`` → TV encoding ``(N, tv_hidden)`` ‖ social embedding ``(N, social)`` of the
    SV encodings ``(N, 8, sv_hidden)`` → :class:`MLPHead` → ``(N, 3)`` logits.

    Examples
    --------
    >>> model = SocialPoolingCNN(SocialPoolingCNNConfig())
    >>> tuple(model(torch.zeros(8, 20, 36)).shape)
    (8, 3)
    """

    def __init__(self, config: SocialPoolingCNNConfig) -> None:
        def encoder(hidden: int) -> _ConvEncoder:
            return _ConvEncoder(config.seq_len, config.channels, config.kernel_size, hidden)

        super().__init__(config.seq_len, encoder(config.tv_hidden), encoder(config.sv_hidden),
                         config.tv_hidden, config.sv_hidden, config.social, config.head)
        self.config = config
