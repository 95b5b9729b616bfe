"""``python -m stages.live`` on the tiny fixture's models, a 10 s scene, as in dvc.yaml."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from tests.stages.tiny import headline_beside, invoke, last_error_line, train_models, write_params

pytestmark = pytest.mark.slow


def _live(models: Path, metrics: Path, plots: Path, params: Path, *extra: object):
    from stages.live import app

    return invoke(app, "--models", models, "--metrics",
                  headline_beside(metrics), "--details", metrics, "--plots", plots,
                  "--params", params, *extra)


def test_live_stage_writes_metrics_and_the_lead_time_histogram(tmp_path: Path) -> None:
    trained = train_models(tmp_path)
    params = write_params(tmp_path / "live_params.yaml",
                          download={"sim": {"warmup_s": 20.0}},
                          live={"duration_s": 10.0, "threshold": 0.2, "bootstrap_resamples": 20,
                                "histogram_bin_s": 0.5, "decision": "fixed"},
                          operating={"thresholds": [0.2, 0.3], "consecutive_steps": [3]})
    metrics, plots = tmp_path / "metrics" / "live.json", tmp_path / "metrics" / "plots"
    result = _live(trained.ae.parent, metrics, plots, params)
    assert result.exit_code == 0, result.output
    live = json.loads(metrics.read_text())
    assert live["steps"] == 100 and live["simulated_s"] == 10.0
    assert live["site"] == "us101" and live["recording"] == "0820am-0835am"
    assert live["threshold"] == 0.2 and live["consecutive_steps"] == 3
    assert live["vehicles_per_step"]["max"] >= live["windows_per_step"]["max"] > 0
    for stage in ("loop", "sumo", "windows", "predict"):
        assert 0 < live["latency"][stage]["p50_ms"] <= live["latency"][stage]["p99_ms"]
    assert live["latency"]["threads"] == 1
    events = live["events"]
    assert set(events["announced_lead_ge"]) == {"1s", "2s"}
    lines = (plots / "live_lead_time.csv").read_text().splitlines()
    assert lines[0] == "lead_s,crossings"
    assert [line.split(",")[0] for line in lines[1:]] == ["0", "0.5", "1", "1.5", "2", "2.5",
                                                          "3", "3.5"]
    assert sum(int(line.split(",")[1]) for line in lines[1:]) == events["lane_changes_announced"]
    assert (plots / "live_lead_time.png").stat().st_size > 1000
    assert "live:" in result.stderr
    # The fixed point beside (here the run's own point) and the curve over operating's grid.
    assert live["decision"] == {"source": "fixed", "threshold": 0.2, "consecutive_steps": 3}
    assert live["fixed"]["events"] == events
    with (plots / "live_operating_curve.csv").open() as handle:
        curve = list(csv.DictReader(handle))
    assert [(row["source"], row["consecutive_steps"], row["threshold"]) for row in curve] == [
        ("live", "3", "0.2"), ("live", "3", "0.3")]
    assert float(curve[0]["false_alarms_per_vehicle_hour"]) == events[
        "false_alarms_per_vehicle_hour"]
    headline = json.loads(headline_beside(metrics).read_text())
    assert headline["fixed"]["events"]["false_alarms_per_vehicle_hour"] == events[
        "false_alarms_per_vehicle_hour"]
    # At the operating stage's chosen point, read from its details.
    operating = tmp_path / "operating.json"
    operating.write_text(json.dumps({"chosen": {"threshold": 0.3, "consecutive_steps": 2}}))
    chosen_params = write_params(tmp_path / "chosen_params.yaml",
                                 download={"sim": {"warmup_s": 20.0}},
                                 live={"duration_s": 10.0, "threshold": 0.2,
                                       "bootstrap_resamples": 20})
    metrics = tmp_path / "chosen" / "live.json"
    result = _live(trained.ae.parent, metrics, tmp_path / "chosen" / "plots", chosen_params,
                   "--operating", operating)
    assert result.exit_code == 0, result.output
    chosen = json.loads(metrics.read_text())
    assert chosen["decision"] == {"source": "chosen", "threshold": 0.3, "consecutive_steps": 2}
    assert (chosen["threshold"], chosen["consecutive_steps"]) == (0.3, 2)
    # The same scene and probabilities: the fixed point replayed is the fixed run's figures.
    assert chosen["fixed"]["events"] == events


def test_live_stage_without_models_is_a_one_line_error(tmp_path: Path) -> None:
    params = write_params(tmp_path / "params.yaml", live={"duration_s": 1.0})
    metrics = tmp_path / "live.json"
    result = _live(tmp_path / "nothing", metrics, tmp_path / "plots", params)
    assert result.exit_code == 1
    assert last_error_line(result).startswith("error: ")
    assert "model manifest not found" in last_error_line(result)
    assert not metrics.exists()


def test_live_stage_without_an_operating_point_is_a_one_line_error(tmp_path: Path) -> None:
    trained = train_models(tmp_path)
    params = write_params(tmp_path / "params.yaml", live={"duration_s": 1.0})
    metrics = tmp_path / "live.json"
    result = _live(trained.ae.parent, metrics, tmp_path / "plots", params,
                   "--operating", tmp_path / "missing.json")
    assert result.exit_code == 1
    assert "missing.json" in last_error_line(result)
    assert "run the operating stage" in last_error_line(result)
    assert not metrics.exists()


def test_live_stage_rejects_an_unknown_recording(tmp_path: Path) -> None:
    params = write_params(tmp_path / "params.yaml", live={"recording": "rush"})
    result = _live(tmp_path / "models", tmp_path / "live.json", tmp_path / "plots", params)
    assert result.exit_code == 1
    assert "live.recording" in last_error_line(result)
