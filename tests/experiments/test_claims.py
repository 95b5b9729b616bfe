"""The claims across seeds: statistics, verdicts, the DVC listing, and the ``claims`` command."""

from __future__ import annotations

import json
from datetime import datetime
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import scipy.stats
import yaml
from typer.testing import CliRunner

from laneintent.cli import app
from laneintent.experiments import claims

TTLC = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6]


def metric_files(*, acc: tuple[float, float] = (0.80, 0.81),
                 lk_precision: tuple[float, float] = (0.70, 0.68),
                 mcbe_acc: tuple[float, float] = (0.790, 0.791),
                 mcbe5_recall: tuple[float, float] = (0.85, 0.70),
                 no_balancing_recall: tuple[float, float] = (0.42, 0.03),
                 generalize: dict[str, tuple[float, float]] | None = None,
                 curve: list[float | None] | None = None,
                 earliest: tuple[float, float] = (3.0, 3.5)) -> dict[str, Any]:
    """The three metric files with the keys the claims read, in the pipeline's layout.

    Pairs are (β = 1, β = 5), (MCBE (5), MCBE (20)), (LCL, LCR), (AE-SVM5, AE-SVM5*),
    (member, ensemble).
    """
    generalize = generalize or {"us101_to_i80": (0.74, 0.76), "i80_to_us101": (0.75, 0.73)}
    curve = curve if curve is not None else [0.9, 0.8, None, 0.6, 0.5, 0.4]

    def member(k: int, accuracy: float, lk: float) -> dict[str, Any]:
        return {"n_members": k, "multiclass": {
            "accuracy": accuracy, "precision": {"LCL": 0.9, "LK": lk, "LCR": 0.7},
            "recall": {"LCL": 0.9, "LK": 0.8, "LCR": 0.6}}, "adopted": {"accuracy": accuracy}}

    def method(accuracy: float, recall: tuple[float, float]) -> dict[str, Any]:
        return {"multiclass": {"accuracy": accuracy,
                               "recall": {"LCL": recall[0], "LK": 0.7, "LCR": recall[1]}}}

    evaluate = {
        "n_members": 5,
        "by_members": [member(1, acc[0], lk_precision[0]), member(2, 0.0, 0.0),
                       member(5, acc[1], lk_precision[1])],
        "detection": {"member_index": 3,
                      "member": {"earliest_detection_s": earliest[0], "mean": [0.5] * 6,
                                 "ttlc_s": TTLC},
                      "ensemble": {"earliest_detection_s": earliest[1], "mean": curve,
                                   "ttlc_s": TTLC}},
    }
    imbalance = {"methods": {
        "no balancing": method(0.57, no_balancing_recall),
        "MCBE (5)": method(mcbe_acc[0], mcbe5_recall),
        "MCBE (20)": method(mcbe_acc[1], mcbe5_recall),
    }}
    generalize_doc = {direction: {"AE-SVM5": {"accuracy": pair[0]},
                                  "AE-SVM5*": {"accuracy": pair[1]}}
                      for direction, pair in generalize.items()}
    return {"evaluate": evaluate, "imbalance": imbalance, "generalize": generalize_doc}


# Four seeds: (a) accuracy gain clearly positive, LK precision clearly negative, β 20 vs 5
# scattered around 0.
ACC_GAIN = [0.010, 0.012, 0.008, 0.011]
LK_GAIN = [-0.020, -0.030, -0.025, -0.020]
BETA20_GAIN = [0.002, -0.003, 0.001, -0.001]
SEEDS = [0, 1, 2, 3]


def seed_runs() -> list[claims.Run]:
    runs = []
    for i, seed in enumerate(SEEDS):
        files = metric_files(acc=(0.80, 0.80 + ACC_GAIN[i]),
                             lk_precision=(0.70, 0.70 + LK_GAIN[i]),
                             mcbe_acc=(0.79, 0.79 + BETA20_GAIN[i]),
                             mcbe5_recall=(0.85 + 0.01 * i, 0.70),
                             generalize={"us101_to_i80": (0.74, 0.76 + 0.001 * i),
                                         "i80_to_us101": (0.75, 0.73 - 0.002 * i)},
                             earliest=(3.0, 3.5 + 0.1 * (i % 2)))
        # Listed in reverse to check that the output is in seed order.
        runs.insert(0, claims.Run(label=f"run{seed}", seed=seed, metrics=files))
    return runs


