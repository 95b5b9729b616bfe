"""``baselines`` stage: the paper's comparison models and the imbalance comparators.

Reads ``<windows>/<site>.parquet`` for every site in ``base.sites`` (both sites combined) and
writes two metrics files:

``--baselines-out`` (``metrics/baselines.json``)
    The paper's undersampling protocol (§IV-A, Table "Baseline performance by adopted
    metrics", :mod:`laneintent.experiments.protocol`): sparse LC windows, LK undersampled to
    balance the
    training and the test set; V-CNN, SP-LSTM, SP-CNN, AE-SVM and AE-SVM★ (``AE-SVM*``) with
    adopted precision/recall/F1, accuracy and "LK Rec." on the removed LK windows.
``--imbalance-out`` (``metrics/imbalance.json``)
    Beyond the paper (:mod:`laneintent.experiments.imbalance`): on one encoder and one balanced
    test set,
    no balancing, random undersampling, a class-weighted SVM, SMOTE, imbalanced-learn's
    EasyEnsemble and BalancedBagging, and MCBE — per-class recall, accuracy, adopted F1 with
    95 % bootstrap intervals over test vehicles, and how many LK windows each one used.

Both files are computed before either is written, each written atomically.
"""

from __future__ import annotations

import contextlib
import time
from pathlib import Path

import torch
import typer
from threadpoolctl import threadpool_limits

from laneintent.artifacts import split_timings, write_json
from laneintent.config import BaseConfig, BaselinesConfig, EvaluateConfig
from laneintent.data.windows.io import load_window_set
from laneintent.experiments.imbalance import run_imbalance
from laneintent.experiments.protocol import run_protocol
from stages._common import PARAMS_OPTION_HELP, run_stage, stage_configs
from stages._models import window_files

app = typer.Typer(add_completion=False, help=__doc__)


def _echo(message: str) -> None:
    typer.echo(message, err=True)


@app.command()
def main(
    windows: Path = typer.Option(Path("data/windows"), help="Window directory (preprocess)."),
    baselines_out: Path = typer.Option(Path("metrics/baselines.json"),
                                       help="Metrics JSON of the paper's baselines."),
    imbalance_out: Path = typer.Option(Path("metrics/imbalance.json"),
                                       help="Metrics JSON of the imbalance comparators."),
    timings_out: Path = typer.Option(Path("metrics/baselines_timings.json"),
                                     help="Wall-clock seconds of each fit (not a metric)."),
    params: Path = typer.Option(Path("params.yaml"), help=PARAMS_OPTION_HELP),
) -> None:
    """Train and score the paper's baselines and the imbalance comparators."""

    def run() -> None:
        base, config, measures = stage_configs(params, "base", "baselines", "evaluate")
        if config.threads:
            torch.set_num_threads(config.threads)
        limits = (threadpool_limits(config.threads) if config.threads
                  else contextlib.nullcontext())
        with limits:
            compute(base, config, measures)

    def compute(base: BaseConfig, config: BaselinesConfig, measures: EvaluateConfig) -> None:
        files = window_files(windows, base.sites)
        train, test = load_window_set(files, "train"), load_window_set(files, "test")
        _echo(f"baselines: {len(train)} training windows {train.class_counts()}, "
              f"{len(test)} test windows {test.class_counts()}")
        started = time.perf_counter()
        baselines = run_protocol(train, test, config, measures, base.seed, log=_echo)
        baselines = {"sites": list(base.sites), **baselines,
                     "wall_s": round(time.perf_counter() - started, 2)}
        started = time.perf_counter()
        imbalance = run_imbalance(train, test, config, measures, base.seed, log=_echo)
        imbalance = {"sites": list(base.sites), **imbalance,
                     "wall_s": round(time.perf_counter() - started, 2)}
        baselines_metrics, baselines_timings = split_timings(baselines)
        imbalance_metrics, imbalance_timings = split_timings(imbalance)
        write_json(baselines_metrics, baselines_out)
        write_json(imbalance_metrics, imbalance_out)
        write_json({"baselines": baselines_timings, "imbalance": imbalance_timings},
                   timings_out)
        _echo(f"baselines: wrote {baselines_out} ({baselines['wall_s']} s) and "
              f"{imbalance_out} ({imbalance['wall_s']} s); timings in {timings_out}")

    run_stage(run)


if __name__ == "__main__":
    app()
