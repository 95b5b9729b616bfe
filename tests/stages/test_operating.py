"""``python -m stages.operating``: bad input is one line and leaves no output (the whole stage
runs in tests/test_pipeline.py on the tiny pipeline)."""

from __future__ import annotations

from pathlib import Path

from tests.stages.tiny import headline_beside, invoke, last_error_line, write_params


def _operating(tmp_path: Path, params: Path, models: Path):
    from stages.operating import app

    details = tmp_path / "metrics" / "details" / "operating.json"
    return details, invoke(app, "--models", models, "--raw", tmp_path / "raw", "--windows",
                           tmp_path / "windows", "--metrics", headline_beside(details),
                           "--details", details, "--plots", tmp_path / "plots",
                           "--params", params)


def test_operating_stage_without_models_is_a_one_line_error(tmp_path: Path) -> None:
    details, result = _operating(tmp_path, write_params(tmp_path / "params.yaml"),
                                 tmp_path / "nothing")
    assert result.exit_code == 1
    assert "model manifest not found" in last_error_line(result)
    assert not details.exists() and not (tmp_path / "plots").exists()


def test_operating_stage_names_a_bad_key(tmp_path: Path) -> None:
    params = write_params(tmp_path / "params.yaml", operating={"vehicle_share": 2})
    details, result = _operating(tmp_path, params, tmp_path / "nothing")
    assert result.exit_code == 1
    assert last_error_line(result).startswith("error: ")
    assert "operating.vehicle_share = 2.0: must be <= 1" in last_error_line(result)
    assert not details.exists()
