"""The paper's undersampling protocol for its comparison models (paper §IV-A).

Table "Baseline performance by adopted metrics" compares V-CNN, SP-LSTM, SP-CNN, AE-SVM and
AE-SVM★ "using the data selection strategies found in prior works":

1. both sites combined (:class:`laneintent.data.windows.io.WindowSet`);
2. a "sparse" amount of lane changes: of the LC windows taken every frame before a lane change
   (TTLC 0.1, 0.2, ... s), only those with TTLC ``0.1 + k · stride / 10`` s are kept
   (:func:`sparse_lc_mask`; every event keeps its window closest to the change);
3. training and test set (the vehicle-disjoint split of ``preprocess``) balanced by removing LK
   windows at random until the LK count equals the mean count of the LC classes — the size of
   an MCBE bag's LK subset (Algorithm 1) and the authors' balanced test set
   (:func:`undersample`, by :func:`laneintent.data.split.balance`); the removed LK windows are
   kept aside;
4. every model trained on the balanced training set: the networks with cross-entropy by the
   shared loop (:func:`fit_network`), AE-SVM/AE-SVM★ as one autoencoder + one SVM
   (:func:`fit_ae_svms`);
5. scored on the balanced test set with the adopted measures (precision, recall with critical
   FNs, F1) and multiclass accuracy, and on the removed LK windows with their recall ("LK Rec.",
   :func:`score_model`).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from torch import nn

from laneintent.config import BaselinesConfig, EvaluateConfig, TrainingConfig
from laneintent.data.labels import LK, N_CLASSES
from laneintent.data.split import balance, rng_for
from laneintent.data.windows.io import WindowSet
from laneintent.errors import DataError
from laneintent.evaluation.summary import bootstrap_summary, classification_summary
from laneintent.models.baselines import SocialPoolingCNN, SocialPoolingLSTM, VanillaCNN
from laneintent.models.encoder import SequenceEncoder
from laneintent.models.scaling import ZScoreScaler
from laneintent.models.svm import make_svm
from laneintent.models.training import (
    TrainingHistory,
    encode_sequences,
    fit_autoencoder,
    seeded_torch,
    split_validation,
    train_model,
)

NETWORKS = ("V-CNN", "SP-LSTM", "SP-CNN")
"""The baseline networks, in the paper's table order."""
AE_SVMS = ("AE-SVM", "AE-SVM*")
"""The single-learner autoencoder SVMs: encoding only, and encoding ‖ static features."""
PROTOCOL_PARTS = ("networks", "ae_svms")
"""The parts :func:`run_protocol` can run apart: the networks, and the AE-SVMs."""

Log = Callable[[str], None]


def derive_seed(seed: int, *keys: str | int) -> int:
    """A 31-bit seed for one purpose (``keys``), from the one ``base.seed``."""
    return int(rng_for(seed, *keys).integers(2**31 - 1))


# ---------------------------------------------------------------------------------------------
# Data selection


def sparse_lc_mask(labels: np.ndarray, ttlc: np.ndarray, stride_frames: int) -> np.ndarray:
    """Windows kept by the "sparse" LC collection: ``(N,)`` bool.

    Every LK window is kept; an LC window only when its TTLC in frames is
    ``1 + k · stride_frames`` (``k ≥ 0``), i.e. one window per ``stride_frames`` frames of each
    lane change's approach, starting with the one just before the change. ``stride_frames = 1``
    keeps everything.
    """
    if stride_frames < 1:
        raise ValueError(f"stride_frames must be >= 1, got {stride_frames}")
    labels = np.asarray(labels)
    frames = np.rint(np.asarray(ttlc, dtype=np.float64) * 10).astype(np.int64)
    return (labels == LK) | ((frames - 1) % stride_frames == 0)


