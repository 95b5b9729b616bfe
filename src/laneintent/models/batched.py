"""How a fitted per-learner ensemble predicts: every member's encoder in one batched pass.

With ``mcbe.encoder_placement: per_learner`` (Algorithm 1) each member of the
:class:`~laneintent.models.ensemble.MultiClassBalancingEnsemble` is
``Pipeline([("encoder", SequenceEncoder), ("svm", CalibratedSVM)])``: its own LSTM autoencoder
(encoder half) and z-score statistics, its own linear SVM. Running the ``B`` pipelines one after
the other costs ``B`` LSTM calls with their per-call overhead, ``B`` rounds of scikit-learn
input validation and ``B`` small matrix products.

:class:`StackedEncoders` holds the ``B`` encoders' weights stacked along a leading member axis
and runs one LSTM over ``(B, N, T, F)``: the input projection of all steps is one batched
matrix product per layer, each of the ``T`` recurrent steps one more, and the gates are
elementwise over all members at once. ``torch.vmap`` over ``functional_call`` of ``nn.LSTM``
is not an option (torch has no batching rule for ``aten::lstm``), so the recurrence is written
out with PyTorch's gate layout and equations (gates ``i, f, g, o``;
``c' = sigmoid(f) c + sigmoid(i) tanh(g)``, ``h' = sigmoid(o) tanh(c')``).
:class:`BatchedPipelineScorer` adds the static columns and scores every member's own encodings
with its own SVM in one stacked matrix product
(:meth:`~laneintent.models.linear_scorer.LinearEnsembleScorer.predict_proba_members` with a
``(B, N, d)`` input).

Batches of more than :data:`STACKED_MAX_WINDOWS` windows are compute-bound, and there each
member's fused ``nn.LSTM`` kernel is faster than the written-out recurrence: they run member
by member on the whole batch (still without the pipelines' validation), the SVMs stacked.

The result equals the pipelines' ``predict_proba`` to float32 rounding (the LSTM arithmetic
is the same, the summation order of torch's fused ``nn.LSTM`` kernel is not):
``tests/models/test_batched.py``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import torch
from sklearn.pipeline import Pipeline

from laneintent.models.autoencoder import LSTMEncoder
from laneintent.models.encoder import SequenceEncoder, checked_windows
from laneintent.models.linear_scorer import LinearEnsembleScorer
from laneintent.models.training import encode_sequences, resolve_device

_CHUNK_ROWS = 1536
"""Member-windows per chunk of the stacked recurrence (5 members: 307 windows): each step's
``(B, n, 4H)`` gates then stay in the CPU caches."""

STACKED_MAX_WINDOWS = 96
"""Calls with at most this many windows run the stacked recurrence; larger ones run each
member's own fused ``nn.LSTM`` kernel on the whole batch, which is faster there. Measured on
one thread, E = 64, 5 members (median ms, stacked / member by member): 1 window 0.99 / 1.95,
8: 2.4 / 3.3, 32: 6.4 / 7.1, 68: 12.5 / 12.7, 256: 45.8 / 39.0, 1,024: 209 / 155; on 2 threads,
10,000 windows: 1,196 / 1,847 windows/s. Small batches are overhead-bound (one call instead
of five), large ones compute-bound (the fused kernel computes the same gates faster)."""


class StackedEncoders:
    """The encoders of ``B`` fitted :class:`SequenceEncoder` of one architecture, stacked.

    Build with :meth:`from_encoders`. :meth:`encode` maps windows ``(N, T, F)`` in original
    units to the members' encodings ``(B, N, E)``: each member z-scores the windows with its own
    statistics (as :class:`~laneintent.models.scaling.ZScoreScaler` does), then all members'
    LSTMs (and linear bottlenecks) run as one batched computation on ``device``.
    """

    def __init__(self, encoders: Sequence[SequenceEncoder], device: torch.device) -> None:
        config = encoders[0].autoencoder_config_
        self.config = config
        self.device = device
        self.n_members = len(encoders)
        modules: list[LSTMEncoder] = [e.encoder_ for e in encoders]
        self.modules = modules
        self.scalers = [e.scaler_ for e in encoders]
        self.means = np.stack([np.asarray(e.scaler_.mean) for e in encoders])[:, None, None, :]
        self.scales = np.stack([np.asarray(e.scaler_.scale) for e in encoders])[:, None, None, :]

        def stacked(name: str) -> torch.Tensor:
            return torch.stack([getattr(m.lstm, name).detach() for m in modules]).to(device)

        # Per layer: (B, I, 4H) and (B, H, 4H) transposed weights, (B, 1, 4H) summed biases.
        self.layers = []
        for layer in range(config.layers):
            w_ih = stacked(f"weight_ih_l{layer}").transpose(1, 2).contiguous()
            w_hh = stacked(f"weight_hh_l{layer}").transpose(1, 2).contiguous()
            bias = (stacked(f"bias_ih_l{layer}") + stacked(f"bias_hh_l{layer}")).unsqueeze(1)
            self.layers.append((w_ih, w_hh, bias))
        self.bottleneck = None
        if config.linear_bottleneck:
            weight = torch.stack([m.bottleneck.weight.detach() for m in modules])
            bias = torch.stack([m.bottleneck.bias.detach() for m in modules])
            self.bottleneck = (weight.transpose(1, 2).contiguous().to(device),
                               bias.unsqueeze(1).to(device))

    def same_encoders(self, other: StackedEncoders) -> bool:
        """Whether ``other`` holds the same members' encoders: equal architecture, weights and
        z-score statistics (so that their :meth:`encode` outputs are equal)."""
        if self.config != other.config or self.n_members != other.n_members:
            return False
        if not (np.array_equal(self.means, other.means)
                and np.array_equal(self.scales, other.scales)):
            return False
        return all(
            torch.equal(mine, theirs)
            for module, other_module in zip(self.modules, other.modules, strict=True)
            for mine, theirs in zip(module.state_dict().values(),
                                    other_module.state_dict().values(), strict=True))

    @classmethod
    def from_encoders(cls, encoders: Sequence[Any],
                      device: torch.device | None = None) -> StackedEncoders | None:
        """Stack fitted encoders; ``None`` unless all are fitted :class:`SequenceEncoder` of one
        architecture (``autoencoder_config_``) with an :class:`LSTMEncoder` whose LSTM has
        biases. ``device`` ``None``: the first member's ``training.device`` (``auto`` = CUDA
        when available)."""
        if not encoders:
            return None
        for encoder in encoders:
            if (type(encoder) is not SequenceEncoder or not hasattr(encoder, "encoder_")
                    or type(encoder.encoder_) is not LSTMEncoder
                    or not encoder.encoder_.lstm.bias
                    or encoder.autoencoder_config_ != encoders[0].autoencoder_config_):
                return None
        if device is None:
            device = resolve_device(encoders[0].training_config_.device)
        return cls(encoders, device)

    def _forward(self, z: torch.Tensor) -> torch.Tensor:
        """z-scored ``(B, T, n, F)`` (time before windows) → ``(B, n, E)``: the final hidden
        state of the top layer."""
        n_members, steps, n, _ = z.shape
        inputs = z
        hidden = z.new_zeros(0)
        for layer, (w_ih, w_hh, bias) in enumerate(self.layers):
            width = w_hh.shape[1]
            # The input projection of every step at once: one batched product per layer;
            # time-major, so that each step's (B, n, 4H) block is contiguous per member.
            projected = torch.baddbmm(bias, inputs.reshape(n_members, steps * n, -1), w_ih)
            projected = projected.reshape(n_members, steps, n, 4 * width)
            hidden = z.new_zeros(n_members, n, width)
            cell = z.new_zeros(n_members, n, width)
            outputs = []
            for t in range(steps):
                gates = torch.baddbmm(projected[:, t], hidden, w_hh)
                # One sigmoid over all four gates (the g quarter is then taken through tanh
                # from the pre-activation): fewer passes over memory than one op per gate.
                activated = torch.sigmoid(gates)
                i, f, _, o = activated.chunk(4, dim=2)
                g = torch.tanh(gates[:, :, 2 * width:3 * width])
                cell = torch.addcmul(f * cell, i, g)
                hidden = o * torch.tanh(cell)
                if layer + 1 < len(self.layers):
                    outputs.append(hidden)
            if outputs:  # eval mode: no dropout between layers
                inputs = torch.stack(outputs, dim=1)
        if self.bottleneck is not None:
            weight, bias = self.bottleneck
            hidden = torch.baddbmm(bias, hidden, weight)
        return hidden

    def encode(self, sequences: np.ndarray) -> np.ndarray:
        """``(B, N, E)`` float32 encodings of validated windows ``(N, T, F)``.

        Up to :data:`STACKED_MAX_WINDOWS` windows: the stacked recurrence; more: each member's
        own encoder (:func:`~laneintent.models.training.encode_sequences`, the values of its
        ``transform``), without any per-call validation.
        """
        if len(sequences) > STACKED_MAX_WINDOWS:
            return np.stack([encode_sequences(module, scaler, sequences, device=self.device)
                             for module, scaler in zip(self.modules, self.scalers,
                                                       strict=True)])
        out = np.empty((self.n_members, len(sequences), self.config.embedding), np.float32)
        rows = max(1, _CHUNK_ROWS // self.n_members)
        with torch.inference_mode():
            for start in range(0, len(sequences), rows):
                chunk = sequences[start:start + rows]
                # The members' ZScoreScaler.transform, all at once: the same float64
                # operations; time-major (B, T, n, F) for the recurrence.
                steps = chunk.transpose(1, 0, 2)[np.newaxis]
                z = ((steps - self.means) / self.scales).astype(np.float32)
                encoded = self._forward(torch.from_numpy(z).to(self.device))
                out[:, start:start + len(chunk)] = encoded.cpu().numpy()
        return out


class BatchedPipelineScorer:
    """Class probabilities of ``Pipeline([SequenceEncoder, CalibratedSVM])`` members at once.

    Build with :meth:`from_members` (``None`` when some member is of another kind; the
    ensemble then asks each member). The input is what the pipelines read, the flat window
    rows of :func:`~laneintent.models.encoder.flatten_windows` (:meth:`predict_proba_members`),
    or windows already in shape (:meth:`predict_windows_members`, the predictor's path without
    scikit-learn's validation).
    """

    def __init__(self, encoders: StackedEncoders, svms: LinearEnsembleScorer,
                 n_static: int) -> None:
        self.encoders = encoders
        self.svms = svms
        self.n_static = n_static
        self.n_members = encoders.n_members

    @classmethod
    def from_members(cls, members: Sequence[Any], classes: np.ndarray,
                     device: torch.device | None = None) -> BatchedPipelineScorer | None:
        """Stack fitted pipeline members; ``classes`` ``(C,)`` sorted, the output columns."""
        steps = []
        for member in members:
            if (type(member) is not Pipeline or len(member.steps) != 2
                    or type(member.steps[0][1]) is not SequenceEncoder):
                return None
            steps.append((member.steps[0][1], member.steps[1][1]))
        if not steps or len({int(encoder.n_static) for encoder, _ in steps}) != 1:
            return None
        encoders = StackedEncoders.from_encoders([encoder for encoder, _ in steps], device)
        if encoders is None:
            return None
        svms = LinearEnsembleScorer.from_members([svm for _, svm in steps], classes)
        if svms is None or svms.n_features != encoders.config.embedding + steps[0][0].n_static:
            return None
        return cls(encoders, svms, int(steps[0][0].n_static))

    def _check(self, k: int | None) -> int:
        k = self.n_members if k is None else k
        if not isinstance(k, (int, np.integer)) or not 1 <= k <= self.n_members:
            raise ValueError(f"n_members must be an integer in [1, {self.n_members}], got {k!r}")
        return int(k)

    def predict_windows_members(self, sequences: np.ndarray, static: np.ndarray | None,
                                n_members: int | None = None) -> np.ndarray:
        """``(k, N, C)`` member probabilities for windows ``(N, T, F)`` and static ``(N, S)``.

        Checked as :meth:`SequenceEncoder.encode` checks (shapes, finiteness); ``static``
        ``None`` when the members take no static columns.
        """
        k = self._check(n_members)
        sequences, static = checked_windows(sequences, static, self.encoders.config,
                                            self.n_static)
        return self.score_encodings(self.encoders.encode(sequences), static, k)

    def score_encodings(self, encodings: np.ndarray, static: np.ndarray,
                        n_members: int | None = None) -> np.ndarray:
        """``(k, N, C)`` member probabilities from the members' encodings ``(B, N, E)``
        (:meth:`StackedEncoders.encode` of these encoders, or of equal ones) and the checked
        static columns ``(N, S)`` (``S = 0``: an empty array)."""
        k = self._check(n_members)
        if encodings.shape[0] < k or encodings.shape[2] != self.encoders.config.embedding:
            raise ValueError(f"expected encodings of shape (>= {k}, N, "
                             f"{self.encoders.config.embedding}), got {encodings.shape}")
        if static.shape != (encodings.shape[1], self.n_static):
            raise ValueError(f"expected static columns of shape ({encodings.shape[1]}, "
                             f"{self.n_static}), got {static.shape}")
        rows = np.concatenate(
            [encodings[:k], np.broadcast_to(static, (k, *static.shape))], axis=2)
        return self.svms.predict_proba_members(rows, k)

    def predict_proba_members(self, X: np.ndarray, n_members: int | None = None) -> np.ndarray:
        """``(k, N, C)`` for flat rows ``(N, T·F + S)`` (validated by the caller)."""
        config = self.encoders.config
        columns = config.seq_len * config.n_features
        X = np.asarray(X)
        if X.ndim != 2 or X.shape[1] != columns + self.n_static:
            raise ValueError(f"expected X of shape (N, {columns + self.n_static}), "
                             f"got {X.shape}")
        sequences = X[:, :columns].reshape(-1, config.seq_len, config.n_features)
        return self.predict_windows_members(sequences, X[:, columns:] if self.n_static else None,
                                            n_members)

    @staticmethod
    def soft_vote(members: np.ndarray) -> np.ndarray:
        """``(N, C)`` mean of ``(k, N, C)``, summed member after member as the ensemble does."""
        total = np.zeros(members.shape[1:])
        for proba in members:
            total += proba
        return total / len(members)
