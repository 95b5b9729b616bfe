"""``operating`` stage: the default operating point of the stream decision.

Scores every window (a stream, lane keeping included) of a seeded ``operating.vehicle_share``
of the simulated test vehicles and of every excerpt of the real sample; replays the live
announcer over the curve of every ``operating.thresholds`` and ``operating.consecutive_steps`` on a
*tuning* half of the vehicles, chooses the point of highest share announced
``operating.lead_s`` ahead within ``operating.max_false_alarms_per_vehicle_hour``, and measures
it and the fixed ``live.threshold`` / ``live.consecutive_steps`` point on the *report* half and
the real sample (:mod:`laneintent.experiments.operating_point`). Writes
``metrics/details/operating.json`` (every point, the calibration under the priors, the stream
counts, the chosen point: what ``live`` announces at), its headline ``metrics/operating.json``
and the curves and reliability bins as DVC plot data.
"""

from __future__ import annotations

from pathlib import Path

import typer

from stages._common import PARAMS_OPTION_HELP, pin_torch_threads, run_stage, stage_configs

app = typer.Typer(add_completion=False, help=__doc__)


@app.command()
def main(
    models: Path = typer.Option(Path("models"), help="Directory with ae/ and mcbe/."),
    raw: Path = typer.Option(Path("data/raw"), help="Simulated recordings (download)."),
    windows: Path = typer.Option(Path("data/windows"), help="Window directory (preprocess)."),
    metrics: Path = typer.Option(Path("metrics/operating.json"),
                                 help="Headline figures (JSON, the DVC metric)."),
    details: Path = typer.Option(Path("metrics/details/operating.json"),
                                 help="Every figure of the stage (JSON, a plain output)."),
    plots: Path = typer.Option(Path("metrics/plots"), help="Plot data directory."),
    params: Path = typer.Option(Path("params.yaml"), help=PARAMS_OPTION_HELP),
) -> None:
    """Choose the operating point on the tuning half and report it on the report half."""

    def run() -> None:
        # Imported once the arguments are checked: a usage error comes without waiting.
        import numpy as np

        from laneintent.evaluation.operating import CURVE_COLUMNS, curve_rows, write_rows
        from laneintent.experiments.operating_point import (
            RELIABILITY_COLUMNS,
            measure_operating_point,
            real_stream,
            reliability_rows,
            simulated_stream,
            split_vehicles,
            test_vehicle_keys,
        )
        from laneintent.headline import write_metrics
        from laneintent.predictor import Predictor

        pin_torch_threads()
        base, config, live, transfer = stage_configs(params, "base", "operating", "live",
                                                     "transfer")
        predictor = Predictor.load(models)
        tuning, report = split_vehicles(test_vehicle_keys(windows, base.sites),
                                        config.vehicle_share, base.seed)
        simulated = simulated_stream(predictor, raw, base.sites,
                                     np.concatenate([tuning, report]),
                                     base.seed, echo=lambda line: typer.echo(line, err=True))
        real = real_stream(predictor, base.seed, transfer.sample or None)
        result = measure_operating_point(simulated, tuning, report, real, predictor, config,
                                         (live.threshold, live.consecutive_steps), base.seed)
        curves = result["curves"]
        write_rows(curve_rows(curves["tuning"], "tuning") + curve_rows(curves["report"],
                                                                       "report"),
                   CURVE_COLUMNS, plots / "operating_curve_simulated.csv")
        write_rows(curve_rows(curves["real"], "real"), CURVE_COLUMNS,
                   plots / "operating_curve_real.csv")
        write_rows(reliability_rows(result), RELIABILITY_COLUMNS,
                   plots / "operating_reliability.csv")
        write_metrics("operating", result, metrics, details)
        chosen, measured = result["chosen"], result["report"]["chosen"]
        typer.echo(f"operating: chosen {chosen['threshold']} for {chosen['consecutive_steps']} "
                   f"steps (target {'reached' if chosen['target_reached'] else 'not reached'}); "
                   f"report half {measured['false_alarms_per_vehicle_hour']} false alarms per "
                   f"vehicle-hour, {measured['announced_lead_ge']['1s']} announced >= 1 s ahead",
                   err=True)

    run_stage(run, outputs=(metrics, details, plots))


if __name__ == "__main__":
    app()
