"""``live`` stage: the trained predictor inside a running SUMO scene, every 0.1 s.

Runs ``live.duration_s`` of recording ``live.recording`` of ``live.site`` exactly as
``download.source = sim`` simulates it (``download.sim``, ``base.seed``), step by step through
libsumo, scoring every vehicle with a full history at every step with the models of ``train_ae``
/ ``train_mcbe`` (:mod:`laneintent.live`). Announces at the point ``live.decision`` names:
``chosen``, the ``operating`` stage's (read from its ``metrics/details/operating.json``), or
``fixed``, ``live.threshold`` / ``live.consecutive_steps``; the fixed point is replayed over the
same recorded probabilities and reported beside (``fixed``), and so is every point of
``operating``'s grid (``curve``, also as DVC plot data). Writes ``metrics/details/live.json``
(vehicles and latency per step, lane changes seen and announced, lead times with bootstrap
intervals, false alarms per vehicle-hour), its headline without clocks ``metrics/live.json``,
and the lead-time histogram as DVC plot data and PNG. With ``--timings`` the latencies go to
that file instead (the pipeline's ``data/timings/live.json``, outside every tracked output).
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import typer

from stages._common import PARAMS_OPTION_HELP, pin_torch_threads, run_stage, stage_configs

app = typer.Typer(add_completion=False, help=__doc__)


@app.command()
def main(
    models: Path = typer.Option(Path("models"), help="Directory with ae/ and mcbe/."),
    operating: Path = typer.Option(
        Path("metrics/details/operating.json"),
        help="The operating stage's details: the chosen point (live.decision = chosen)."),
    metrics: Path = typer.Option(Path("metrics/live.json"),
                                 help="Headline figures (JSON, the DVC metric)."),
    details: Path = typer.Option(Path("metrics/details/live.json"),
                                 help="Every figure of the stage (JSON, a plain output)."),
    plots: Path = typer.Option(Path("metrics/plots"), help="Plot data and figure directory."),
    timings: Path | None = typer.Option(
        None, help="Write the latencies (wall clock) here instead of into --details."),
    params: Path = typer.Option(Path("params.yaml"), help=PARAMS_OPTION_HELP),
) -> None:
    """Run the live scene and write its metrics and lead-time histogram."""

    def run() -> None:
        # Imported once the arguments are checked: a usage error comes without waiting.
        import dataclasses

        from laneintent.artifacts import write_json
        from laneintent.data.sites import sim_geometry
        from laneintent.evaluation.operating import (
            CURVE_COLUMNS,
            chosen_point,
            curve_rows,
            write_rows,
        )
        from laneintent.headline import write_metrics
        from laneintent.live.loop import live_metrics, run_scene
        from laneintent.live.plots import write_histogram_csv, write_histogram_png
        from laneintent.predictor import Predictor

        pin_torch_threads()
        base, download, config, grid = stage_configs(params, "base", "download", "live",
                                                     "operating")
        predictor = Predictor.load(models)
        fixed = (config.threshold, config.consecutive_steps)
        if config.decision == "chosen":
            threshold, steps = chosen_point(operating)
            config = dataclasses.replace(config, threshold=threshold, consecutive_steps=steps)
        with tempfile.TemporaryDirectory(prefix="laneintent-live-") as workdir:
            live_run = run_scene(predictor, download.sim, config, seed=base.seed,
                                 workdir=Path(workdir), progress=True)
        result, histogram = live_metrics(
            live_run, sim_geometry(config.site), predictor, config, base.seed,
            decision=config.decision, fixed=fixed,
            curve=(grid.thresholds, grid.consecutive_steps))
        write_rows(curve_rows(result["curve"], "live"), CURVE_COLUMNS,
                   plots / "live_operating_curve.csv")
        write_histogram_csv(histogram, plots / "live_lead_time.csv")
        write_histogram_png(histogram, result, plots / "live_lead_time.png")
        latency = result["latency"]
        if timings is not None:
            # Clocks differ on every run: outside the tracked outputs, dvc.lock stays stable.
            result = {key: value for key, value in result.items() if key != "latency"}
            write_json({"latency": latency}, timings)
        write_metrics("live", result, metrics, details)
        events = result["events"]
        typer.echo(f"live: at {config.threshold} for {config.consecutive_steps} steps "
                   f"({config.decision}); {result['steps']} steps, "
                   f"{result['vehicles_per_step']['mean']} "
                   f"vehicles/step; loop p99 {latency['loop']['p99_ms']} ms, predict p99 "
                   f"{latency['predict']['p99_ms']} ms; {events['lane_changes_announced']}/"
                   f"{events['lane_changes_scored']} changes announced, median lead "
                   f"{events['median_lead_s']} s, {events['false_alarms_per_vehicle_hour']} "
                   "false alarms/vehicle-hour", err=True)

    run_stage(run, outputs=(metrics, details, plots, timings))


if __name__ == "__main__":
    app()