def expected_interval(values: list[float]) -> tuple[float, float, float]:
    x = np.asarray(values)
    half = scipy.stats.t.ppf(0.975, len(x) - 1) * x.std(ddof=1) / np.sqrt(len(x))
    return x.mean(), x.mean() - half, x.mean() + half


def test_means_intervals_and_verdicts_across_seeds() -> None:
    doc = claims.compute_claims(claims.select_runs(seed_runs()))
    assert doc["n_seeds"] == 4
    assert doc["seeds"] == SEEDS
    for key, values, verdict in [("a_mcbe5_vs_1_accuracy", ACC_GAIN, "holds"),
                                 ("a_mcbe5_vs_1_lk_precision", LK_GAIN, "contradicted"),
                                 ("a_mcbe20_vs_5_accuracy", BETA20_GAIN, "not shown")]:
        entry = doc[key]
        mean, low, high = expected_interval(values)
        assert entry["values"] == pytest.approx(values, abs=1e-12)
        assert entry["seeds"] == SEEDS
        assert entry["mean"] == pytest.approx(mean, abs=1e-12)
        assert entry["ci_low"] == pytest.approx(low, abs=1e-12)
        assert entry["ci_high"] == pytest.approx(high, abs=1e-12)
        assert entry["verdict"] == verdict
        assert entry["expected"] == "> 0"
    assert doc["a_mcbe5_vs_1_accuracy"]["paper"] == pytest.approx(0.833 - 0.819)
    assert doc["a_mcbe5_vs_1_lk_precision"]["paper"] is None
    assert "not given" in doc["a_mcbe5_vs_1_lk_precision"]["paper_note"]
    assert "imbalance.json" in doc["a_mcbe20_vs_5_accuracy"]["source"]
    assert "evaluate.json" in doc["a_mcbe5_vs_1_accuracy"]["source"]

    # (b): mean over LCL and LCR of MCBE (5) minus no-balancing recall.
    lc_gain = [((0.85 + 0.01 * i - 0.42) + (0.70 - 0.03)) / 2 for i in range(4)]
    assert doc["b_balancing_lc_recall_gain"]["values"] == pytest.approx(lc_gain)
    assert doc["b_balancing_lc_recall_gain"]["verdict"] == "holds"
    reference = doc["b_balancing_lc_recall_gain"]["reference"]
    assert reference["no_balancing_recall"]["LCR"]["mean"] == pytest.approx(0.03)
    assert reference["paper_cs_lstm_recall"] == {"LCL": 0.598, "LCR": 0.431}

    # (c): one direction holds, the other is contradicted -> the combined claim holds.
    assert doc["c_static_us101_to_i80"]["values"] == pytest.approx(
        [0.02 + 0.001 * i for i in range(4)])
    assert doc["c_static_us101_to_i80"]["verdict"] == "holds"
    assert doc["c_static_i80_to_us101"]["verdict"] == "contradicted"
    assert doc["c_static_i80_to_us101"]["paper"] == pytest.approx(0.738 - 0.758)
    assert doc["combined"]["c_static_features_either_direction"]["verdict"] == "holds"

    # (d): the curve falls monotonically with TTLC over its non-null bins -> rho = -1.
    spearman = doc["d_lc_probability_vs_ttlc_spearman"]
    assert spearman["values"] == pytest.approx([-1.0] * 4)
    assert spearman["expected"] == "< 0"
    assert spearman["verdict"] == "holds"
    gain = [0.5, 0.6, 0.5, 0.6]
    mean, low, high = expected_interval(gain)
    detection = doc["d_ensemble_detection_gain_s"]
    assert detection["values"] == pytest.approx(gain)
    assert (detection["mean"], detection["ci_low"], detection["ci_high"]) == pytest.approx(
        (mean, low, high))
    assert detection["paper"] == 0.5
    json.dumps(doc, allow_nan=False)  # no NaN reaches the JSON file


