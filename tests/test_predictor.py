"""Predictor: loads the stage artifacts and predicts stored and on-the-fly windows alike."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest

from laneintent.config import (
    AETrainConfig,
    AutoencoderConfig,
    MCBEConfig,
    PreprocessConfig,
    SmoothingConfig,
    TrainingConfig,
)
from laneintent.data.schema import validate_trajectories
from laneintent.data.sites import sim_geometry
from laneintent.data.windows.extract import preprocess_site
from laneintent.data.windows.features import build_windows
from laneintent.data.windows.index import TrajectoryIndex
from laneintent.data.windows.io import load_window_set
from laneintent.experiments.ae_svm import classifier_input, fit_ensemble, shared_encoder
from laneintent.experiments.shared_ae import train_autoencoder
from laneintent.models.archive import save_ensemble, write_manifest
from laneintent.models.checkpoints import AUTOENCODER_FILE, save_autoencoder
from laneintent.models.prior import prior_corrected
from laneintent.predictor import Predictor
from tests.conftest import make_trajectories

GEOMETRY = sim_geometry("us101")
CONFIG = PreprocessConfig(lk_keep=1.0, lk_stride_frames=3, workers=1, test_fraction=0.5)
AE = AETrainConfig(model=AutoencoderConfig(embedding=4),
                   training=TrainingConfig(epochs=2, batch_size=64, device="cpu"))


def _lane_of(x: np.ndarray) -> np.ndarray:
    borders = np.array([GEOMETRY.lane(k).left for k in range(1, 7)] + [GEOMETRY.lane(6).right])
    return np.clip(np.searchsorted(borders, x, side="right"), 1, 6)


def _scene() -> pa.Table:
    rng = np.random.default_rng(0)
    frames = np.arange(160)
    columns: dict[str, list[np.ndarray]] = {k: [] for k in
                                            ("vehicle_id", "frame", "local_x", "local_y",
                                             "lane_id", "speed")}
    vid = 0
    for lane in (2, 3, 4):
        for change in (0, -1, 1):
            for y0 in (150.0, 190.0):
                vid += 1
                spec = GEOMETRY.lane(lane)
                start = (spec.left + spec.right) / 2
                shift = change * spec.width / (1 + np.exp(-(frames - 100) / 8.0))
                x = start + shift + rng.normal(0, 0.05, len(frames))
                columns["vehicle_id"].append(np.full(len(frames), vid))
                columns["frame"].append(frames + 1)
                columns["local_x"].append(x)
                columns["local_y"].append(y0 + 2.0 * lane + 1.5 * frames)
                columns["lane_id"].append(_lane_of(x))
                columns["speed"].append(np.full(len(frames), 15.0))
    flat = {k: np.concatenate(v) for k, v in columns.items()}
    return validate_trajectories(make_trajectories(flat), "scene", GEOMETRY.lane_ids)


@pytest.fixture(scope="module")
def trained(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, pa.Table]:
    root = tmp_path_factory.mktemp("predictor")
    table = _scene()
    import pyarrow.parquet as pq

    pq.write_table(table, root / "rec.parquet")
    preprocess_site([root / "rec.parquet"], GEOMETRY, CONFIG, 0, root / "us101.parquet")
    train = load_window_set([root / "us101.parquet"], None)
    mcbe = MCBEConfig(n_estimators=2)
    model, scaler, history = train_autoencoder(train, AE, seed=0, progress=False)
    encoder = shared_encoder(model, scaler, mcbe, AE)
    ensemble = fit_ensemble(train, mcbe, AE, encoder, seed=0)
    models = root / "models"
    save_autoencoder(models / "ae" / AUTOENCODER_FILE, model, scaler, history)
    save_ensemble(models / "mcbe", ensemble)
    write_manifest(models / "mcbe", mcbe=mcbe, train_ae=AE, preprocess=CONFIG,
                   sites=("us101",))
    return models, root / "us101.parquet", table


def test_scene_has_all_three_classes(trained: tuple[Path, Path, pa.Table]) -> None:
    _, windows, _ = trained
    counts = load_window_set([windows], None).class_counts()
    assert min(counts.values()) > 0


def test_loaded_predictor_equals_the_in_memory_models(
    trained: tuple[Path, Path, pa.Table],
) -> None:
    models, windows, _ = trained
    data = load_window_set([windows], None)
    predictor = Predictor.load(models)
    direct = predictor.ensemble.predict_proba(classifier_input(data, predictor.mcbe,
                                                               predictor.encoder))
    table = predictor.predict_file(windows)
    proba = np.stack([table.column(f"p_{c}").to_numpy() for c in ("LCL", "LK", "LCR")], 1)
    np.testing.assert_allclose(proba, direct, rtol=0, atol=1e-7)
    np.testing.assert_allclose(proba.sum(axis=1), 1.0, atol=1e-9)
    assert Predictor.load(models, n_members=1).predict_windows(
        data.sequences[:3], data.static[:3]).shape == (3, 3)


def test_prior_of_the_predictor_and_the_cli_is_the_ensembles_correction(
    trained: tuple[Path, Path, pa.Table], tmp_path: Path,
) -> None:
    models, windows, _ = trained
    data = load_window_set([windows], None)
    balanced = Predictor.load(models)
    rows = classifier_input(data, balanced.mcbe, balanced.encoder)
    plain = balanced.predict_windows(data.sequences, data.static)
    for prior in ("data", "0.03,0.94,0.03"):
        corrected = Predictor.load(models, prior=prior).predict_windows(data.sequences,
                                                                         data.static)
        np.testing.assert_allclose(corrected, balanced.ensemble.predict_proba(rows, prior=prior),
                                   rtol=0, atol=1e-7)
        np.testing.assert_allclose(corrected, prior_corrected(
            plain, balanced.ensemble.training_prior_,
            balanced.ensemble.deployment_prior(prior)), rtol=1e-12)
    assert balanced.deployment_prior is None
    np.testing.assert_array_equal(plain, Predictor.load(models, prior="balanced")
                                  .predict_windows(data.sequences, data.static))
    from typer.testing import CliRunner

    from laneintent.cli import app

    out = tmp_path / "p.csv"
    result = CliRunner().invoke(app, ["predict", "--models", str(models), "--windows",
                                      str(windows), "--out", str(out), "--prior", "data"])
    assert result.exit_code == 0, result.output
    import pyarrow.csv as pacsv

    table = pacsv.read_csv(out)
    from_cli = np.stack([table.column(f"p_{c}").to_numpy() for c in ("LCL", "LK", "LCR")], 1)
    np.testing.assert_allclose(from_cli, Predictor.load(models, prior="data").predict_windows(
        data.sequences, data.static), rtol=0, atol=1e-7)


def test_window_built_from_trajectories_predicts_like_the_stored_window(
    trained: tuple[Path, Path, pa.Table],
) -> None:
    models, windows, table = trained
    predictor = Predictor.load(models)
    stored = predictor.predict_file(windows)
    pick = np.linspace(0, stored.num_rows - 1, 12).astype(int)
    vehicles = stored.column("vehicle_id").to_numpy()[pick]
    frames = stored.column("frame").to_numpy()[pick]
    live = predictor.predict_vehicle(predictor.index(table, GEOMETRY), vehicles, frames)
    expected = np.stack([stored.column(f"p_{c}").to_numpy()[pick] for c in
                         ("LCL", "LK", "LCR")], 1)
    np.testing.assert_allclose(live, expected, rtol=0, atol=1e-6)


def test_predict_cli_prints_and_writes(trained: tuple[Path, Path, pa.Table],
                                       tmp_path: Path) -> None:
    import json

    import pyarrow.parquet as pq
    from typer.testing import CliRunner

    from laneintent.cli import app

    models, windows, table = trained
    runner = CliRunner()
    result = runner.invoke(app, ["predict", "--models", str(models), "--windows", str(windows),
                                 "--out", str(tmp_path / "p.parquet")])
    assert result.exit_code == 0, result.output
    assert pq.read_table(tmp_path / "p.parquet").num_rows == pq.read_metadata(windows).num_rows
    raw = tmp_path / "raw"
    raw.mkdir()
    pq.write_table(table, raw / "rec.parquet")
    GEOMETRY.to_json(raw / "geometry.json")
    frame = int(pq.read_table(windows).column("frame")[0].as_py())
    vehicle = int(pq.read_table(windows).column("vehicle_id")[0].as_py())
    result = runner.invoke(app, ["predict", "--models", str(models), "--trajectories",
                                 str(raw / "rec.parquet"), "--vehicle", str(vehicle),
                                 "--frame", str(frame)])
    assert result.exit_code == 0, result.output
    row = json.loads(result.stdout.splitlines()[-1])
    assert row["vehicle_id"] == vehicle
    assert sum(row[f"p_{c}"] for c in ("LCL", "LK", "LCR")) == pytest.approx(1.0)
    result = runner.invoke(app, ["predict", "--models", str(tmp_path / "none"), "--windows",
                                 str(windows)])
    assert result.exit_code == 1
    assert "model manifest not found" in result.output


def test_input_smoothing_builds_the_trajectory_windows_with_it(
    trained: tuple[Path, Path, pa.Table], tmp_path: Path,
) -> None:
    import json

    import pyarrow.parquet as pq
    from typer.testing import CliRunner

    from laneintent.cli import app

    models, windows, table = trained
    savgol = SmoothingConfig(method="savgol", window=9, order=2)
    smoothed = Predictor.load(models, input_smoothing=savgol)
    assert smoothed.preprocess == replace(CONFIG, smoothing=savgol)
    vehicles, frames = np.array([4, 4, 7]), np.array([90, 100, 95])
    built = build_windows(TrajectoryIndex(table, GEOMETRY, savgol), vehicles, frames,
                          replace(CONFIG, smoothing=savgol))
    expected = smoothed.predict_windows(built.features, built.static)
    got = smoothed.predict_vehicle(smoothed.index(table, GEOMETRY), vehicles, frames)
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-9)
    plain = Predictor.load(models)
    as_trained = plain.predict_vehicle(plain.index(table, GEOMETRY), vehicles, frames)
    assert np.abs(got - as_trained).max() > 1e-4  # the smoothing reached the features

    raw = tmp_path / "raw"
    raw.mkdir()
    pq.write_table(table, raw / "rec.parquet")
    GEOMETRY.to_json(raw / "geometry.json")
    runner = CliRunner()
    result = runner.invoke(app, ["predict", "--models", str(models), "--trajectories",
                                 str(raw / "rec.parquet"), "--vehicle", "4", "--frame", "90",
                                 "--input-smoothing", "savgol", "--smoothing-window", "9"])
    assert result.exit_code == 0, result.output
    row = json.loads(result.stdout.splitlines()[-1])
    # One window, as the command predicts it: a batch of another size may take another float32
    # kernel (differences of ~1e-8 on some CPUs), which is not what this compares.
    single = smoothed.predict_windows(built.features[:1], built.static[:1])
    assert row["p_LCL"] == pytest.approx(single[0, 0], abs=1e-9)
    assert row["p_LCR"] == pytest.approx(single[0, 2], abs=1e-9)
    assert single[0] == pytest.approx(expected[0], abs=1e-6)
    refused = runner.invoke(app, ["predict", "--models", str(models), "--windows",
                                  str(windows), "--input-smoothing", "savgol"])
    assert refused.exit_code == 1
    assert "--input-smoothing applies to --trajectories only" in refused.output
    unknown = runner.invoke(app, ["predict", "--models", str(models), "--trajectories",
                                  str(raw / "rec.parquet"), "--vehicle", "4", "--frame", "90",
                                  "--input-smoothing", "kalman"])
    assert unknown.exit_code == 1
    assert "--input-smoothing 'kalman': expected trained, none or savgol" in unknown.output
    even = runner.invoke(app, ["predict", "--models", str(models), "--trajectories",
                               str(raw / "rec.parquet"), "--vehicle", "4", "--frame", "90",
                               "--input-smoothing", "savgol", "--smoothing-window", "10"])
    assert even.exit_code == 1
    assert "--smoothing-window 10: must be odd" in even.output


def test_repeated_predictions_on_one_index_are_identical(
    trained: tuple[Path, Path, pa.Table],
) -> None:
    models, _, table = trained
    predictor = Predictor.load(models)
    index = TrajectoryIndex(table, GEOMETRY, replace(CONFIG.smoothing))
    first = predictor.predict_vehicle(index, [1], [80])
    second = predictor.predict_vehicle(index, [1], [80])
    np.testing.assert_array_equal(first, second)


def test_fast_path_equals_the_members_own_probabilities(
    trained: tuple[Path, Path, pa.Table],
) -> None:
    models, windows, _ = trained
    data = load_window_set([windows], None)
    for n_members in (None, 1):
        predictor = Predictor.load(models, n_members=n_members)
        assert predictor._scorer is not None  # stacked linear members, validation skipped
        rows = classifier_input(data, predictor.mcbe, predictor.encoder)
        members = predictor.ensemble.estimators_[:n_members or 2]
        expected = np.mean([m.predict_proba(rows) for m in members], axis=0)
        got = predictor.predict_windows(data.sequences, data.static)
        # Float tolerance, not bit equality: the fast path encodes all windows in one batch,
        # the members' rows came from transform's batches, and a float32 LSTM kernel of another
        # batch size (or another machine's BLAS) rounds differently; relative differences of
        # 7e-9 were seen on another x86-64 machine, far below any real difference.
        np.testing.assert_allclose(got, expected, rtol=1e-6, atol=1e-9)
        np.testing.assert_allclose(predictor.predict_windows(data.sequences[:1],
                                                             data.static[:1]),
                                   expected[:1], rtol=1e-6, atol=1e-9)


@pytest.fixture(scope="module")
def per_learner(trained: tuple[Path, Path, pa.Table],
                tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The scene's models with one (fine-tuned) autoencoder per member."""
    models, windows, _ = trained
    train = load_window_set([windows], None)
    mcbe = MCBEConfig(n_estimators=2, encoder_placement="per_learner")
    ensemble = fit_ensemble(train, mcbe, AE, None, seed=0,
                            warm_start=models / "ae" / AUTOENCODER_FILE)
    out = tmp_path_factory.mktemp("per_learner") / "models"
    import shutil

    shutil.copytree(models / "ae", out / "ae")
    save_ensemble(out / "mcbe", ensemble)
    write_manifest(out / "mcbe", mcbe=mcbe, train_ae=AE, preprocess=CONFIG, sites=("us101",))
    return out


