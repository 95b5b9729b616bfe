"""``studies/seed_spread.py --baselines-from``: baselines outputs are shared only between runs
that agree on every param ``baselines`` reads."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml

from tests.studies.loader import load_study

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def seed_spread():
    return load_study("seed_spread")


@pytest.fixture()
def params() -> dict:
    return yaml.safe_load((ROOT / "params.yaml").read_text())


def test_a_placement_change_keeps_baselines_interchangeable(seed_spread, params):
    changed = seed_spread.with_overrides(params, 0, ["mcbe.encoder_placement=per_learner"])
    assert seed_spread.baselines_params_differ(seed_spread.with_overrides(params, 0, []),
                                               changed) == []


@pytest.mark.parametrize(("override", "listed"), [
    ("baselines.threads=2", "baselines.threads"),
    ("evaluate.bootstrap_resamples=7", "evaluate.bootstrap_resamples"),
    ("baselines.imbalance.members=[1, 2]", "baselines.imbalance.members"),
])
def test_a_param_baselines_reads_is_named(seed_spread, params, override, listed):
    assert seed_spread.baselines_params_differ(
        seed_spread.with_overrides(params, 0, []),
        seed_spread.with_overrides(params, 0, [override])) == [listed]
    assert seed_spread.baselines_params_differ(
        seed_spread.with_overrides(params, 0, []),
        seed_spread.with_overrides(params, 1, [])) == ["base.seed"]


def _cell(tmp_path: Path, params: dict) -> Path:
    cell = tmp_path / "cell"
    (cell / "metrics").mkdir(parents=True)
    (cell / "params.yaml").write_text(yaml.safe_dump(params))
    for name in ("evaluate.json", "transfer.json", "generalize.json"):
        (cell / "metrics" / name).write_text("{}")
    return cell


def test_claims_run_copies_or_refuses(seed_spread, params, tmp_path, monkeypatch):
    ran = []
    monkeypatch.setattr(seed_spread, "run_stage", lambda name, *a: ran.append(name))
    earlier = tmp_path / "earlier" / "seed-0"
    earlier.mkdir(parents=True)
    (earlier / "params.yaml").write_text(yaml.safe_dump(seed_spread.with_overrides(params, 0, [])))
    (earlier / "imbalance.json").write_text(json.dumps({"methods": {"MCBE": 0.75}}))
    cell = _cell(tmp_path, seed_spread.with_overrides(
        params, 0, ["mcbe.encoder_placement=per_learner"]))
    seed_spread.claims_run(cell, tmp_path / "run", baselines_from=earlier)
    assert ran == ["generalize"]  # baselines not run
    assert json.loads((tmp_path / "run" / "imbalance.json").read_text()) == {
        "methods": {"MCBE": 0.75}}

    other = _cell(tmp_path / "b", seed_spread.with_overrides(params, 0, ["baselines.threads=2"]))
    with pytest.raises(SystemExit, match=r"baselines\.threads"):
        seed_spread.claims_run(other, tmp_path / "run-b", baselines_from=earlier)
    assert not (tmp_path / "run-b").exists()
