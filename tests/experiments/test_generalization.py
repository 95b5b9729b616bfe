"""Cross-site generalization: which windows each direction reads, trains on and scores."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from laneintent.config import (
    AETrainConfig,
    AutoencoderConfig,
    EvaluateConfig,
    GeneralizeConfig,
    MCBEConfig,
    SVMConfig,
    TrainingConfig,
)
from laneintent.data.windows.io import WindowSet
from laneintent.errors import ConfigError
from laneintent.evaluation.summary import ensemble_proba
from laneintent.experiments.ae_svm import (
    balanced_test_set,
    fit_ensemble,
    member_probabilities,
    shared_encoder,
)
from laneintent.experiments.generalization import (
    DIRECTIONS,
    cross_site_scores,
    run_generalization,
)
from laneintent.experiments.shared_ae import train_autoencoder
from tests.experiments.test_protocol import synthetic_windows

AE = AETrainConfig(model=AutoencoderConfig(embedding=4),
                   training=TrainingConfig(epochs=2, batch_size=128, learning_rate=1e-2,
                                           device="cpu"))
MCBE = MCBEConfig(n_estimators=7, static_features=True, svm=SVMConfig(calibration_cv=2))
EVALUATE = EvaluateConfig(bootstrap_resamples=5)
K = 2


def _site(site: str, seed: int) -> dict[str | None, WindowSet]:
    train, test = synthetic_windows(n_lcl=4, n_lcr=4, n_lk=12, lk_per_vehicle=20, seed=seed,
                                    site=site)
    everything = WindowSet(*(np.concatenate([getattr(train, f), getattr(test, f)])
                             for f in ("sequences", "static", "labels", "ttlc", "vehicles",
                                       "sites")))
    return {"train": train, "test": test, None: everything}


SITES = {"us101": _site("us101", 0), "i80": _site("i80", 1)}


@pytest.fixture(scope="module")
def generalized() -> tuple[dict, list[tuple[str, str | None]], list[str]]:
    # In this process (workers 1), so the calls can be recorded; tests/stages/test_generalize.py
    # checks that two worker processes write the same file.
    calls: list[tuple[str, str | None]] = []
    lines: list[str] = []

    def load(site: str, split: str | None) -> WindowSet:
        calls.append((site, split))
        return SITES[site][split]

    report = run_generalization(load, AE, MCBE, EVALUATE,
                                GeneralizeConfig(n_estimators=K, workers=1), seed=3,
                                progress=False, log=lines.append)
    return report, calls, lines


def test_each_direction_trains_on_the_source_and_scores_all_target_windows(
        generalized) -> None:
    report, calls, _ = generalized
    assert calls == [("us101", "train"), ("i80", None), ("i80", "train"), ("us101", None)]
    assert list(report) == ["n_estimators", "target_split", "us101_to_i80", "i80_to_us101"]
    assert (report["n_estimators"], report["target_split"]) == (K, "all")
    for source, target in DIRECTIONS:
        results = report[f"{source}_to_{target}"]
        assert list(results) == ["test_windows", "AE-SVM", f"AE-SVM{K}", "AE-SVM*",
                                 f"AE-SVM{K}*"]
        # 4 LCL and 4 LCR vehicles of 40 windows each: LK cut from 12 x 20 = 240 to 160.
        assert results["test_windows"] == {"LCL": 160, "LK": 160, "LCR": 160}
        for name in ("AE-SVM", f"AE-SVM{K}", "AE-SVM*", f"AE-SVM{K}*"):
            assert results[name]["support"] == results["test_windows"]
            assert results[name]["bootstrap"]["accuracy"]["n_resamples"] == 5


def test_a_test_split_target_reads_only_the_target_s_test_vehicles() -> None:
    calls: list[tuple[str, str | None]] = []

    def load(site: str, split: str | None) -> WindowSet:
        calls.append((site, split))
        return SITES[site][split]

    config = GeneralizeConfig(n_estimators=1, target_split="test", workers=1)
    report = run_generalization(load, replace(AE, training=replace(AE.training, epochs=1)),
                                MCBE, EVALUATE, config, seed=0, progress=False)
    assert calls == [("us101", "train"), ("i80", "test"), ("i80", "train"), ("us101", "test")]
    # Test vehicles are every 4th: 1 LCL and 1 LCR vehicle (40 windows each), 3 LK (60 -> 40).
    assert report["us101_to_i80"]["test_windows"] == {"LCL": 40, "LK": 40, "LCR": 40}


def test_the_pair_decides_the_directions_and_their_order() -> None:
    calls: list[tuple[str, str | None]] = []

    def load(site: str, split: str | None) -> WindowSet:
        calls.append((site, split))
        return SITES[site][split]

    config = GeneralizeConfig(n_estimators=1, target_split="test", pair=("i80", "us101"),
                              workers=1)
    assert config.directions == (("i80", "us101"), ("us101", "i80"))
    report = run_generalization(load, replace(AE, training=replace(AE.training, epochs=1)),
                                MCBE, EVALUATE, config, seed=0, progress=False)
    assert calls == [("i80", "train"), ("us101", "test"), ("us101", "train"), ("i80", "test")]
    assert list(report)[2:] == ["i80_to_us101", "us101_to_i80"]


@pytest.mark.parametrize("pair", [("us101",), ("i80", "i80"), ("us101", "i80", "highd")])
def test_a_pair_is_two_different_sites(pair: tuple[str, ...]) -> None:
    with pytest.raises(ConfigError, match=r"generalize.pair = .*: name two different sites"):
        GeneralizeConfig(pair=pair)


def test_scores_equal_the_train_ae_and_train_mcbe_code_paths_by_hand(generalized) -> None:
    report, _, lines = generalized
    train, target = SITES["us101"]["train"], SITES["i80"][None]
    test = balanced_test_set(target, 3, "generalize-i80")
    model, scaler, _ = train_autoencoder(train, AE, 3, progress=False)
    results = report["us101_to_i80"]
    for static, star in ((False, ""), (True, "*")):
        config = replace(MCBE, n_estimators=K, static_features=static)
        encoder = shared_encoder(model, scaler, config, AE)
        ensemble = fit_ensemble(train, config, AE, encoder, 3)
        proba = member_probabilities(ensemble, test, config, encoder)
        assert proba.shape == (K, len(test), 3)
        for name, n in ((f"AE-SVM{star}", 1), (f"AE-SVM{K}{star}", K)):
            predicted = ensemble_proba(proba, n).argmax(axis=1)
            assert results[name]["accuracy"] == pytest.approx(
                float(np.mean(predicted == test.labels)), abs=1e-12)
    assert len(lines) == 8
    assert lines[0] == (f"generalize us101→i80 AE-SVM: accuracy "
                        f"{results['AE-SVM']['accuracy']:.3f}")
    assert lines[-1].startswith(f"generalize i80→us101 AE-SVM{K}*: accuracy ")


def test_per_learner_placement_trains_no_shared_autoencoder(monkeypatch) -> None:
    import laneintent.experiments.generalization as generalization

    def refuse(*args, **kwargs):
        raise AssertionError("the per_learner placement must not train a shared autoencoder")

    monkeypatch.setattr(generalization, "train_autoencoder", refuse)
    per_learner = replace(MCBE, encoder_placement="per_learner",
                          per_learner=replace(MCBE.per_learner, warm_start=False, max_windows=200))
    train, target = SITES["us101"]["train"], SITES["i80"]["test"]
    test = balanced_test_set(target, 0, "generalize-i80")
    small_ae = replace(AE, training=replace(AE.training, epochs=1))
    results = cross_site_scores(train, test, small_ae, per_learner, EVALUATE, 1, 0,
                                progress=False)
    assert list(results) == ["test_windows", "AE-SVM", "AE-SVM1", "AE-SVM*", "AE-SVM1*"]
    # One member: AE-SVM and AE-SVM1 are the same model.
    assert results["AE-SVM"]["accuracy"] == results["AE-SVM1"]["accuracy"]


def test_per_learner_warm_start_fine_tunes_the_source_site_autoencoder(monkeypatch) -> None:
    # per_learner.warm_start (the default) used to fail here: no checkpoint was passed on.
    import laneintent.experiments.generalization as generalization

    trained: list[WindowSet] = []
    starts: list[str | None] = []
    real_train, real_fit = generalization.train_autoencoder, generalization.fit_ensemble

    def spy_train(windows, *args, **kwargs):
        trained.append(windows)
        return real_train(windows, *args, **kwargs)

    def spy_fit(windows, config, ae, encoder, seed, warm_start=None):
        starts.append(None if warm_start is None else str(warm_start))
        return real_fit(windows, config, ae, encoder, seed, warm_start)

    monkeypatch.setattr(generalization, "train_autoencoder", spy_train)
    monkeypatch.setattr(generalization, "fit_ensemble", spy_fit)
    per_learner = replace(MCBE, encoder_placement="per_learner",
                          per_learner=replace(MCBE.per_learner, warm_start=True, epochs=1,
                                              max_windows=200))
    train, target = SITES["us101"]["train"], SITES["i80"]["test"]
    test = balanced_test_set(target, 0, "generalize-i80")
    small_ae = replace(AE, training=replace(AE.training, epochs=1))
    results = cross_site_scores(train, test, small_ae, per_learner, EVALUATE, 1, 0,
                                progress=False)
    assert len(trained) == 1 and trained[0] is train  # the source site's windows only
    # One fit: the static setting's members reuse its autoencoders (refit_for_static_setting).
    assert len(starts) == 1 and starts[0] is not None
    assert starts[0].endswith("autoencoder.safetensors")
    assert list(results) == ["test_windows", "AE-SVM", "AE-SVM1", "AE-SVM*", "AE-SVM1*"]
    assert 0.0 <= results["AE-SVM*"]["accuracy"] <= 1.0
