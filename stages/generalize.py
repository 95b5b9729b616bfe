"""``generalize`` stage: US-101 → I-80 and I-80 → US-101, with and without static features.

Reuses the ``train_ae``/``train_mcbe`` code paths (:mod:`laneintent.experiments.ae_svm`) on one
site and
scores the other, keyed like the paper's tables "US-101 model on I80 data" and "I80 model on
US-101 data": AE-SVM, AE-SVM<k>, AE-SVM★ (``AE-SVM*``) and AE-SVM<k>★, with 95 % bootstrap
intervals over target vehicles.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import typer

from laneintent.artifacts import write_json
from laneintent.config import (
    AETrainConfig,
    BaseConfig,
    EvaluateConfig,
    GeneralizeConfig,
    MCBEConfig,
)
from laneintent.data.windows.io import load_window_set
from laneintent.errors import ConfigError
from laneintent.evaluation.summary import bootstrap_summary, classification_summary, ensemble_proba
from laneintent.experiments.ae_svm import (
    balanced_test_set,
    fit_ensemble,
    member_probabilities,
    shared_encoder,
    train_autoencoder,
)
from stages._common import PARAMS_OPTION_HELP, load_params, run_stage, section
from stages._models import window_files

app = typer.Typer(add_completion=False, help=__doc__)

DIRECTIONS = (("us101", "i80"), ("i80", "us101"))


@app.command()
def main(
    windows: Path = typer.Option(Path("data/windows"), help="Window directory (preprocess)."),
    metrics: Path = typer.Option(Path("metrics/generalize.json"), help="Metrics JSON."),
    params: Path = typer.Option(Path("params.yaml"), help=PARAMS_OPTION_HELP),
) -> None:
    """Cross-site generalization of the AE-SVM with and without the static features."""

    def run() -> None:
        all_params = load_params(params)
        base = section(all_params, BaseConfig, "base")
        ae_config = section(all_params, AETrainConfig, "train_ae")
        mcbe_config = section(all_params, MCBEConfig, "mcbe")
        eval_config = section(all_params, EvaluateConfig, "evaluate")
        config = section(all_params, GeneralizeConfig, "generalize")
        if set(base.sites) != {"us101", "i80"}:
            raise ConfigError("params: base.sites: generalize needs both us101 and i80")
        k = config.n_estimators
        report: dict[str, object] = {"n_estimators": k, "target_split": config.target_split}
        for source, target in DIRECTIONS:
            seed = base.seed
            train = load_window_set(window_files(windows, (source,)), "train")
            split = None if config.target_split == "all" else "test"
            test = balanced_test_set(load_window_set(window_files(windows, (target,)), split),
                                     seed, f"generalize-{target}")
            model = scaler = None
            if mcbe_config.encoder_placement == "shared":
                model, scaler, _ = train_autoencoder(train, ae_config, seed)
            results: dict[str, object] = {"test_windows": test.class_counts()}
            for static in (False, True):
                member_config = replace(mcbe_config, n_estimators=k, static_features=static)
                encoder = None if model is None else shared_encoder(model, scaler,
                                                                    member_config, ae_config)
                ensemble = fit_ensemble(train, member_config, ae_config, encoder, seed)
                proba = member_probabilities(ensemble, test, member_config, encoder)
                star = "*" if static else ""
                for name, n in ((f"AE-SVM{star}", 1), (f"AE-SVM{k}{star}", k)):
                    p = ensemble_proba(proba, n)
                    summary = classification_summary(test.labels, p, test.ttlc, eval_config)
                    results[name] = {
                        **summary["multiclass"],
                        "adopted": summary["adopted"],
                        "bootstrap": bootstrap_summary(test.labels, p, test.ttlc,
                                                       test.vehicles, eval_config, seed),
                    }
                    typer.echo(f"generalize {source}→{target} {name}: accuracy "
                               f"{summary['multiclass']['accuracy']:.3f}", err=True)
            report[f"{source}_to_{target}"] = results
        write_json(report, metrics)

    run_stage(run)


if __name__ == "__main__":
    app()
