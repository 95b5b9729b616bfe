"""CLI tests of ``stages/report.py`` on small hand-written metrics files."""

from __future__ import annotations

import json
from pathlib import Path

from stages.report import app
from tests.stages import tiny

PREPROCESS = {"sites": {"us101": {"windows": {"LCL": 100, "LCR": 50, "LK": 850}}}}
ADOPTED_1 = {"precision": 0.914, "recall": 0.980, "f1": 0.946, "accuracy": 0.800}
ADOPTED_5 = {"precision": 0.920, "recall": 0.990, "f1": 0.954, "accuracy": 0.850}
EVALUATE = {
    "n_members": 5, "n_windows": 360,
    "by_members": [{"n_members": 1, "adopted": ADOPTED_1}, {"n_members": 5, "adopted": ADOPTED_5}],
    "bootstrap": {"accuracy": {"low": 0.811, "high": 0.872},
                  "adopted_f1": {"low": 0.931, "high": 0.967}},
    "detection": {"member_index": 3, "member": {"earliest_detection_s": 2.5},
                  "ensemble": {"earliest_detection_s": 3.1}},
}
GENERALIZE = {"us101_to_i80": {"AE-SVM5*": {
    "precision": {"LCL": 0.7, "LK": 0.6, "LCR": 0.5},
    "recall": {"LCL": 0.4, "LK": 0.3, "LCR": 0.2}, "accuracy": 0.321}}}


def write_metrics(directory: Path) -> dict[str, Path]:
    directory.mkdir(parents=True, exist_ok=True)
    files = {"download": {"source": "sim"}, "preprocess": PREPROCESS, "evaluate": EVALUATE,
             "generalize": GENERALIZE}
    paths = {}
    for name, content in files.items():
        paths[name] = directory / f"{name}.json"
        paths[name].write_text(json.dumps(content))
    return paths


def report(paths: dict[str, Path], out: Path, *figures: str):
    args: list[str | Path] = []
    for name, path in paths.items():
        args += [f"--{name}", path]
    for figure in figures:
        args += ["--figure", figure]
    return tiny.invoke(app, *args, "--out", out)


def test_tables_hold_our_numbers_beside_the_papers(tmp_path: Path) -> None:
    out = tmp_path / "metrics" / "report.md"
    result = report(write_metrics(tmp_path / "metrics"), out, "plots/confusion.png")
    assert result.exit_code == 0, result.output
    lines = out.read_text().splitlines()
    assert lines[0] == "# laneintent report"
    assert lines[2].startswith("**The data is simulated.**")
    assert "| us101 | ours | 100 (10.0 %) | 50 (5.0 %) | 850 (85.0 %) |" in lines
    assert "| us101 | paper | 30281 (3.3 %) | 19034 (2.1 %) | 874245 (94.7 %) |" in lines
    # Paper AE-SVM: P 0.904, R 0.982, F1 0.941, Acc 0.819; Δ = ours - paper.
    assert ("| AE-SVM | 0.904 | 0.914 | +0.010 | 0.982 | 0.980 | -0.002 | 0.941 | 0.946 | "
            "+0.005 | 0.819 | 0.800 | -0.019 |") in lines
    assert ("| AE-SVM5 | 0.912 | 0.920 | +0.008 | 0.991 | 0.990 | -0.001 | 0.949 | 0.954 | "
            "+0.005 | 0.833 | 0.850 | +0.017 |") in lines
    # No AE-SVM2 of ours: the paper's numbers stand alone.
    assert ("| AE-SVM2 | 0.907 | – | – | 0.986 | – | – | 0.945 | – | – | 0.827 | – | – |"
            in lines)
    assert any("AE-SVM5: accuracy [0.811, 0.872], adopted F1 [0.931, 0.967]." in line
               for line in lines)
    assert any("TTLC 2.5 s for one random member (#3) and from 3.1 s for the 5-member "
               "ensemble (ensemble earlier by +0.6 s" in line for line in lines)
    assert ("| AE-SVM5* | ours | 0.700 | 0.600 | 0.500 | 0.400 | 0.300 | 0.200 | 0.321 |"
            in lines)
    assert "- [plots/confusion.png](plots/confusion.png)" in lines
    assert not any(line.startswith("## Baseline") for line in lines)  # no --baselines given


def test_missing_or_broken_input_is_a_one_line_error(tmp_path: Path) -> None:
    paths = write_metrics(tmp_path / "metrics")
    out = tmp_path / "report.md"
    missing = tmp_path / "metrics" / "nowhere.json"
    result = report({**paths, "evaluate": missing}, out)
    assert result.exit_code == 1
    assert "Traceback" not in result.output
    assert tiny.last_error_line(result) == (
        f"error: {missing}: metrics file not found (run its stage first)")
    assert not out.exists()

    paths["generalize"].write_text("{not json")
    result = report(paths, out)
    assert result.exit_code == 1
    line = tiny.last_error_line(result)
    assert line.startswith(f"error: {paths['generalize']}: not valid JSON")
    assert len(result.stderr.strip().splitlines()) == 1
    assert not out.exists()
