"""The classifier-side model-building steps shared by ``train_mcbe``, ``evaluate``,
``generalize``, ``transfer`` and the :class:`~laneintent.predictor.Predictor`: one
implementation, called from each (the autoencoder of the ``shared`` placement is trained by
:mod:`laneintent.experiments.shared_ae`).

They work on a :class:`~laneintent.data.windows.io.WindowSet`, the modelling view of window files
(arrays only; :func:`~laneintent.data.windows.io.load_window_set`). The classifier input
is the AE encoding, optionally followed by the 7 static one-hot features (AE-SVM★, paper
§III-C "Static Feature Encoder").
"""

from __future__ import annotations

import copy
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from sklearn.base import clone

from laneintent.config import AETrainConfig, MCBEConfig
from laneintent.data.schema import N_STATIC_FEATURES
from laneintent.data.split import rng_for, seeded_balance
from laneintent.models.autoencoder import LSTMAutoencoder
from laneintent.models.encoder import SequenceEncoder, checked_windows, flatten_windows
from laneintent.models.ensemble import (
    MultiClassBalancingEnsemble,
    make_mcbe,
    random_state_params,
)
from laneintent.models.scaling import ZScoreScaler

if TYPE_CHECKING:
    from laneintent.data.windows.io import WindowSet


def balanced_test_index(labels: np.ndarray, seed: int, purpose: str = "test") -> np.ndarray:
    """Sorted rows of ``labels`` ``(N,)`` kept when LK is cut at random to the mean LC count.

    The authors' balanced test set: the ``kept`` of
    :func:`laneintent.data.split.seeded_balance`, seeded by ``seed`` and ``purpose``.
    """
    return seeded_balance(labels, seed, purpose)[0]


def balanced_test_set(windows: WindowSet, seed: int, purpose: str = "test") -> WindowSet:
    """``windows`` restricted to :func:`balanced_test_index`."""
    return windows.take(balanced_test_index(windows.labels, seed, purpose))


def shared_encoder(model: LSTMAutoencoder, scaler: ZScoreScaler, mcbe: MCBEConfig,
                   ae: AETrainConfig) -> SequenceEncoder:
    """The fitted encoder of the ``shared`` placement, passing static features through or not."""
    n_static = N_STATIC_FEATURES if mcbe.static_features else 0
    return SequenceEncoder.from_autoencoder(model, scaler, n_static=n_static,
                                            training=ae.training)


def load_shared_encoder(ae_dir: str | Path, mcbe: MCBEConfig,
                        ae: AETrainConfig) -> SequenceEncoder | None:
    """The ``train_ae`` encoder from ``<ae_dir>/autoencoder.safetensors`` for the ``shared``
    placement; ``None`` for ``per_learner`` (members carry their own encoders)."""
    if mcbe.encoder_placement != "shared":
        return None
    from laneintent.models.checkpoints import AUTOENCODER_FILE, load_autoencoder

    model, scaler, _ = load_autoencoder(Path(ae_dir) / AUTOENCODER_FILE)
    return shared_encoder(model, scaler, mcbe, ae)


def classifier_input(windows: WindowSet, mcbe: MCBEConfig,
                     encoder: SequenceEncoder | None) -> np.ndarray:
    """What the ensemble's members see.

    ``shared``: the encoding ``(N, E)`` (+ 7 static); ``per_learner``: the flat window rows
    ``(N, T·F)`` (+ 7 static) that each member's own encoder reads.
    """
    static = windows.static if mcbe.static_features else None
    rows = flatten_windows(windows.sequences, static)
    if mcbe.encoder_placement == "shared":
        if encoder is None:
            raise ValueError("the shared placement needs the trained encoder")
        return encoder.transform(rows)
    return rows


def fit_ensemble(windows: WindowSet, mcbe: MCBEConfig, ae: AETrainConfig,
                 encoder: SequenceEncoder | None, seed: int,
                 warm_start: str | Path | None = None, *,
                 progress: bool = False) -> MultiClassBalancingEnsemble:
    """Algorithm 1 on the training windows; ``encoder`` only for the ``shared`` placement,
    ``warm_start`` (the shared autoencoder checkpoint) for ``per_learner`` with
    ``per_learner.warm_start``; ``progress``: report the members as they are fitted."""
    ensemble = make_mcbe(mcbe, ae, random_state=int(rng_for(seed, "mcbe").integers(2**31 - 1)),
                         warm_start=None if warm_start is None else str(warm_start))
    return ensemble.fit(bag_input(ensemble, windows, mcbe, encoder), windows.labels,
                        progress=progress)