def test_spearman_skips_empty_bins_and_is_undefined_for_flat_curves() -> None:
    # One adjacent swap among 5 ranks: rho = 1 - 6 * 2 / (5 * 24) = 0.9, negated.
    mean = [0.9, 0.7, 0.8, None, 0.6, 0.5]
    assert claims.spearman_ttlc(TTLC, mean) == pytest.approx(-0.9)
    assert claims.spearman_ttlc(TTLC, [0.5] * 6) is None
    assert claims.spearman_ttlc(TTLC, [None, None, 0.5, 0.4, None, None]) is None


def test_one_seed_has_no_interval_and_shows_nothing() -> None:
    run = claims.Run(label="only", seed=7, metrics=metric_files())
    doc = claims.compute_claims(claims.select_runs([run]))
    entry = doc["a_mcbe5_vs_1_accuracy"]
    assert doc["n_seeds"] == 1
    assert entry["values"] == pytest.approx([0.01])
    assert entry["mean"] == pytest.approx(0.01)
    assert entry["ci_low"] is None and entry["ci_high"] is None
    assert entry["verdict"] == "not shown"
    assert "one seed" in entry["note"]
    markdown = claims.render_markdown(doc)
    assert "| (a) MCBE β = 5 beats β = 1: accuracy | > 0 | +0.010 | +0.010 | – | not shown |" \
        in markdown


def test_verdict_mirrors_for_an_expected_negative_value() -> None:
    assert claims.verdict(-0.5, -0.1, "< 0") == "holds"
    assert claims.verdict(0.1, 0.5, "< 0") == "contradicted"
    assert claims.verdict(-0.1, 0.5, "< 0") == "not shown"
    assert claims.verdict(0.1, 0.5, "> 0") == "holds"
    assert claims.verdict(None, None, "> 0") == "not shown"


def test_missing_key_names_file_and_key() -> None:
    files = metric_files()
    del files["imbalance"]["methods"]["MCBE (20)"]
    run = claims.Run(label="r", seed=0, metrics=files, paths={
        "evaluate": "r/evaluate.json", "imbalance": "r/imbalance.json",
        "generalize": "r/generalize.json"})
    with pytest.raises(claims.ClaimInputError, match=r"r/imbalance\.json.*'MCBE \(20\)'"):
        claims.select_runs([run], strict=True)
    files = metric_files()
    files["evaluate"]["by_members"] = files["evaluate"]["by_members"][:2]
    with pytest.raises(claims.ClaimInputError, match=r"by_members\[n_members=5\]"):
        claims.extract_inputs(claims.Run(label="r", seed=0, metrics=files))


# A `dvc exp show --json` document in DVC 3.67's schema (dvc/repo/experiments/serialize.py:
# ExpState / ExpRange / SerializableExp), trimmed to the keys read. As DVC does, the metrics
# hold only numbers and strings: lists such as by_members are gone.
def _state(rev: str, name: str | None, seed: int | None, timestamp: str | None,
           mcbe5: float = 0.79) -> dict[str, Any]:
    params = {"params.yaml": {"data": {"base": {"seed": seed}, "mcbe": {"n_estimators": 5}}}}
    return {
        "rev": rev, "name": name, "error": None, "experiments": None,
        "data": {
            "rev": rev, "timestamp": timestamp, "meta": {}, "deps": {}, "outs": {},
            "params": params if seed is not None else {},
            "metrics": {
                "metrics/evaluate.json": {"data": {
                    "n_members": 5, "multiclass": {"accuracy": 0.86},
                    "detection": {"member_index": 4,
                                  "ensemble": {"earliest_detection_s": 4.0},
                                  "member": {"earliest_detection_s": 4.0}}}},
                "metrics/imbalance.json": {"data": {"methods": {
                    "MCBE (5)": {"multiclass": {"accuracy": mcbe5}},
                    "MCBE (20)": {"multiclass": {"accuracy": 0.80}}}}},
                "metrics/generalize.json": {"data": {"n_estimators": 5}},
                "metrics/download.json": {"error": {"type": "FileNotFoundError", "msg": "x"}},
            },
        },
    }