def test_per_learner_fast_path_equals_the_pipelines(per_learner: Path,
                                                    trained: tuple[Path, Path, pa.Table]) -> None:
    _, windows, _ = trained
    data = load_window_set([windows], None)
    for n_members in (None, 1):
        predictor = Predictor.load(per_learner, n_members=n_members)
        assert predictor.encoder is None and predictor._members is not None
        assert predictor._members.n_members == (n_members or 2)
        rows = classifier_input(data, predictor.mcbe, None)
        # The pipelines themselves, one after the other (the ensemble's own predict_proba
        # takes the batched path too).
        expected = np.mean([m.predict_proba(rows) for m in
                            predictor.ensemble.estimators_[:n_members or 2]], axis=0)
        np.testing.assert_allclose(predictor.ensemble.predict_proba(rows, n_members=n_members),
                                   expected, rtol=1e-6, atol=1e-7)
        # The members differ (each encoder fine-tuned on its own bag), so a fast path that
        # used one member's encoder for all would not match.
        first, second = predictor.ensemble.estimators_[:2] if n_members is None else (None, None)
        if first is not None:
            assert not np.allclose(first.predict_proba(rows), second.predict_proba(rows))
        got = predictor.predict_windows(data.sequences, data.static)
        np.testing.assert_allclose(got, expected, rtol=1e-6, atol=1e-7)
        np.testing.assert_allclose(predictor.predict_windows(data.sequences[:1],
                                                             data.static[:1]),
                                   expected[:1], rtol=1e-6, atol=1e-7)
    with pytest.raises(ValueError, match=r"n_members must be an integer in \[1, 2\], got 3"):
        Predictor.load(per_learner, n_members=3)


