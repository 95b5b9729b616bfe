"""Cross-site generalization (paper §IV-B): train on one site, score on the other.

Per direction (:data:`DIRECTIONS`: US-101 → I-80 and I-80 → US-101) the ``train_ae`` and
``train_mcbe`` code paths (:mod:`laneintent.experiments.shared_ae`,
:mod:`laneintent.experiments.ae_svm`) are run on the source site's training windows and the
target site's windows are scored, balanced as the ``evaluate`` stage balances its test set.
Keyed like the paper's tables "US-101 model on I80 data" and "I80 model on US-101 data":
AE-SVM, AE-SVM<k>, AE-SVM★ (``AE-SVM*``) and AE-SVM<k>★, with 95 % bootstrap intervals over
target vehicles. What ``metrics/generalize.json`` holds.
"""

from __future__ import annotations

import tempfile
from collections.abc import Callable
from dataclasses import replace
from functools import partial
from pathlib import Path

import numpy as np

from laneintent.config import AETrainConfig, EvaluateConfig, GeneralizeConfig, MCBEConfig
from laneintent.data.windows.io import WindowSet
from laneintent.evaluation.summary import bootstrap_summary, classification_summary, ensemble_proba
from laneintent.experiments.ae_svm import (
    balanced_test_set,
    fit_ensemble,
    member_probabilities,
    member_probabilities_of_settings,
    refit_for_static_setting,
    shared_encoder,
)
from laneintent.experiments.parallel import run_parts
from laneintent.experiments.shared_ae import train_autoencoder
from laneintent.models.checkpoints import save_autoencoder

DIRECTIONS: tuple[tuple[str, str], ...] = (("us101", "i80"), ("i80", "us101"))
"""(source, target) site pairs of the paper, in the order they are run and reported (the
default ``generalize.pair``)."""

Log = Callable[[str], None]
LoadWindows = Callable[[str, str | None], WindowSet]
"""``load(site, split)``: the windows of one site, ``split`` ``"train"``, ``"test"`` or
``None`` (all), as :func:`laneintent.data.windows.io.load_window_set` reads them."""


def cross_site_scores(train: WindowSet, test: WindowSet, ae: AETrainConfig, mcbe: MCBEConfig,
                      evaluate: EvaluateConfig, n_estimators: int, seed: int, *,
                      progress: bool = True, log: Log | None = None,
                      label: str = "") -> dict[str, object]:
    """One direction: models trained on ``train``, scored on the (balanced) ``test`` windows.

    Parameters
    ----------
    train
        The source site's training windows.
    test
        The target site's windows, already balanced (:func:`balanced_test_set`).
    ae, mcbe, evaluate
        The ``train_ae``, ``mcbe`` and ``evaluate`` sections; ``mcbe.n_estimators`` and
        ``mcbe.static_features`` are replaced by ``n_estimators`` and both settings.
    n_estimators
        k: the ensemble size of AE-SVM<k> (its first member alone is AE-SVM).
    seed
        ``base.seed``: the autoencoder, the ensembles and the bootstrap are seeded from it.
    progress
        Show the autoencoder's progress bar.
    log
        Receives one line per model (``label`` first).

    Returns
    -------
    dict
        ``test_windows`` (class counts) and, per model name, the multiclass measures plus
        ``adopted`` and ``bootstrap``.
    """
    shared = mcbe.encoder_placement == "shared"
    warm = not shared and mcbe.per_learner.warm_start
    model = scaler = None
    if shared or warm:
        # The source site's own autoencoder: the train_ae one has seen the target site.
        model, scaler, _ = train_autoencoder(train, ae, seed, progress=progress)
    results: dict[str, object] = {"test_windows": test.class_counts()}
    configs = [replace(mcbe, n_estimators=n_estimators, static_features=static)
               for static in (False, True)]
    with tempfile.TemporaryDirectory(prefix="generalize-ae-") as scratch:
        checkpoint = None
        if warm:
            checkpoint = Path(scratch) / "autoencoder.safetensors"
            save_autoencoder(checkpoint, model, scaler)
        if shared:
            probabilities = []
            for config in configs:
                encoder = shared_encoder(model, scaler, config, ae)
                ensemble = fit_ensemble(train, config, ae, encoder, seed, checkpoint)
                probabilities.append(member_probabilities(ensemble, test, config, encoder))
        else:
            # The members' autoencoders do not depend on the static setting: fitted once,
            # the second setting refits the SVMs only, and the target windows are encoded
            # once for both (the same numbers as two separate fits).
            plain = fit_ensemble(train, configs[0], ae, None, seed, checkpoint)
            star = refit_for_static_setting(plain, train, configs[1], ae, checkpoint)
            probabilities = member_probabilities_of_settings([plain, star], test, configs)
    for config, proba in zip(configs, probabilities, strict=True):
        _score_static_setting(results, test, config, proba, evaluate, seed, log=log,
                              label=label)
    return results


