"""``studies/placement_decision.py``: paired differences by seed and the default they give."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tests.studies.loader import load_study


@pytest.fixture(scope="module")
def study():
    return load_study("placement_decision")


def _result(placement: str, accuracy: list[float], lk_fa: list[float],
            seeds: list[int]) -> dict:
    return {
        "where": {"mcbe.encoder_placement": placement} if placement == "per_learner" else {},
        "seeds": seeds,
        "a_accuracy": {"title": "(a) accuracy", "expected": "> 0", "unit": "accuracy",
                       "seeds": seeds, "values": accuracy},
        "combined": {"rule": "not a claim with values"},
        "real_road": {"measures": {"lk_false_alarm_rate": {
            "title": "LK false alarms", "comparison": "<=", "unit": "share",
            "values": lk_fa}}},
    }


def test_paired_differences_and_interval(study):
    shared = _result("shared", [0.010, 0.020, 0.030], [0.10, 0.20, 0.30], [0, 1, 2])
    # per_learner listed in another seed order: pairing goes by seed, not by position
    per_learner = _result("per_learner", [0.050, 0.012, 0.024], [0.31, 0.12, 0.22], [2, 0, 1])
    rows = study.compare(shared, per_learner)
    acc = rows["a_accuracy"]
    assert acc["difference"]["values"] == pytest.approx([0.002, 0.004, 0.020])
    # mean 0.008 2/3, sd of (0.002, 0.004, 0.020) = 0.009866..., t(0.975, 2) = 4.302653
    half = 4.302653 * 0.0098658 / 3 ** 0.5
    assert acc["difference"]["mean"] == pytest.approx(0.0086667, abs=1e-6)
    assert acc["difference"]["low"] == pytest.approx(0.0086667 - half, abs=1e-5)
    assert acc["seeds_per_learner_better"] == 3
    assert acc["per_learner_worse"] is False
    fa = rows["real_lk_false_alarm_rate"]
    assert fa["better"] == "smaller"
    assert fa["difference"]["values"] == pytest.approx([0.02, 0.02, 0.01])
    assert fa["seeds_per_learner_better"] == 0
    assert fa["per_learner_worse"] is True  # interval entirely above 0, smaller is better
    assert study.decision(rows) == {"default": "shared",
                                    "measures_keeping_shared": ["real_lk_false_alarm_rate"],
                                    "rule": study.decision(rows)["rule"]}


def test_no_measure_worse_gives_per_learner(study, tmp_path):
    shared = _result("shared", [0.010, 0.020, 0.030], [0.20, 0.20, 0.20], [0, 1, 2])
    per_learner = _result("per_learner", [0.011, 0.019, 0.032], [0.21, 0.18, 0.20], [0, 1, 2])
    paths = []
    for name, result in (("s.json", shared), ("p.json", per_learner)):
        paths.append(tmp_path / name)
        paths[-1].write_text(json.dumps(result))
    out = tmp_path / "decision.json"
    study.main(paths[0], paths[1], shared_runs=None, per_learner_runs=None, out=out)
    written = json.loads(out.read_text())
    assert written["decision"]["default"] == "per_learner"
    assert written["n_seeds"] == 3
    assert "**per_learner**" in out.with_suffix(".md").read_text()


def test_swapped_inputs_are_refused(study, tmp_path):
    shared = _result("shared", [0.01, 0.02], [0.2, 0.2], [0, 1])
    per_learner = _result("per_learner", [0.01, 0.02], [0.2, 0.2], [0, 1])
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    a.write_text(json.dumps(per_learner))
    b.write_text(json.dumps(shared))
    with pytest.raises(Exception, match=r"mcbe\.encoder_placement=per_learner"):
        study.main(a, b, shared_runs=None, per_learner_runs=None, out=tmp_path / "out.json")


def _runs(root: Path, accuracies: dict[int, float]) -> Path:
    for seed, accuracy in accuracies.items():
        run = root / f"seed-{seed}"
        run.mkdir(parents=True)
        (run / "params.yaml").write_text(f"base:\n  seed: {seed}\n")
        (run / "evaluate.json").write_text(json.dumps({
            "multiclass": {"accuracy": accuracy,
                           "recall": {"LCL": 0.9, "LK": 0.7, "LCR": accuracy - 0.1}},
            "adopted": {"f1": 0.93}}))
    return root


def test_simulated_figures_come_from_the_run_directories(study, tmp_path):
    shared = _result("shared", [0.010, 0.020, 0.030], [0.20, 0.20, 0.20], [0, 1, 2])
    per_learner = _result("per_learner", [0.011, 0.021, 0.031], [0.20, 0.20, 0.20], [0, 1, 2])
    paths = [tmp_path / "s.json", tmp_path / "p.json"]
    paths[0].write_text(json.dumps(shared))
    paths[1].write_text(json.dumps(per_learner))
    # per_learner's simulated accuracy is lower on every seed, by 0.010, 0.012 and 0.011
    study.main(paths[0], paths[1],
               shared_runs=_runs(tmp_path / "rs", {0: 0.820, 1: 0.830, 2: 0.810}),
               per_learner_runs=_runs(tmp_path / "rp", {2: 0.799, 0: 0.810, 1: 0.818}),
               out=tmp_path / "d.json")
    written = json.loads((tmp_path / "d.json").read_text())
    accuracy = written["measures"]["simulated_accuracy"]
    assert accuracy["seeds"] == [0, 1, 2]
    assert accuracy["difference"]["values"] == pytest.approx([-0.010, -0.012, -0.011])
    assert accuracy["per_learner_worse"] is True
    assert written["measures"]["simulated_adopted_f1"]["difference"]["mean"] == 0.0
    assert written["decision"]["default"] == "shared"
    assert "simulated_accuracy" in written["decision"]["measures_keeping_shared"]