def test_a_file_scored_in_chunks_with_progress_equals_it_scored_at_once(
    trained: tuple[Path, Path, pa.Table], monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    import laneintent.predictor as module

    models, windows, _ = trained
    predictor = Predictor.load(models)
    whole = predictor.predict_file(windows)
    monkeypatch.setattr(module, "PREDICT_CHUNK", 7)
    monkeypatch.setenv("LANEINTENT_PROGRESS", "lines")
    capsys.readouterr()
    chunked = predictor.predict_file(windows, progress=True)
    assert chunked.schema == whole.schema
    for name in ("p_LCL", "p_LK", "p_LCR"):
        np.testing.assert_allclose(chunked.column(name).to_numpy(),
                                   whole.column(name).to_numpy(), rtol=0, atol=1e-6)
    lines = capsys.readouterr().err.splitlines()
    assert lines[-1].startswith(f"predict: done, {whole.num_rows}/{whole.num_rows} windows")


def test_load_refusals_name_the_manifest(tmp_path: Path) -> None:
    from laneintent.errors import DataError

    path = tmp_path / "mcbe" / "model.json"
    with pytest.raises(DataError) as error:
        Predictor.load(tmp_path)
    assert str(error.value) == f"{path}: model manifest not found (run train_mcbe)"
    path.parent.mkdir()
    path.write_text("{not json")
    with pytest.raises(DataError) as error:
        Predictor.load(tmp_path)
    assert str(error.value).startswith(
        f"{path}: not valid JSON: Expecting property name enclosed in double quotes")


def test_the_constructor_s_prior_is_balanced_unless_given(
        trained: tuple[Path, Path, pa.Table]) -> None:
    models, windows, _ = trained
    loaded = Predictor.load(models)
    data = load_window_set([windows], None)
    plain = Predictor(loaded.ensemble, loaded.encoder, loaded.mcbe, loaded.preprocess)
    assert plain.prior == "balanced" and plain.deployment_prior is None
    shares = Predictor(loaded.ensemble, loaded.encoder, loaded.mcbe, loaded.preprocess,
                       prior="data")
    assert shares.prior == "data"
    np.testing.assert_array_equal(shares.deployment_prior, loaded.ensemble.data_prior_)
    np.testing.assert_array_equal(
        plain.predict_windows(data.sequences, data.static),
        loaded.predict_windows(data.sequences, data.static))


def test_predict_file_keeps_the_window_identifiers_and_is_quiet_by_default(
        trained: tuple[Path, Path, pa.Table], monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    import pyarrow.parquet as pq

    models, windows, _ = trained
    monkeypatch.setenv("LANEINTENT_PROGRESS", "lines")
    capsys.readouterr()
    table = Predictor.load(models).predict_file(windows)
    assert capsys.readouterr().err == ""
    assert table.column_names == ["site", "recording", "vehicle_id", "frame", "label", "ttlc",
                                  "p_LCL", "p_LK", "p_LCR"]
    stored = pq.read_table(windows)
    for name in ("site", "recording", "vehicle_id", "frame", "label", "ttlc"):
        assert table.column(name).to_pylist() == stored.column(name).to_pylist()


def _refit(train, mcbe: MCBEConfig, models: Path, encoder):
    return fit_ensemble(train, mcbe, AE, encoder, seed=0,
                        warm_start=models / "ae" / AUTOENCODER_FILE)


@pytest.mark.parametrize("placement", ["shared", "per_learner"])
def test_a_predictor_without_static_features_reads_the_windows_only(
        trained: tuple[Path, Path, pa.Table], placement: str) -> None:
    models, windows, _ = trained
    loaded = Predictor.load(models)
    data = load_window_set([windows], None)
    mcbe = MCBEConfig(n_estimators=2, static_features=False, encoder_placement=placement)
    encoder = None
    if placement == "shared":
        from laneintent.models.checkpoints import load_autoencoder

        model, scaler, _ = load_autoencoder(models / "ae" / AUTOENCODER_FILE)
        encoder = shared_encoder(model, scaler, mcbe, AE)
    ensemble = _refit(data, mcbe, models, encoder)
    predictor = Predictor(ensemble, encoder, mcbe, loaded.preprocess)
    expected = ensemble.predict_proba(classifier_input(data, mcbe, encoder))
    np.testing.assert_allclose(predictor.predict_windows(data.sequences, data.static),
                               expected, rtol=1e-6, atol=1e-7)


@pytest.mark.parametrize("n_members", [None, 1])
def test_members_of_another_kind_are_scored_by_the_ensemble_itself(
        trained: tuple[Path, Path, pa.Table], n_members: int | None) -> None:
    # No stacked scorer applies to logistic-regression members: the generic path.
    from sklearn.linear_model import LogisticRegression

    from laneintent.models.ensemble import MultiClassBalancingEnsemble

    models, windows, _ = trained
    loaded = Predictor.load(models)
    data = load_window_set([windows], None)
    rows = classifier_input(data, loaded.mcbe, loaded.encoder)
    ensemble = MultiClassBalancingEnsemble(LogisticRegression(max_iter=500), 3,
                                           random_state=0).fit(rows, data.labels)
    predictor = Predictor(ensemble, loaded.encoder, loaded.mcbe, loaded.preprocess,
                          n_members=n_members)
    assert predictor._scorer is None and predictor._members is None
    got = predictor.predict_windows(data.sequences, data.static)
    np.testing.assert_allclose(got, ensemble.predict_proba(rows, n_members=n_members),
                               rtol=1e-6, atol=1e-9)
    if n_members == 1:
        assert not np.allclose(got, ensemble.predict_proba(rows))