def _score_static_setting(results: dict[str, object], test: WindowSet, member_config: MCBEConfig,
                          proba: np.ndarray, evaluate: EvaluateConfig, seed: int, *,
                          log: Log | None, label: str) -> None:
    """AE-SVM and AE-SVM<k> (``*`` with static features) of one direction, into ``results``,
    from the member probabilities ``proba`` ``(k, N, 3)`` on ``test``."""
    n_estimators = member_config.n_estimators
    star = "*" if member_config.static_features else ""
    for name, n in ((f"AE-SVM{star}", 1), (f"AE-SVM{n_estimators}{star}", n_estimators)):
        p = ensemble_proba(proba, n)
        summary = classification_summary(test.labels, p, test.ttlc, evaluate)
        results[name] = {
            **summary["multiclass"],
            "adopted": summary["adopted"],
            "bootstrap": bootstrap_summary(test.labels, p, test.ttlc, test.vehicles,
                                           evaluate, seed),
        }
        if log is not None:
            log(f"{label} {name}: accuracy {summary['multiclass']['accuracy']:.3f}")


def score_direction(load: LoadWindows, source: str, target: str, ae: AETrainConfig,
                    mcbe: MCBEConfig, evaluate: EvaluateConfig, config: GeneralizeConfig,
                    seed: int, *, progress: bool = True,
                    log: Log | None = None) -> dict[str, object]:
    """One direction of :func:`run_generalization`: ``source`` training windows → ``target``.

    The target's windows are all of them or its test vehicles' (``config.target_split``),
    balanced with the purpose ``generalize-<target>``.
    """
    split = None if config.target_split == "all" else "test"
    train = load(source, "train")
    test = balanced_test_set(load(target, split), seed, f"generalize-{target}")
    return cross_site_scores(train, test, ae, mcbe, evaluate, config.n_estimators, seed,
                             progress=progress, log=log, label=f"generalize {source}→{target}")


def run_generalization(load: LoadWindows, ae: AETrainConfig, mcbe: MCBEConfig,
                       evaluate: EvaluateConfig, config: GeneralizeConfig, seed: int, *,
                       progress: bool = True, log: Log | None = None) -> dict[str, object]:
    """Both directions of ``config.pair`` (:data:`DIRECTIONS` by default), each scored by
    :func:`score_direction`.

    The directions run side by side in ``config.workers`` processes with ``config.threads``
    threads each (:func:`laneintent.experiments.parallel.run_parts`; ``load`` and ``log`` must
    then be picklable, e.g. module-level functions or their :func:`functools.partial`), or one
    after the other here with ``workers`` 1. ``load`` reads one site's windows
    (:data:`LoadWindows`) inside its direction, so that a process holds one direction's windows
    only. The progress bar is shown with one worker only.

    Returns what ``metrics/generalize.json`` holds: ``n_estimators``, ``target_split`` and
    ``<source>_to_<target>`` per direction.
    """
    parts = [partial(score_direction, load, source, target, ae, mcbe, evaluate, config, seed,
                     progress=progress and config.workers == 1, log=log)
             for source, target in config.directions]
    results = run_parts(parts, workers=config.workers, threads=config.threads)
    report: dict[str, object] = {"n_estimators": config.n_estimators,
                                 "target_split": config.target_split}
    for (source, target), result in zip(config.directions, results, strict=True):
        report[f"{source}_to_{target}"] = result
    return report