def _range(state: dict[str, Any], executor_state: str | None) -> dict[str, Any]:
    executor = None if executor_state is None else {
        "state": executor_state, "name": "dvc-task",
        "local": {"root": None, "log": None, "pid": None, "returncode": 0, "task_id": "t"}}
    return {"revs": [state], "executor": executor, "name": state["name"]}


BASE = "c816567abb6992ab240793b082e5fa0cd4a54052"
EXP1_OLD = "1111111aaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaa"
EXP1_NEW = "2222222bbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbb"


def exp_show_document() -> list[dict[str, Any]]:
    workspace = _state("workspace", None, 0, None)
    baseline = _state(BASE, "main", 0, "2025-01-01T10:00:00")
    queued = _state("3333333ccccccccccccccccccccccccccccccccc", "queued-exp", 4, None)
    queued["data"]["metrics"] = {}
    broken = {"rev": "4444444ddddddddddddddddddddddddddddddddd", "name": "broken-exp",
              "data": None, "error": {"msg": "bad commit", "type": "SCMError"},
              "experiments": None}
    baseline["experiments"] = [
        _range(_state(EXP1_NEW, "newer-exp", 1, "2025-01-03T10:00:00", mcbe5=0.75), "success"),
        _range(_state(EXP1_OLD, "older-exp", 1, "2025-01-02T10:00:00"), None),
        _range(queued, "queued"),
        _range(broken, None),
    ]
    return [workspace, baseline]


def test_exp_show_document_gives_seeds_values_and_needs_the_full_files() -> None:
    runs, notes = claims.runs_from_exp_show(exp_show_document())
    assert [(r.label, r.seed, r.rev) for r in runs] == [
        ("workspace", 0, "workspace"), ("commit main", 0, BASE),
        ("experiment 'newer-exp' (rev 2222222)", 1, EXP1_NEW),
        ("experiment 'older-exp' (rev 1111111)", 1, EXP1_OLD)]
    assert runs[0].timestamp is None
    assert runs[2].timestamp == datetime(2025, 1, 3, 10)
    assert runs[2].paths["imbalance"] == "metrics/imbalance.json"
    assert runs[2].metrics["imbalance"]["methods"]["MCBE (5)"]["multiclass"]["accuracy"] == 0.75
    assert any("queued-exp" in n and "queued" in n for n in notes)
    assert any("broken-exp" in n and "bad commit" in n for n in notes)

    # What DVC shows is not enough: by_members was dropped.
    with pytest.raises(claims.ClaimInputError,
                       match=r"metrics/evaluate\.json of workspace: missing key 'by_members'"):
        claims.select_runs(runs)

    # With the full files (the command reads them from Git) the newest run of each seed wins.
    full = [run.with_metrics(metric_files(acc=(0.80, 0.80 + 0.01 * (k + 1))))
            for k, run in enumerate(runs)]
    selection = claims.select_runs(full, notes=notes)
    assert selection.seeds == [0, 1]
    assert [r.label for r in selection.runs] == ["commit main",
                                                 "experiment 'newer-exp' (rev 2222222)"]
    assert any(n.startswith("seed 1: 2 runs") and "newer-exp" in n for n in selection.notes)
    doc = claims.compute_claims(selection)
    assert doc["a_mcbe5_vs_1_accuracy"]["values"] == pytest.approx([0.02, 0.03])


def test_exp_show_rejects_a_document_that_is_not_a_list() -> None:
    with pytest.raises(claims.ClaimInputError, match=r"^exps\.json: not a dvc exp show"):
        claims.runs_from_exp_show({"rev": "workspace"}, source="exps.json")


def _write_run(root: Path, name: str, seed: int, files: dict[str, Any]) -> Path:
    run_dir = root / name
    run_dir.mkdir(parents=True)
    (run_dir / "params.yaml").write_text(yaml.safe_dump({"base": {"seed": seed}}))
    for key, data in files.items():
        (run_dir / f"{key}.json").write_text(json.dumps(data))
    return run_dir