def undersample_split(labels: np.ndarray, ttlc: np.ndarray, lc_stride_frames: int,
                      rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """The protocol's data selection of one split: sparse LC windows, then LK undersampling.

    Returns ``(kept, removed)``, sorted positions into ``labels`` (``(N,)`` codes; ``ttlc``
    ``(N,)`` s): the balanced set, and the LK windows removed to balance it. LC windows off the
    sparse stride are in neither.
    """
    candidates = np.flatnonzero(sparse_lc_mask(labels, ttlc, lc_stride_frames))
    kept, removed = balance(np.asarray(labels)[candidates], rng)
    return candidates[kept], candidates[removed]


@dataclass(frozen=True)
class Undersampled:
    """The sets of the undersampling protocol.

    ``train``/``test``: the balanced sets; ``removed_train``/``removed_test``: the LK windows
    discarded from them, kept aside for "LK Rec."; ``sparse_lc_dropped``: LC windows per split
    left out by the sparse collection.
    """

    train: WindowSet
    test: WindowSet
    removed_train: WindowSet
    removed_test: WindowSet
    sparse_lc_dropped: dict[str, int]

    def summary(self) -> dict[str, object]:
        """Class counts of the sets, for the metrics file."""
        return {
            "train": self.train.class_counts(),
            "test": self.test.class_counts(),
            "removed_lk": {"train": len(self.removed_train), "test": len(self.removed_test)},
            "sparse_lc_dropped": dict(self.sparse_lc_dropped),
        }


def undersample(train: WindowSet, test: WindowSet, lc_stride_frames: int,
                seed: int) -> Undersampled:
    """:func:`undersample_split` of the training and the test windows (one stream each)."""
    sets: dict[str, tuple[WindowSet, WindowSet]] = {}
    dropped: dict[str, int] = {}
    for name, windows in (("train", train), ("test", test)):
        kept, removed = undersample_split(windows.labels, windows.ttlc, lc_stride_frames,
                                          rng_for(seed, "baselines", "undersample", name))
        sets[name] = (windows.take(kept), windows.take(removed))
        dropped[name] = int(np.sum(~sparse_lc_mask(windows.labels, windows.ttlc,
                                                   lc_stride_frames)))
    return Undersampled(sets["train"][0], sets["test"][0], sets["train"][1], sets["test"][1],
                        dropped)


# ---------------------------------------------------------------------------------------------
# Models


def build_network(name: str, config: BaselinesConfig) -> nn.Module:
    """An untrained baseline network by its table name (:data:`NETWORKS`)."""
    if name == "V-CNN":
        return VanillaCNN(config.vcnn)
    if name == "SP-LSTM":
        return SocialPoolingLSTM(config.sp_lstm)
    if name == "SP-CNN":
        return SocialPoolingCNN(config.sp_cnn)
    raise ValueError(f"unknown network {name!r} (expected one of {NETWORKS})")


@dataclass
class NetworkClassifier:
    """A trained network with the z-score statistics of its training windows."""

    model: nn.Module
    scaler: ZScoreScaler
    history: TrainingHistory
    device: str = "auto"

    def predict_proba(self, sequences: np.ndarray) -> np.ndarray:
        """Windows ``(N, T, 36)`` in original units → class probabilities ``(N, 3)``."""
        if len(sequences) == 0:
            return np.zeros((0, N_CLASSES))
        logits = encode_sequences(self.model, self.scaler, sequences, device=self.device)
        return torch.softmax(torch.from_numpy(logits).double(), dim=1).numpy()


def fit_network(
    build: Callable[[], nn.Module],
    sequences: np.ndarray,
    labels: np.ndarray,
    groups: np.ndarray,
    config: TrainingConfig,
    seed: int,
    *,
    progress: bool = False,
    description: str = "network",
) -> NetworkClassifier:
    """Train a classifier network with cross-entropy by the shared loop (paper §IV-A).

    Parameters
    ----------
    build
        Makes the untrained module (called with torch seeded, so weights are reproducible).
    sequences
        ``(N, T, 36)`` training windows in original units; z-scored with their own statistics.
    labels
        ``(N,)`` label codes.
    groups
        ``(N,)`` vehicle codes: ``config.validation_fraction`` of the vehicles is held out for
        early stopping.
    config
        The loop's settings (AdamW, paper lr 1e-4, clip 0.25, batch 256, patience).
    seed
        Fans out to the validation split, the weight initialisation and the batch order.
    """
    split_seed, init_seed, loop_seed = (
        int(s.generate_state(1)[0]) for s in np.random.SeedSequence(seed).spawn(3)
    )
    scaler = ZScoreScaler.fit(sequences)
    scaled = scaler.transform(sequences)
    targets = np.asarray(labels, dtype=np.int64)
    train_index, val_index = split_validation(len(scaled), config.validation_fraction,
                                              split_seed, groups)
    if len(train_index) % config.batch_size == 1 and len(train_index) > 1:
        # BatchNorm cannot normalise a final mini-batch of one window: leave one out.
        train_index = train_index[:-1]
    with seeded_torch(init_seed, torch.device("cpu")):
        model = build()
    val_x = scaled[val_index] if len(val_index) else None
    val_y = targets[val_index] if len(val_index) else None
    history = train_model(model, nn.CrossEntropyLoss(), scaled[train_index],
                          targets[train_index], config, loop_seed, val_inputs=val_x,
                          val_targets=val_y, progress=progress, description=description)
    return NetworkClassifier(model, scaler, history, config.device)


@dataclass
class AESVMs:
    """AE-SVM and AE-SVM★: one autoencoder, an SVM on its encoding, one on encoding ‖ static."""

    encoder: SequenceEncoder
    svm: Any
    svm_static: Any
    history: TrainingHistory

    def encode(self, sequences: np.ndarray) -> np.ndarray:
        """``(N, T, 36)`` → encodings ``(N, E)``."""
        if len(sequences) == 0:
            return np.zeros((0, self.encoder.autoencoder_config_.embedding), dtype=np.float32)
        return self.encoder.transform(sequences)

    def predict_proba(self, encodings: np.ndarray, static: np.ndarray | None) -> np.ndarray:
        """``(N, 3)`` probabilities of AE-SVM (``static`` None) or AE-SVM★ (``(N, 7)``)."""
        if static is None:
            return aligned_proba(self.svm, encodings)
        return aligned_proba(self.svm_static, np.hstack([encodings, static]))


def aligned_proba(estimator: Any, X: np.ndarray, **predict_options: Any) -> np.ndarray:
    """``estimator.predict_proba(X, **predict_options)`` with one column per label code ``(N, 3)``.

    A class missing from the training set (e.g. no LCR on I-80) gets probability 0. The one
    label-code alignment of the experiments (the imbalance comparators pass ``n_members``).
    """
    if len(X) == 0:
        return np.zeros((0, N_CLASSES))
    proba = np.asarray(estimator.predict_proba(X, **predict_options), dtype=np.float64)
    out = np.zeros((proba.shape[0], N_CLASSES))
    out[:, np.asarray(estimator.classes_, dtype=np.int64)] = proba
    return out


def fit_ae_svms(train: WindowSet, config: BaselinesConfig, seed: int, *,
                progress: bool = False) -> AESVMs:
    """AE-SVM and AE-SVM★ as single learners on the balanced training set.

    One autoencoder (``config.encoder``, ``config.encoder_training``) is trained on the
    training windows; it never sees the static features, so AE-SVM★ — the same encoder with the
    7 static columns appended (:class:`~laneintent.models.encoder.SequenceEncoder` with
    ``n_static=7``) — shares it. Each SVM is ``make_svm(config.svm...)``.
    """
    ae_seed, svm_seed = derive_seed(seed, "ae"), derive_seed(seed, "svm")
    model, scaler, history = fit_autoencoder(
        train.sequences, config.encoder, config.encoder_training, ae_seed,
        groups=train.vehicles, progress=progress)
    encoder = SequenceEncoder.from_autoencoder(model, scaler, training=config.encoder_training,
                                               history=history)
    encodings = encoder.transform(train.sequences)

    def svm() -> Any:
        return make_svm(config.svm.kind, C=config.svm.C,
                        calibration_cv=config.svm.calibration_cv, random_state=svm_seed)

    plain = svm().fit(encodings, train.labels)
    with_static = svm().fit(np.hstack([encodings, train.static]), train.labels)
    return AESVMs(encoder, plain, with_static, history)


# ---------------------------------------------------------------------------------------------
# Scoring


def score_model(
    proba_test: np.ndarray,
    test: WindowSet,
    proba_removed: Mapping[str, np.ndarray],
    settings: EvaluateConfig,
    seed: int,
) -> dict[str, object]:
    """The table's measures of one model, plus the multiclass ones and bootstrap intervals.

    ``precision``, ``recall``, ``f1`` (adopted measures, critical FNs), ``accuracy``
    (multiclass, balanced test set) and ``lk_recall`` — the share of all removed LK windows
    (``proba_removed``: split name → ``(n, 3)`` probabilities) predicted LK; by split in
    ``lk_recall_by_split``.
    """
    summary = classification_summary(test.labels, proba_test, test.ttlc, settings)
    adopted = summary["adopted"]
    predicted_lk = {name: int(np.sum(p.argmax(axis=1) == LK)) for name, p in
                    proba_removed.items()}
    n_removed = {name: len(p) for name, p in proba_removed.items()}
    total = sum(n_removed.values())
    return {
        "precision": adopted["precision"],
        "recall": adopted["recall"],
        "f1": adopted["f1"],
        "accuracy": adopted["accuracy"],
        "lk_recall": sum(predicted_lk.values()) / total if total else 0.0,
        "lk_recall_by_split": {name: predicted_lk[name] / n if n else 0.0
                               for name, n in n_removed.items()},
        "adopted": adopted,
        "multiclass": summary["multiclass"],
        "confusion": summary["confusion"],
        "bootstrap": bootstrap_summary(test.labels, proba_test, test.ttlc, test.vehicles,
                                       settings, seed),
    }


def run_protocol(train_windows: WindowSet, test_windows: WindowSet, config: BaselinesConfig,
                 measures: EvaluateConfig, seed: int, *, progress: bool = False,
                 log: Log | None = None,
                 parts: Sequence[str] = PROTOCOL_PARTS) -> dict[str, object]:
    """The protocol on the training and test windows of all sites, combined.

    ``measures``: the critical TTLC and the bootstrap settings (the ``evaluate`` section).
    ``parts``: which of :data:`PROTOCOL_PARTS` to run (``"networks"``: :data:`NETWORKS`,
    ``"ae_svms"``: :data:`AE_SVMS`). Every model has its own seeds, so a part run alone
    scores its models as the whole protocol does: the ``baselines`` stage runs the parts
    in separate processes and joins them with :func:`join_protocol_parts`.

    Returns what ``metrics/baselines.json`` holds: ``{"protocol": class counts of the sets,
    "models": {table name: measures}}`` for the models of the parts run (``AE-SVM*`` =
    AE-SVM★), each with its training time ``fit_s`` (AE-SVM and AE-SVM★ share one
    autoencoder, whose time both carry).
    """
    unknown = sorted(set(parts) - set(PROTOCOL_PARTS))
    if unknown or not parts:
        raise ValueError(f"protocol parts: expected some of {PROTOCOL_PARTS}, got {parts!r}")
    sets = undersample(train_windows, test_windows, config.lc_stride_frames, seed)
    protocol = {"lc_stride_frames": config.lc_stride_frames, **sets.summary()}
    train, test = sets.train, sets.test
    removed = {"train": sets.removed_train, "test": sets.removed_test}
    for name, part in (("train", train), ("test", test)):
        counts = part.class_counts()
        if counts["LK"] == 0 or counts["LCL"] + counts["LCR"] == 0:
            raise DataError(f"baselines: the balanced {name} set needs LK and LC windows, "
                            f"got {counts}")
    score_seed = derive_seed(seed, "baselines", "bootstrap")
    models: dict[str, object] = {}

    def note(message: str) -> None:
        if log is not None:
            log(message)

    for name in NETWORKS if "networks" in parts else ():
        started = time.perf_counter()
        classifier = fit_network(
            lambda name=name: build_network(name, config), train.sequences, train.labels,
            train.vehicles, config.training, derive_seed(seed, "baselines", name),
            progress=progress, description=name)
        scores = score_model(classifier.predict_proba(test.sequences), test,
                             {k: classifier.predict_proba(v.sequences) for k, v in removed.items()},
                             measures, score_seed)
        scores["epochs"] = len(classifier.history.train_loss)
        scores["fit_s"] = round(time.perf_counter() - started, 2)
        models[name] = scores
        note(f"{name}: F1 {scores['f1']:.3f}, accuracy {scores['accuracy']:.3f}, "
             f"LK recall {scores['lk_recall']:.3f} ({scores['fit_s']} s)")

    if "ae_svms" not in parts:
        return {"protocol": protocol, "models": models}
    started = time.perf_counter()
    ae = fit_ae_svms(train, config, derive_seed(seed, "baselines", "AE-SVM"), progress=progress)
    encoded_test = ae.encode(test.sequences)
    encoded_removed = {k: (ae.encode(v.sequences), v.static) for k, v in removed.items()}
    fit_s = time.perf_counter() - started
    for name, use_static in zip(AE_SVMS, (False, True), strict=True):
        scores = score_model(
            ae.predict_proba(encoded_test, test.static if use_static else None), test,
            {k: ae.predict_proba(z, s if use_static else None)
             for k, (z, s) in encoded_removed.items()},
            measures, score_seed)
        scores["encoder_epochs"] = len(ae.history.train_loss)
        scores["fit_s"] = round(fit_s, 2)
        models[name] = scores
        note(f"{name}: F1 {scores['f1']:.3f}, accuracy {scores['accuracy']:.3f}, "
             f"LK recall {scores['lk_recall']:.3f}")
    return {"protocol": protocol, "models": models}


def join_protocol_parts(reports: Sequence[dict[str, object]]) -> dict[str, object]:
    """One :func:`run_protocol` report from those of its parts, models in table order.

    The parts must have built the same sets (the same windows, params and seed).
    """
    if not reports:
        raise ValueError("no protocol parts to join")
    protocol = reports[0]["protocol"]
    if any(report["protocol"] != protocol for report in reports[1:]):
        raise ValueError("protocol parts built different training or test sets")
    models: dict[str, object] = {}
    for report in reports:
        models.update(report["models"])  # type: ignore[arg-type]
    order = [*NETWORKS, *AE_SVMS]
    return {"protocol": protocol,
            "models": {name: models[name] for name in order if name in models}}
