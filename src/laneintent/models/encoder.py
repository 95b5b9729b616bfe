"""The autoencoder and the static feature encoder as one scikit-learn transformer (paper §III-C).

:class:`SequenceEncoder` turns model inputs into classifier inputs: the LSTM encoding of the
window, followed by the static one-hot features unchanged (the static feature encoder, SFE:
the one-hot coding itself is done by ``preprocess``). Being a transformer, it serves both
encoder placements of the MCBE:

``per_learner`` (Algorithm 1, the authors' code)
    ``Pipeline([("encoder", SequenceEncoder(...)), ("svm", make_svm(...))])`` is the base
    estimator of :class:`~laneintent.models.ensemble.MultiClassBalancingEnsemble`, so every member
    trains its own autoencoder on its own bag.
``shared``
    One encoder, fitted once on all training windows (:func:`~laneintent.models.training.
    fit_autoencoder` + :meth:`SequenceEncoder.from_autoencoder`, or :meth:`SequenceEncoder.fit`);
    the ensemble of SVMs is fitted on its output.

Input layout (:func:`flatten_windows`): one row per window, ``(N, T·F + S)`` float32, the
sequence flattened time-major (column ``t·F + f`` = feature ``f`` at step ``t``, oldest step
first) followed by the ``S = n_static`` static columns. Without static columns a
``(N, T, F)`` array is accepted as well. Output: ``(N, E + S)``, the encoding then the static
columns.
"""

from __future__ import annotations

import copy
import dataclasses
from collections.abc import Mapping
from typing import Any

import numpy as np
import torch
from sklearn.base import BaseEstimator, TransformerMixin
from sklearn.utils import check_random_state
from sklearn.utils.validation import check_is_fitted, validate_data

from laneintent.config import AutoencoderConfig, TrainingConfig
from laneintent.models.autoencoder import LSTMAutoencoder, LSTMEncoder
from laneintent.models.scaling import ZScoreScaler
from laneintent.models.training import (
    TrainingHistory,
    encode_sequences,
    fit_autoencoder,
)

_CONFIG_PARAMS: dict[str, type] = {
    "autoencoder": AutoencoderConfig,
    "training": TrainingConfig,
    "autoencoder_config_": AutoencoderConfig,
    "training_config_": TrainingConfig,
}


def flatten_windows(sequences: np.ndarray, static: np.ndarray | None = None) -> np.ndarray:
    """Model input rows ``(N, T·F + S)`` float32 from windows ``(N, T, F)`` and ``(N, S)``.

    The layout :class:`SequenceEncoder` reads: each window flattened time-major, then its
    static one-hot features (none when ``static`` is ``None``).
    """
    sequences = np.asarray(sequences, dtype=np.float32)
    if sequences.ndim != 3:
        raise ValueError(f"expected sequences of shape (N, T, F), got {sequences.shape}")
    flat = sequences.reshape(sequences.shape[0], -1)
    if static is None:
        return np.ascontiguousarray(flat)
    static = np.asarray(static, dtype=np.float32)
    if static.ndim != 2 or static.shape[0] != sequences.shape[0]:
        raise ValueError(f"expected static features of shape ({sequences.shape[0]}, S), "
                         f"got {static.shape}")
    return np.hstack([flat, static])


def checked_windows(sequences: np.ndarray, static: np.ndarray | None,
                    config: AutoencoderConfig, n_static: int) -> tuple[np.ndarray, np.ndarray]:
    """``(sequences, static)`` as float32 after checking them against ``config``: windows
    ``(N, T, F)``, static columns ``(N, n_static)`` (``None``: no static columns), all finite.

    The one input check of every path that encodes windows (the encoder, the batched members).
    """
    sequences = np.asarray(sequences, dtype=np.float32)
    if sequences.ndim != 3 or sequences.shape[1:] != (config.seq_len, config.n_features):
        raise ValueError(f"expected sequences of shape (N, {config.seq_len}, "
                         f"{config.n_features}), got {sequences.shape}")
    static = (np.zeros((len(sequences), 0), dtype=np.float32) if static is None
              else np.asarray(static, dtype=np.float32))
    if static.shape != (len(sequences), n_static):
        raise ValueError(f"expected static features of shape ({len(sequences)}, "
                         f"{n_static}), got {static.shape}")
    if not (np.isfinite(sequences).all() and np.isfinite(static).all()):
        raise ValueError("Input X contains NaN or infinity.")
    return sequences, static


