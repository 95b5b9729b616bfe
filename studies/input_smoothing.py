"""Smoothing a simulation-trained model's noisy real input -> studies/results/input_smoothing.json.

A study run by hand, not a speed target: the trained default models score the real US-101
reference sample with the heavy stress-test noise added (``transfer.heavy_noise``, the
``heavy`` scoring of the ``transfer`` stage; raw NGSIM's own noise, ``transfer.added_noise``,
is too small for a filter to help: ``docs/real-roads.md``), its windows built with each causal
Savitzky-Golay filter of a grid (and without one), the model unchanged. Per filter: the lane
keepers' |v_y| the classifier reads (median, 90th percentile, KS to the clean sample's) and the
``transfer`` headline figures (balanced accuracy, LK false alarms, recalls, adopted F1). The
clean sample through the same filters shows what each costs when there is no noise to remove.

Needs trained models, e.g. after ``dvc repro``::

    python studies/input_smoothing.py
    python studies/input_smoothing.py --filters 2:11 --filters 1:7
"""

from __future__ import annotations

import dataclasses
import platform
import time
from pathlib import Path

import numpy as np
import typer
import yaml
from scipy.stats import ks_2samp

from laneintent.artifacts import write_json
from laneintent.config import SECTIONS, PreprocessConfig, SmoothingConfig, parse_section
from laneintent.data.reference import load_reference_sample, reference_geometry
from laneintent.data.windows.io import WindowSet
from laneintent.evaluation.fidelity import window_measures
from laneintent.experiments.ae_svm import load_shared_encoder, member_probabilities
from laneintent.experiments.transfer import (
    headline,
    reference_windows,
    score_windows,
    with_added_noise,
)
from laneintent.models.archive import load_ensemble

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_FILTERS = ["1:7", "1:11", "2:11", "2:15", "2:21"]
app = typer.Typer(add_completion=False, help=__doc__)


def parse_filter(text: str) -> SmoothingConfig:
    """``ORDER:WINDOW`` (e.g. ``2:11``) as a causal Savitzky-Golay config."""
    try:
        order, window = (int(part) for part in text.split(":"))
    except ValueError:
        raise typer.BadParameter(f"{text!r}: expected ORDER:WINDOW, e.g. 2:11") from None
    return SmoothingConfig(method="savgol", window=window, order=order)


def lane_keeper_speeds(windows: WindowSet, preprocess: PreprocessConfig) -> np.ndarray:
    """The lane keepers' |v_y| at the last history step (what ``fidelity.json`` compares)."""
    return np.asarray(window_measures(windows, preprocess.synthetic_ahead_m)["lk_abs_v_y"])


@app.command()
def main(
    models: Path = typer.Option(ROOT / "models", help="Directory with ae/ and mcbe/."),
    params: Path = typer.Option(ROOT / "params.yaml", help="params.yaml to read."),
    filters: list[str] = typer.Option(DEFAULT_FILTERS, help="Savitzky-Golay ORDER:WINDOW."),
    out: Path = typer.Option(ROOT / "studies" / "results" / "input_smoothing.json"),
) -> None:
    """Score the noisy (and the clean) real sample through each input filter."""
    all_params = yaml.safe_load(params.read_text())
    base, preprocess, ae_config, mcbe, settings, transfer = (
        parse_section(SECTIONS[name], all_params.get(name), name)
        for name in ("base", "preprocess", "train_ae", "mcbe", "evaluate", "transfer"))
    grid = [SmoothingConfig(method="none")] + [parse_filter(text) for text in filters]

    started = time.perf_counter()
    sample = load_reference_sample(transfer.sample or None)
    geometry = reference_geometry()
    encoder = load_shared_encoder(models / "ae", mcbe, ae_config)
    ensemble = load_ensemble(models / "mcbe")
    tables = {"clean": sample.table,
              "noisy": with_added_noise(sample.table, transfer.heavy_noise, base.seed)}
    recorded = lane_keeper_speeds(reference_windows(sample.table, geometry, preprocess,
                                                    base.seed), preprocess)
    rows = []
    for smoothing in grid:
        config = dataclasses.replace(preprocess, smoothing=smoothing)
        row: dict[str, object] = {"method": smoothing.method}
        if smoothing.method == "savgol":
            row.update(order=smoothing.order, window=smoothing.window)
        for name, table in tables.items():
            windows = reference_windows(table, geometry, config, base.seed)
            speeds = lane_keeper_speeds(windows, preprocess)
            proba = member_probabilities(ensemble, windows, mcbe, encoder)
            scored = score_windows(windows, proba, settings, settings.event_thresholds_s,
                                   base.seed, "transfer")
            row[name] = {
                "lk_abs_v_y": {"p50": round(float(np.median(speeds)), 4),
                               "p90": round(float(np.quantile(speeds, 0.9)), 4),
                               "ks_to_recorded": round(float(ks_2samp(speeds,
                                                                      recorded).statistic), 4)},
                **{key: round(value, 4) if isinstance(value, float) else value
                   for key, value in headline(scored).items()}}
        rows.append(row)
        noisy = row["noisy"]
        typer.echo(f"{row.get('order', '-')}:{row.get('window', '-')} noisy: balanced "
                   f"{noisy['balanced_accuracy']:.3f}, LK false alarms "  # type: ignore[index]
                   f"{noisy['lk_false_alarm_rate']:.3f}", err=True)  # type: ignore[index]
    # Recorded relative to the repository when inside it: the file is committed, and the
    # absolute path of the machine that made it says nothing to its reader.
    shown = models.resolve()
    shown = shown.relative_to(ROOT) if shown.is_relative_to(ROOT) else models
    write_json({"models": str(shown), "seed": base.seed,
                "added_noise": dataclasses.asdict(transfer.heavy_noise),
                "filters": rows, "seconds": round(time.perf_counter() - started, 1),
                "machine": {"platform": platform.platform(), "python": platform.python_version()}},
               out)
    typer.echo(f"→ {out}", err=True)


if __name__ == "__main__":
    app()
