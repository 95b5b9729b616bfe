"""``generalize`` stage: US-101 → I-80 and I-80 → US-101, with and without static features.

Reuses the ``train_ae``/``train_mcbe`` code paths on one site and scores the other
(:func:`laneintent.experiments.generalization.run_generalization`), keyed like the paper's
tables "US-101 model on I80 data" and "I80 model on US-101 data": AE-SVM, AE-SVM<k>, AE-SVM★
(``AE-SVM*``) and AE-SVM<k>★, with 95 % bootstrap intervals over target vehicles.
"""

from __future__ import annotations

from pathlib import Path

import typer

from laneintent.artifacts import write_json
from laneintent.data.windows.io import WindowSet, load_window_set
from laneintent.errors import ConfigError
from laneintent.experiments.generalization import run_generalization
from stages._common import PARAMS_OPTION_HELP, run_stage, stage_configs
from stages._models import window_files

app = typer.Typer(add_completion=False, help=__doc__)


@app.command()
def main(
    windows: Path = typer.Option(Path("data/windows"), help="Window directory (preprocess)."),
    metrics: Path = typer.Option(Path("metrics/generalize.json"), help="Metrics JSON."),
    params: Path = typer.Option(Path("params.yaml"), help=PARAMS_OPTION_HELP),
) -> None:
    """Cross-site generalization of the AE-SVM with and without the static features."""

    def run() -> None:
        base, ae_config, mcbe_config, eval_config, config = stage_configs(
            params, "base", "train_ae", "mcbe", "evaluate", "generalize")
        if set(base.sites) != {"us101", "i80"}:
            raise ConfigError("params: base.sites: generalize needs both us101 and i80")

        def load(site: str, split: str | None) -> WindowSet:
            return load_window_set(window_files(windows, (site,)), split)

        report = run_generalization(load, ae_config, mcbe_config, eval_config, config,
                                    base.seed, log=lambda line: typer.echo(line, err=True))
        write_json(report, metrics)

    run_stage(run)


if __name__ == "__main__":
    app()