class SequenceEncoder(TransformerMixin, BaseEstimator):
    """LSTM-autoencoder encoding of windows, with the static features appended.

    ``fit`` trains an :class:`~laneintent.models.LSTMAutoencoder` on the windows of ``X``
    (z-scored with their own statistics, Huber loss, early stopping; see
    :func:`~laneintent.models.training.fit_autoencoder`); ``transform`` returns the encoder's output
    followed by the static columns. Only the encoder half is kept after fitting, as only it
    is used for prediction (paper §III-C).

    Parameters
    ----------
    autoencoder : AutoencoderConfig or None, default=None
        Architecture; ``None`` = ``AutoencoderConfig()`` (20 x 36 windows, E = 64).
    training : TrainingConfig or None, default=None
        Training loop settings; ``None`` = ``TrainingConfig()`` (the paper's).
    n_static : int, default=0
        Number of static columns after the flattened window (7 for AE-SVM★, 0 for AE-SVM).
    random_state : int, RandomState or None, default=None
        Seeds weight initialisation, validation split and batch order.
    progress : bool, default=False
        Show the training progress bar.
    initial_checkpoint : str or None, default=None
        Path of an autoencoder checkpoint (``train_ae``'s ``autoencoder.safetensors``) to
        fine-tune instead of training from random weights; its z-score statistics are kept.
        The per-learner MCBE uses it so that each member adapts the shared encoding to its
        own bag in a few epochs instead of learning one from scratch.
    max_windows : int, default=0
        Train on a random subset of at most this many windows of ``X`` (0 = all).

    Attributes
    ----------
    encoder_ : LSTMEncoder
        The trained encoder (CPU, eval mode).
    scaler_ : ZScoreScaler
        Statistics of the training windows.
    history_ : TrainingHistory or None
        Per-epoch losses of the fit.
    autoencoder_config_, training_config_ : AutoencoderConfig, TrainingConfig
        The resolved configurations.
    n_features_in_ : int
        ``T·F + n_static``.
    """

    def __init__(
        self,
        autoencoder: AutoencoderConfig | None = None,
        training: TrainingConfig | None = None,
        *,
        n_static: int = 0,
        random_state: int | np.random.RandomState | None = None,
        progress: bool = False,
        initial_checkpoint: str | None = None,
        max_windows: int = 0,
    ) -> None:
        self.autoencoder = autoencoder
        self.training = training
        self.n_static = n_static
        self.random_state = random_state
        self.progress = progress
        self.initial_checkpoint = initial_checkpoint
        self.max_windows = max_windows

    # -- construction ---------------------------------------------------------------------

    @classmethod
    def from_autoencoder(
        cls,
        model: LSTMAutoencoder,
        scaler: ZScoreScaler,
        *,
        n_static: int = 0,
        training: TrainingConfig | None = None,
        history: TrainingHistory | None = None,
    ) -> SequenceEncoder:
        """A fitted encoder from an autoencoder trained elsewhere (``shared`` placement).

        ``training`` only matters for the device ``transform`` runs on.
        """
        encoder = cls(autoencoder=model.config, training=training, n_static=n_static)
        encoder._set_fitted(copy.deepcopy(model.encoder), scaler, history)
        return encoder

    def _set_fitted(
        self, module: LSTMEncoder, scaler: ZScoreScaler, history: TrainingHistory | None
    ) -> None:
        config = self.autoencoder or AutoencoderConfig()
        if scaler.n_features != config.n_features:
            raise ValueError(f"scaler has {scaler.n_features} features, the autoencoder "
                             f"{config.n_features}")
        self.autoencoder_config_ = config
        self.training_config_ = self.training or TrainingConfig()
        self.encoder_ = module.cpu().eval()
        self.scaler_ = scaler
        self.history_ = history
        self.n_features_in_ = config.seq_len * config.n_features + self._n_static()

    def with_static_columns(self, n_static: int) -> SequenceEncoder:
        """This fitted encoder for rows with ``n_static`` static columns: a copy with the same
        module, statistics and history.

        ``fit`` and the encoding read only the sequence columns, so the copy is the encoder a
        fit with ``n_static`` on the same windows would give (the per-learner members of the
        two static settings, :func:`laneintent.experiments.ae_svm.refit_for_static_setting`).
        """
        check_is_fitted(self, "encoder_")
        other = copy.deepcopy(self)
        other.n_static = n_static
        other.n_features_in_ = (other.autoencoder_config_.seq_len
                                * other.autoencoder_config_.n_features + other._n_static())
        return other

    # -- scikit-learn API -------------------------------------------------------------------

    def _n_static(self) -> int:
        if not isinstance(self.n_static, (int, np.integer)) or self.n_static < 0:
            raise ValueError(f"n_static must be an integer >= 0, got {self.n_static!r}")
        return int(self.n_static)

    def _split(self, X: Any, *, reset: bool) -> tuple[np.ndarray, np.ndarray]:
        """``X`` → sequences ``(N, T, F)`` and static ``(N, S)``, validated."""
        config = (self.autoencoder or AutoencoderConfig()) if reset else (
            self.autoencoder_config_
        )
        n_static = self._n_static()
        sequence_columns = config.seq_len * config.n_features
        if getattr(X, "ndim", None) == 3:
            if n_static:
                raise ValueError(f"3-D input has no static columns but n_static={n_static}; "
                                 "pass flatten_windows(sequences, static)")
            X = np.asarray(X).reshape(X.shape[0], -1)
        X = validate_data(self, X, reset=reset, dtype=np.float32)
        if reset and X.shape[1] != sequence_columns + n_static:
            raise ValueError(
                f"expected {sequence_columns + n_static} columns ({config.seq_len} steps x "
                f"{config.n_features} features + {n_static} static), got {X.shape[1]}"
            )
        sequences = X[:, :sequence_columns].reshape(-1, config.seq_len, config.n_features)
        return sequences, X[:, sequence_columns:]

    def fit(
        self, X: Any, y: Any = None, groups: np.ndarray | None = None
    ) -> SequenceEncoder:
        """Train the autoencoder on the windows of ``X`` (``(N, T·F + S)`` or ``(N, T, F)``).

        ``y`` is ignored (the autoencoder is unsupervised); ``groups`` ``(N,)`` (vehicle ids)
        keeps validation windows on vehicles not trained on.
        """
        sequences, _ = self._split(X, reset=True)
        random_state = self.random_state
        seed = (
            int(random_state)
            if isinstance(random_state, (int, np.integer))
            else int(check_random_state(random_state).randint(np.iinfo(np.int32).max))
        )
        config = self.autoencoder or AutoencoderConfig()
        training = self.training or TrainingConfig()
        if self.max_windows and len(sequences) > self.max_windows:
            chosen = np.sort(np.random.default_rng(seed).choice(
                len(sequences), size=self.max_windows, replace=False))
            sequences = sequences[chosen]
            groups = None if groups is None else np.asarray(groups)[chosen]
        initial = None
        if self.initial_checkpoint is not None:
            from laneintent.models.checkpoints import load_autoencoder

            model, scaler, _ = load_autoencoder(self.initial_checkpoint)
            initial = (model, scaler)
        model, scaler, history = fit_autoencoder(
            sequences, config, training, seed, groups=groups, progress=self.progress,
            initial=initial,
        )
        self._set_fitted(model.encoder, scaler, history)
        return self

    def transform(self, X: Any) -> np.ndarray:
        """``(N, E + S)`` float32: encodings of the windows, then the static columns."""
        check_is_fitted(self, "encoder_")
        sequences, static = self._split(X, reset=False)
        return self._encode_checked(sequences, static, self.training_config_.device)

    def encode(self, sequences: np.ndarray, static: np.ndarray | None = None, *,
               device: torch.device | None = None) -> np.ndarray:
        """``transform(flatten_windows(sequences, static))`` for windows already in shape.

        The same values, without scikit-learn's input validation, which costs more than the
        LSTM itself for one window (the predictor's one-vehicle path). Shapes and finiteness
        are still checked.

        Parameters
        ----------
        sequences
            ``(N, T, F)`` windows in original units.
        static
            ``(N, S)`` static columns, ``S = n_static``; ``None`` when ``n_static = 0``.
        device
            Where to run the encoder; ``None`` = ``training.device`` (resolved per call).

        Returns
        -------
        ndarray of shape (N, E + S), float32
        """
        check_is_fitted(self, "encoder_")
        config = self.autoencoder_config_
        n_static = self._n_static()
        sequences, static = checked_windows(sequences, static, config, n_static)
        return self._encode_checked(sequences, static,
                                    self.training_config_.device if device is None else device)

    def _encode_checked(self, sequences: np.ndarray, static: np.ndarray,
                        device: str | torch.device) -> np.ndarray:
        """Encodings of validated ``(N, T, F)`` windows, then the ``(N, S)`` static columns."""
        encodings = encode_sequences(self.encoder_, self.scaler_, sequences, device=device)
        return np.hstack([encodings, static]).astype(np.float32, copy=False)

    def get_feature_names_out(self, input_features: Any = None) -> np.ndarray:
        """``encoding0 … encoding{E-1}`` followed by the static columns' names."""
        check_is_fitted(self, "encoder_")
        n_static = self._n_static()
        names = [f"encoding{i}" for i in range(self.autoencoder_config_.embedding)]
        if input_features is None:
            input_features = getattr(self, "feature_names_in_", None)
        if input_features is not None and n_static:
            names += [str(name) for name in list(input_features)[-n_static:]]
        else:
            names += [f"static{j}" for j in range(n_static)]
        return np.asarray(names, dtype=object)

    # -- persistence without pickle: plain arrays and dicts (skops, joblib) -----------------

    def __getstate__(self) -> dict[str, Any]:
        state = dict(super().__getstate__())
        for key in _CONFIG_PARAMS:
            if dataclasses.is_dataclass(state.get(key)):
                state[key] = dataclasses.asdict(state[key])
        if isinstance(state.get("encoder_"), torch.nn.Module):
            state["encoder_"] = {
                name: tensor.detach().cpu().numpy().copy()
                for name, tensor in state["encoder_"].state_dict().items()
            }
        if isinstance(state.get("scaler_"), ZScoreScaler):
            scaler = state["scaler_"]
            state["scaler_"] = {"mean": scaler.mean.copy(), "scale": scaler.scale.copy()}
        if isinstance(state.get("history_"), TrainingHistory):
            # Without the wall clock: a saved ensemble is a DVC output compared byte for byte
            # (a per-learner member's clock made every run's archive differ); clocks go to
            # data/timings. A loaded history has seconds 0.
            state["history_"] = state["history_"].to_dict()
            del state["history_"]["seconds"]
        return state

    def __setstate__(self, state: Mapping[str, Any]) -> None:
        state = dict(state)
        for key, config_type in _CONFIG_PARAMS.items():
            if isinstance(state.get(key), Mapping):
                state[key] = config_type(**state[key])
        if isinstance(state.get("scaler_"), Mapping):
            state["scaler_"] = ZScoreScaler(**state["scaler_"])
        if isinstance(state.get("history_"), Mapping):
            state["history_"] = TrainingHistory.from_dict(state["history_"])
        if isinstance(state.get("encoder_"), Mapping):
            module = LSTMEncoder(state["autoencoder_config_"])
            module.load_state_dict(
                {name: torch.from_numpy(np.array(value)) for name, value in
                 state["encoder_"].items()}
            )
            state["encoder_"] = module.eval()
        super().__setstate__(state)
