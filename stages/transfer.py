"""``transfer`` stage: the ensemble trained on simulated data, scored on real NGSIM US-101.

The real reference sample (``src/laneintent/data/reference/``, or ``transfer.sample``) is windowed
with the ``preprocess`` settings, every LK window kept, all of it test data, and scored as
``evaluate`` scores its test set: balanced and on all windows, LK false alarms, lane-change
events (flagged at TTLC >= 1/2/3 s, continuous lead) with intervals over vehicles — once as
recorded and once with raw-NGSIM-like tracking noise added (``transfer.added_noise``).

Also writes ``metrics/fidelity.json``: the distributions the classifier reads, simulated
US-101 against the real sample (:mod:`laneintent.evaluation.fidelity`), and the figures
``<plots>/transfer_lc_probability_vs_ttlc.png`` (with its DVC plot data
``transfer_detection.csv``) and ``<plots>/fidelity.png``.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import typer

from laneintent.artifacts import write_json
from laneintent.config import (
    AETrainConfig,
    BaseConfig,
    EvaluateConfig,
    MCBEConfig,
    PreprocessConfig,
    TransferConfig,
)
from laneintent.data.reference import REFERENCE_SITE, load_reference_sample, reference_geometry
from laneintent.data.sites import SiteGeometry
from laneintent.data.stats import trajectory_figures
from laneintent.data.windows.io import load_window_set, read_trajectories
from laneintent.errors import DataError
from laneintent.evaluation.fidelity import fidelity_report, window_measures
from laneintent.evaluation.plots import (
    transfer_detection_rows,
    write_fidelity_figure,
    write_transfer_data,
    write_transfer_figure,
)
from laneintent.experiments.ae_svm import load_shared_encoder, member_probabilities
from laneintent.experiments.transfer import reference_windows, score_windows, with_added_noise
from laneintent.models.checkpoints import load_ensemble
from stages._common import PARAMS_OPTION_HELP, load_params, run_stage, section

app = typer.Typer(add_completion=False, help=__doc__)


def simulated_lane_changes_per_vehicle(raw_site: Path) -> float:
    """Lane changes per vehicle over the simulated recordings of one site."""
    geometry = SiteGeometry.from_json(raw_site / "geometry.json")
    changes = vehicles = 0
    for path in sorted(raw_site.glob("*.parquet")):
        figures = trajectory_figures(read_trajectories(path, geometry), geometry)
        changes += figures["lane_changes_left"] + figures["lane_changes_right"]
        vehicles += figures["vehicles"]
    return round(changes / vehicles, 4) if vehicles else 0.0


def headline(result: dict) -> dict[str, object]:
    """The figures the issue's targets name, one level deep for ``dvc metrics show``."""
    balanced = result["balanced"]
    events = result["events"]
    return {
        "balanced_accuracy": balanced["multiclass"]["accuracy"],
        "adopted_f1": balanced["adopted"]["f1"],
        "lcr_recall": balanced["multiclass"]["recall"]["LCR"],
        "lcl_recall": balanced["multiclass"]["recall"]["LCL"],
        "lk_false_alarm_rate": result["lk_false_alarm_rate"]["value"],
        "flagged_ttlc_ge_1s": events["flagged"]["ttlc_ge_1s"],
        "median_lead_s": events["median_lead_s"],
    }


