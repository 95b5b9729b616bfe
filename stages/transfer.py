"""``transfer`` stage: the ensemble trained on simulated data, scored on real NGSIM US-101.

The real reference sample (``src/laneintent/data/reference/``, or ``transfer.sample``) is windowed
with the ``preprocess`` settings, every LK window kept, all of it test data, and scored as
``evaluate`` scores its test set: balanced and on all windows, LK false alarms, lane-change
events (flagged at TTLC >= 1/2/3 s, continuous lead) with intervals over vehicles, and one
row per event (``event_rows``: where the sample's errors sit) — as recorded, with raw
NGSIM's tracking noise added (``transfer.added_noise``, fitted to the shipped raw NGSIM rows),
with a heavy stress-test noise (``transfer.heavy_noise``), and each noisy one with its input
smoothed (``transfer.input_smoothing``) (:mod:`laneintent.experiments.real_road`); and the lane
keepers' lateral tracking noise of each beside the raw rows' (``lateral_noise``).

Also the fidelity report: the distributions the classifier reads, simulated US-101 against
the real sample (:mod:`laneintent.evaluation.fidelity`; trained without US-101, e.g. on highD,
the first of ``base.sites`` instead: ``compared_site``), lane changes per vehicle and
left/right from the download stage's details, the lane changes' lateral profile around the
crossing (that site's trajectory tables under ``--raw`` against the sample), the lane keepers'
|v_y| with the added noise, and the figures ``<plots>/transfer_lc_probability_vs_ttlc.png``
(with its DVC plot data ``transfer_detection.csv``), ``<plots>/fidelity.png`` and
``<plots>/fidelity_profile.png``.

Each result is written twice: its headline (``--metrics``, ``--fidelity``: the DVC metrics,
:mod:`laneintent.headline`) and everything (``--details``, ``--fidelity-details``).
"""

from __future__ import annotations

import json
from pathlib import Path

import typer

from laneintent.errors import DataError
from stages._common import (
    PARAMS_OPTION_HELP,
    pin_torch_threads,
    run_stage,
    site_recording_files,
    stage_configs,
)

app = typer.Typer(add_completion=False, help=__doc__)


def read_site_totals(download: Path) -> dict[str, dict[str, float]]:
    """Per site, the ``total`` of the download stage's details (lane changes, vehicles, ...)."""
    try:
        report = json.loads(download.read_text())
        return {site: dict(entry["total"]) for site, entry in report["sites"].items()}
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        raise DataError("not readable or without per-site totals (run the download stage)",
                        path=download) from None


def read_simulated_result(evaluate: Path) -> dict:
    """The ``evaluate`` stage's details of the simulated test set."""
    try:
        return json.loads(evaluate.read_text())
    except (OSError, ValueError):
        raise DataError("not readable (run the evaluate stage)", path=evaluate) from None


def echo_summary(result: dict) -> None:
    """One line: the real sample's headline figures beside the simulated accuracy."""
    clean, real = result["clean"], result["summary"]["real"]
    typer.echo(f"transfer: {clean['n_windows']} real windows {clean['class_counts']}; "
               f"balanced accuracy {real['balanced_accuracy']:.3f} (simulated "
               f"{result['summary']['simulated_accuracy']:.3f}), adopted F1 "
               f"{real['adopted_f1']:.3f}, flagged at TTLC>=1 s {real['flagged_ttlc_ge_1s']}, "
               f"median lead {real['median_lead_s']} s", err=True)


@app.command()
def main(
    windows: Path = typer.Option(Path("data/windows"), help="Window directory (preprocess)."),
    raw: Path = typer.Option(Path("data/raw"), help="Trajectory tables (download)."),
    download: Path = typer.Option(Path("metrics/details/download.json"),
                                  help="Per-site lane changes and vehicles (download)."),
    ae: Path = typer.Option(Path("models/ae"), help="Autoencoder directory (train_ae)."),
    mcbe: Path = typer.Option(Path("models/mcbe"), help="Ensemble directory (train_mcbe)."),
    evaluate: Path = typer.Option(Path("metrics/details/evaluate.json"),
                                  help="The simulated test set's measures (evaluate)."),
    metrics: Path = typer.Option(Path("metrics/transfer.json"),
                                 help="Headline transfer figures (JSON, the DVC metric)."),
    details: Path = typer.Option(Path("metrics/details/transfer.json"),
                                 help="Every transfer figure (JSON, a plain output)."),
    fidelity: Path = typer.Option(Path("metrics/fidelity.json"),
                                  help="Headline fidelity figures (JSON, the DVC metric)."),
    fidelity_details: Path = typer.Option(Path("metrics/details/fidelity.json"),
                                          help="Every fidelity figure (JSON, a plain output)."),
    plots: Path = typer.Option(Path("metrics/plots"), help="Plot data and figures."),
    params: Path = typer.Option(Path("params.yaml"), help=PARAMS_OPTION_HELP),
) -> None:
    """Score the trained ensemble on the real reference sample; compare the distributions."""

    def run() -> None:
        # Imported once the arguments are checked: a usage error comes without waiting.
        from laneintent.data.reference import load_reference_sample
        from laneintent.experiments.real_road import (
            TransferConfigs,
            compared_site,
            fidelity_of,
            lateral_noise_of,
            score_reference,
            transfer_result,
            write_transfer_figures,
        )
        from laneintent.headline import write_metrics

        pin_torch_threads()
        base, preprocess, ae_config, mcbe_config, settings, config = stage_configs(
            params, "base", "preprocess", "train_ae", "mcbe", "evaluate", "transfer")
        configs = TransferConfigs(preprocess=preprocess, train_ae=ae_config, mcbe=mcbe_config,
                                  evaluate=settings, transfer=config)
        site = compared_site(base.sites)
        totals = read_site_totals(download)
        if site not in totals:
            raise DataError(f"no totals of the site {site} (run the download stage)",
                            path=download)
        simulated_result = read_simulated_result(evaluate)
        sample = load_reference_sample(configs.transfer.sample or None)
        scored, real_windows = score_reference(sample, ae, mcbe, base.seed, configs)
        result = transfer_result(sample, configs.transfer, scored,
                                 simulated_result["multiclass"]["accuracy"],
                                 lateral_noise_of(sample, configs.transfer, base.seed))
        report, simulated_measures, real_measures, profile = fidelity_of(
            windows, site_recording_files(raw, site), totals, site, sample, real_windows,
            configs, base.seed)
        write_transfer_figures(plots, simulated_result, scored, simulated_measures,
                               real_measures, profile, site)
        write_metrics("fidelity", report, fidelity, fidelity_details)
        write_metrics("transfer", result, metrics, details)
        echo_summary(result)

    run_stage(run, outputs=(metrics, details, fidelity, fidelity_details, plots))


if __name__ == "__main__":
    app()