def _one_error_line(output: str) -> str:
    lines = [line for line in output.splitlines() if line.strip()]
    assert len(lines) == 1, output
    assert lines[0].startswith("error: ")
    return lines[0]


def test_cli_writes_json_and_markdown_from_a_metrics_dir(tmp_path: Path) -> None:
    root = tmp_path / "runs"
    for i, seed in enumerate([2, 0, 1]):
        _write_run(root, f"seed{seed}", seed,
                   metric_files(acc=(0.80, 0.81 + 0.001 * i)))
    out_json, out_md = tmp_path / "out" / "claims.json", tmp_path / "out" / "claims.md"
    result = CliRunner().invoke(app, ["claims", "--metrics-dir", str(root), "--out-json",
                                      str(out_json), "--out-md", str(out_md)])
    assert result.exit_code == 0, result.output
    doc = json.loads(out_json.read_text())
    assert doc["n_seeds"] == 3
    assert doc["a_mcbe5_vs_1_accuracy"]["seeds"] == [0, 1, 2]
    for key in ("values", "seeds", "mean", "ci_low", "ci_high", "verdict", "expected",
                "source", "paper"):
        assert key in doc["d_ensemble_detection_gain_s"]
    markdown = out_md.read_text()
    assert "| claim | expected | per-seed values | mean | 95 % CI | verdict | paper |" \
        in markdown
    assert "(d) the ensemble detects earlier than one member" in markdown


def test_cli_malformed_file_is_one_line_naming_it(tmp_path: Path) -> None:
    root = tmp_path / "runs"
    _write_run(root, "a", 0, metric_files())
    bad = _write_run(root, "b", 1, metric_files())
    (bad / "generalize.json").write_text("{not json")
    runner = CliRunner()
    args = ["claims", "--metrics-dir", str(root), "--out-json", str(tmp_path / "c.json"),
            "--out-md", str(tmp_path / "c.md")]
    result = runner.invoke(app, args)
    assert result.exit_code == 1
    line = _one_error_line(result.output)
    assert str(bad / "generalize.json") in line and "not valid JSON" in line
    assert not (tmp_path / "c.json").exists()

    files = metric_files()
    del files["evaluate"]["detection"]["ensemble"]["mean"]
    (bad / "generalize.json").write_text(json.dumps(files["generalize"]))
    (bad / "evaluate.json").write_text(json.dumps(files["evaluate"]))
    result = runner.invoke(app, args)
    assert result.exit_code == 1
    line = _one_error_line(result.output)
    assert str(bad / "evaluate.json") in line
    assert "'detection.ensemble.mean'" in line


def test_cli_exp_json_reads_the_workspace_files_and_rejects_stripped_runs(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)  # not a Git repository: the commits' full files are unreadable
    document = exp_show_document()
    (tmp_path / "exps.json").write_text(json.dumps(document))
    runner = CliRunner()
    result = runner.invoke(app, ["claims", "--exp-json", "exps.json"])
    assert result.exit_code == 1
    assert "missing key 'by_members'" in _one_error_line(result.output)

    # The workspace's files are read from disk in full.
    (tmp_path / "metrics").mkdir()
    for key, data in metric_files().items():
        (tmp_path / "metrics" / f"{key}.json").write_text(json.dumps(data))
    result = runner.invoke(app, ["claims", "--exp-json", "exps.json"])
    assert result.exit_code == 0, result.output
    doc = json.loads((tmp_path / "metrics" / "claims.json").read_text())
    assert doc["n_seeds"] == 1
    assert doc["runs"] == ["workspace"]
    assert doc["a_mcbe5_vs_1_accuracy"]["verdict"] == "not shown"
    assert (tmp_path / "metrics" / "claims.md").exists()

    result = runner.invoke(app, ["claims", "--exp-json", "exps.json", "--metrics-dir", "."])
    assert result.exit_code == 1
    assert "at most one" in _one_error_line(result.output)