@app.command()
def main(
    windows: Path = typer.Option(Path("data/windows"), help="Window directory (preprocess)."),
    raw: Path = typer.Option(Path("data/raw"), help="Trajectory tables (download)."),
    ae: Path = typer.Option(Path("models/ae"), help="Autoencoder directory (train_ae)."),
    mcbe: Path = typer.Option(Path("models/mcbe"), help="Ensemble directory (train_mcbe)."),
    evaluate: Path = typer.Option(Path("metrics/evaluate.json"),
                                  help="The simulated test set's measures (evaluate)."),
    metrics: Path = typer.Option(Path("metrics/transfer.json"), help="Transfer metrics JSON."),
    fidelity: Path = typer.Option(Path("metrics/fidelity.json"), help="Fidelity JSON."),
    plots: Path = typer.Option(Path("metrics/plots"), help="Plot data and figures."),
    params: Path = typer.Option(Path("params.yaml"), help=PARAMS_OPTION_HELP),
) -> None:
    """Score the trained ensemble on the real reference sample; compare the distributions."""

    def run() -> None:
        all_params = load_params(params)
        base = section(all_params, BaseConfig, "base")
        preprocess = section(all_params, PreprocessConfig, "preprocess")
        ae_config = section(all_params, AETrainConfig, "train_ae")
        mcbe_config = section(all_params, MCBEConfig, "mcbe")
        settings = section(all_params, EvaluateConfig, "evaluate")
        config = section(all_params, TransferConfig, "transfer")
        if REFERENCE_SITE not in base.sites:
            raise DataError(f"the reference sample is {REFERENCE_SITE}: base.sites must "
                            f"include it to compare simulated and real windows")
        try:
            simulated_result = json.loads(evaluate.read_text())
        except (OSError, ValueError):
            raise DataError("not readable (run the evaluate stage)", path=evaluate) from None

        sample = load_reference_sample(config.sample or None)
        geometry = reference_geometry()
        variants = {
            "clean": sample.table,
            "noisy": with_added_noise(sample.table, config.added_noise, base.seed),
        }
        encoder = load_shared_encoder(ae, mcbe_config, ae_config)
        ensemble = load_ensemble(mcbe)
        scored = {}
        real_windows = None
        for name, table in variants.items():
            windowed = reference_windows(table, geometry, preprocess, base.seed)
            if name == "clean":
                real_windows = windowed
            proba = member_probabilities(ensemble, windowed, mcbe_config, encoder)
            scored[name] = score_windows(windowed, proba, settings, settings.event_thresholds_s,
                                         base.seed, "transfer")
        clean = scored["clean"]
        simulated_accuracy = simulated_result["multiclass"]["accuracy"]
        result = {
            "sample": {
                "site": sample.site,
                "file": config.sample or "laneintent/data/reference/us101-excerpt.txt.gz",
                "rows": sample.table.num_rows,
                "vehicles": int(len(np.unique(sample.table.column("vehicle_id").to_numpy()))),
            },
            "summary": {
                "real": headline(clean),
                "real_noisy": headline(scored["noisy"]),
                "simulated_accuracy": simulated_accuracy,
                "accuracy_gap": simulated_accuracy - clean["balanced"]["multiclass"]["accuracy"],
            },
            "added_noise": {
                "lateral_m": config.added_noise.lateral_m,
                "longitudinal_m": config.added_noise.longitudinal_m,
                "correlation_s": config.added_noise.correlation_s,
                "jitter_m": config.added_noise.jitter_m,
            },
            **scored,
        }

        simulated_windows = load_window_set([windows / f"{REFERENCE_SITE}.parquet"], None)
        per_vehicle = {
            "simulated": simulated_lane_changes_per_vehicle(raw / REFERENCE_SITE),
            "real": trajectory_figures(sample.table, geometry)["lane_changes_per_vehicle"],
        }
        simulated_measures = window_measures(simulated_windows, preprocess.synthetic_ahead_m)
        real_measures = window_measures(real_windows, preprocess.synthetic_ahead_m)
        report = fidelity_report(simulated_measures, real_measures, per_vehicle)
        rows = transfer_detection_rows(simulated_result["detection"],
                                       clean["balanced"]["detection"],
                                       scored["noisy"]["balanced"]["detection"])
        write_transfer_data(rows, plots / "transfer_detection.csv")
        write_transfer_figure(rows, plots / "transfer_lc_probability_vs_ttlc.png",
                              "Simulated test set vs real US-101")
        write_fidelity_figure(simulated_measures, real_measures, plots / "fidelity.png",
                              "Simulated US-101 vs real US-101 sample")
        write_json(report, fidelity)
        write_json(result, metrics)
        real = result["summary"]["real"]
        typer.echo(f"transfer: {clean['n_windows']} real windows {clean['class_counts']}; "
                   f"balanced accuracy {real['balanced_accuracy']:.3f} (simulated "
                   f"{simulated_accuracy:.3f}), adopted F1 {real['adopted_f1']:.3f}, "
                   f"flagged at TTLC>=1 s {real['flagged_ttlc_ge_1s']}, median lead "
                   f"{real['median_lead_s']} s", err=True)

    run_stage(run)


if __name__ == "__main__":
    app()