def bag_input(ensemble: MultiClassBalancingEnsemble, windows: WindowSet, mcbe: MCBEConfig,
              encoder: SequenceEncoder | None) -> np.ndarray:
    """:func:`classifier_input` of the rows in some bag of ``ensemble`` (unfitted, int seed);
    the other rows stay zero.

    ``fit`` reads only bag rows, and the bags hold every minority window but a fraction of
    the LK ones (5 members: about a third of the training windows), so the ``shared``
    placement encodes only those. ``per_learner`` input is the flat rows, built whole.
    """
    if mcbe.encoder_placement != "shared":
        return classifier_input(windows, mcbe, encoder)
    used = np.unique(np.concatenate(ensemble.planned_bags(windows.labels)))
    if len(used) == len(windows):
        return classifier_input(windows, mcbe, encoder)
    encoded = classifier_input(windows.take(used), mcbe, encoder)
    rows = np.zeros((len(windows), encoded.shape[1]), dtype=encoded.dtype)
    rows[used] = encoded
    return rows


def member_probabilities(ensemble: MultiClassBalancingEnsemble, windows: WindowSet,
                         mcbe: MCBEConfig, encoder: SequenceEncoder | None,
                         n_members: int | None = None) -> np.ndarray:
    """Per-member class probabilities ``(B, N, 3)`` for ``windows``."""
    return ensemble.predict_proba_members(classifier_input(windows, mcbe, encoder), n_members)


def refit_for_static_setting(fitted: MultiClassBalancingEnsemble, windows: WindowSet,
                             mcbe: MCBEConfig, ae: AETrainConfig,
                             warm_start: str | Path | None = None,
                             ) -> MultiClassBalancingEnsemble:
    """The per-learner ensemble :func:`fit_ensemble` fits on ``windows`` with ``mcbe``, built
    from ``fitted``: the same call with the other ``mcbe.static_features``, refitting only the
    members' SVMs.

    The two settings draw the same bags and member seeds (the seeds go to the members'
    ``random_state`` parameters by name, which do not change with the static setting), and a
    member's autoencoder reads only the sequence columns of its bag: it is the same module in
    both, so its fine-tuning is not repeated (:meth:`~laneintent.models.encoder.
    SequenceEncoder.with_static_columns`). Each SVM is fitted on its encoder's output for its
    bag, with the seeds of its direct fit. Equal to the direct fit member for member:
    ``tests/experiments/test_ae_svm.py``.
    """
    if mcbe.encoder_placement != "per_learner":
        raise ValueError("refit_for_static_setting is for the per_learner placement")
    template = make_mcbe(mcbe, ae, random_state=fitted.random_state,
                         warm_start=None if warm_start is None else str(warm_start)).estimator
    rows, labels = classifier_input(windows, mcbe, None), windows.labels
    if len(rows) != sum(fitted.class_counts_):
        raise ValueError(f"fitted on {sum(fitted.class_counts_)} windows, given {len(rows)}")
    members = []
    for old, bag in zip(fitted.estimators_, fitted.bags_, strict=True):
        member = clone(template)
        member.set_params(**random_state_params(old))
        encoder = old.named_steps["encoder"].with_static_columns(
            member.named_steps["encoder"].n_static)
        member.set_params(encoder=encoder)
        member.named_steps["svm"].fit(encoder.transform(rows[bag]), labels[bag])
        members.append(member)
    ensemble = clone(fitted).set_params(estimator=template)
    for name, value in vars(fitted).items():
        if name.endswith("_") and not name.startswith("_"):  # the fitted attributes
            setattr(ensemble, name, copy.copy(value))
    ensemble.estimator_ = clone(template)
    ensemble.estimators_ = members
    ensemble.n_features_in_ = rows.shape[1]
    return ensemble


def member_probabilities_of_settings(ensembles: Sequence[MultiClassBalancingEnsemble],
                                     windows: WindowSet, configs: Sequence[MCBEConfig],
                                     ) -> list[np.ndarray]:
    """:func:`member_probabilities` ``(B, N, 3)`` of per-learner ensembles whose members
    share their encoders (:func:`refit_for_static_setting`), one per ``configs`` entry: the
    windows are encoded once, and each ensemble's SVMs score the encodings with their own
    static columns. Ensembles without a batched scorer, or with other encoders, are scored
    on their own."""
    scorers = [ensemble.batched_scorer() for ensemble in ensembles]
    first = scorers[0]
    if first is None or any(scorer is None or not first.encoders.same_encoders(scorer.encoders)
                            for scorer in scorers[1:]):
        return [member_probabilities(ensemble, windows, config, None)
                for ensemble, config in zip(ensembles, configs, strict=True)]
    sequences, _ = checked_windows(windows.sequences, None, first.encoders.config, 0)
    encodings = first.encoders.encode(sequences)
    out = []
    for scorer, config in zip(scorers, configs, strict=True):
        static = (windows.static if config.static_features
                  else np.zeros((len(windows), 0)))
        out.append(scorer.score_encodings(encodings, np.asarray(static, dtype=np.float32)))
    return out
